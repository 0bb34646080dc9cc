"""The checking layer (jaxseg.checks): one convention, bad values named in one line."""

import numpy as np
import pytest

from jaxseg.checks import check_name, check_pose, clash, is_finite_number, is_number
from jaxseg.errors import DataError, JaxsegError


def test_a_reflection_is_not_a_rigid_transform():
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])  # R R^T = I, determinant -1
    with pytest.raises(DataError, match="bin_pose is not a rigid transform .a reflection"):
        check_pose(mirror, "bin_pose")
    turn = np.eye(4)
    turn[:2, :2] = [[0, -1], [1, 0]]
    assert np.array_equal(check_pose(turn, "bin_pose"), turn)


@pytest.mark.parametrize("name", ["book\n", "book\nx", "", ".hidden", "a/b", "über"])
def test_names_must_be_file_names_as_a_whole(name):
    with pytest.raises(DataError, match="not usable as a file name"):
        check_name(name, "object")


def test_names_that_pass_and_clashes():
    assert check_name("kleenex_tissue_box", "object") == "kleenex_tissue_box"
    assert clash(["Book", "cup", "book"]) == ("Book", "book")
    assert clash(["a", "b"]) is None


def test_jaxseg_errors_are_value_errors():
    assert issubclass(JaxsegError, ValueError)
    assert [is_number(v) for v in (1, 2.5, np.int8(3), True, "1", None)] == [1, 1, 1, 0, 0, 0]
    assert not is_finite_number(10**400) and is_finite_number(10**300)


def test_path_names_over_the_file_systems_limits_are_refused():
    from jaxseg.checks import NAME_MAX, PATH_MAX, check_path_name

    assert check_path_name("a/" + "b" * NAME_MAX, "x") == "a/" + "b" * NAME_MAX
    for text, wanted in [
        ("b" * (NAME_MAX + 1), "a part of 256 bytes"),
        ("\u00e9" * 128, "a part of 256 bytes"),  # 128 letters, two bytes each
        ("/".join(["c" * 200] * 21), f"paths allow at most {PATH_MAX}"),
        ("a\x00b", "NUL"),
    ]:
        with pytest.raises(DataError, match=wanted):
            check_path_name(text, "--output")


def test_depth_checks_need_what_can_be_told():
    import numpy as np

    from jaxseg.checks import check_depth_plausible
    from jaxseg.geometry import BinBox

    box = BinBox(0.4, -0.15, 0.15, 0.0, 0.25)
    K = np.array([[500.0, 0, 32], [0, 500, 24], [0, 0, 1]])
    camera = np.array([[0, 0, 1, -0.3], [-1, 0, 0, 0], [0, -1, 0, 0.12], [0, 0, 0, 1.0]])
    depth = np.full((48, 64), 0.5, np.float32)  # a wall 0.2 m into the bin, seen head on
    check_depth_plausible(
        depth, "d.png", scale=0.001, intrinsics=K, bin_from_camera=camera, box=box
    )
    check_depth_plausible(depth * 8, "d.png")  # 4 m: no bin, nothing to tell it from
    with pytest.raises(DataError, match=r"d.png: median depth 4 m, but the pose .* \(8.0 x\)"):
        check_depth_plausible(depth * 8, "d.png", intrinsics=K, bin_from_camera=camera, box=box)
    with pytest.raises(DataError, match=r"median depth 50 m is outside 0.1-10 m.*\(1e-05 metres"):
        check_depth_plausible(depth * 100, "d.png", scale=0.001)
    with pytest.raises(DataError, match="the pose is given the other way round"):
        turned = np.linalg.inv(camera)
        check_depth_plausible(depth, "d.png", intrinsics=K, bin_from_camera=turned, box=box)
    check_depth_plausible(np.full((4, 4), np.nan, np.float32), "none.png")  # no depth: no figure
