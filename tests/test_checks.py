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
