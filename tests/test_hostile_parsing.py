"""Hostile values in what jaxseg parses (issue 26): numbers of any size, fields of the wrong JSON
type, cam.info blocks, pickles that expand, unbounded counts, damaged PLY files. Each ends in
one jaxseg error naming the file and the field, fast; files are made in tmp_path."""

import json
import pickle
import time

import cv2
import numpy as np
import pytest

from jaxseg.checks import bounded_int, finite_float, shown
from jaxseg.cli.parser import build_parser
from jaxseg.console import whole_number
from jaxseg.constants import (
    MAX_BATCH_SIZE,
    MAX_COUNT,
    MAX_DEMO_FRAMES,
    MAX_EXTRA_CANDIDATES,
    MAX_FOREST_TREES,
    MAX_SPLIT_FRAMES,
    MAX_STEPS,
)
from jaxseg.core.params import make_params
from jaxseg.errors import DataError, JaxsegError, SettingError
from jaxseg.frame import Frame
from jaxseg.geometry import BinBox
from jaxseg.io import parse_frame_selection, select_frames
from jaxseg.io.generic import GenericDataset, read_frame
from jaxseg.io.mit import parse_cam_info, read_object_names
from jaxseg.io.ply import read_ply_points
from jaxseg.io.rbo import MAX_PICKLE_DEPTH, MAX_PICKLE_OBJECTS, RboFolder, load_pickle
from jaxseg.synthetic.benchmark import parse_split_sizes

HUGE = 10**5000  # over Python's 4300-digit limit of int <-> str
BIG = 10**400  # over float64's range
BAD_VALUES = [None, "x", [], {}, HUGE, float("nan"), "0-999999999999999999999", [1], {1: 2}]


# -- numbers ------------------------------------------------------------------------------------


def test_the_number_helpers_refuse_what_is_not_a_finite_float_or_a_bounded_int():
    assert finite_float(2, "x") == 2.0 and finite_float(" 1e3 ", "x", text=True) == 1000.0
    for value in (BIG, HUGE, float("inf"), float("nan"), True, "1", None, [1]):
        with pytest.raises(DataError, match="^f.json: fx must be a (finite )?number"):
            finite_float(value, "f.json: fx")
    for word in ("1e999", "nan", "9" * 5000, "0x10", "", "1" * 65):
        with pytest.raises(DataError, match="cam: fx must be a (finite )?number"):
            finite_float(word, "cam: fx", text=True)
    assert bounded_int("007", "n", 0, 10) == 7 and bounded_int(3, "n", 0, 10) == 3
    for value in ("9" * 5000, HUGE, "11", -1, "1.5", "١", True, 2.0, None):
        with pytest.raises(JaxsegError, match="n must be a whole number from 0 to 10"):
            bounded_int(value, "n", 0, 10)


CAM_INFO = """# Environment: shelf
# Bin ID: B
# Objects: ["duck","crayons"]

# Color camera intrinsic matrix
600 0 300
0 600 240
0 0 1

# Bin-to-world transformation matrix
1 0 0 1
0 1 0 0
0 0 1 1
0 0 0 1

# Camera-to-world extrinsic matrix (camera pose) for frame-000000
1 0 0 0
0 1 0 0
0 0 1 0
0 0 0 1
"""


def test_a_good_cam_info_parses():
    info = parse_cam_info(CAM_INFO)
    assert info["objects"] == ("duck", "crayons") and info["intrinsics"][0, 0] == 600
    assert info["poses"]["frame-000000"].shape == (4, 4)


@pytest.mark.parametrize(
    "old, new, message",
    [
        (
            "600 0 300",
            "9" * 5000 + " 0 300",
            "Color camera intrinsic matrix: row 1, column 1 must be",
        ),
        ("600 0 300", "9" * 400 + " 0 300", "intrinsic matrix: row 1, column 1 must be a"),
        ("0 1 0 0\n0 0 1 1", "0 1 0 nan\n0 0 1 1", "Bin-to-world .*row 2, column 4 must be"),
        ("600 0 300", "0 0 300", "focal lengths .* must be positive"),
        ("1 0 0 1\n0 1 0 0\n0 0 1 1", "0 0 0 1\n0 0 0 0\n0 0 0 1", "Bin-to-world .*not a rigid"),
        ("0 1 0 0\n0 0 1 0\n0 0 0 1\n", "0 1 0 0\n0 0 -1 0\n0 0 0 1\n", "for frame-000000 is not"),
        ('["duck","crayons"]', "null", "Objects: must be a JSON list of object names, not null"),
        ('["duck","crayons"]', "3", "Objects: must be a JSON list .*, not a number"),
        ('["duck","crayons"]', '{"a": 1}', "Objects: must be a JSON list .*, not an object"),
        ('["duck","crayons"]', '[["duck"]]', "Objects: must list object names .*, not a list"),
        ('["duck","crayons"]', "[1, 2]", "Objects: must list object names .*, not a number"),
        ('["duck","crayons"]', '["../x"]', "object name '../x' is not usable"),
        ("# Bin ID: B", "# Bin ID: ../../x", "Bin ID: bin name '../../x' is not usable"),
    ],
)
def test_cam_info_values_are_checked_where_they_enter(old, new, message):
    assert old in CAM_INFO
    with pytest.raises(DataError, match=f"^scene/cam.info.txt: .*{message}"):
        parse_cam_info(CAM_INFO.replace(old, new, 1), "scene/cam.info.txt")


def test_a_names_file_that_is_not_utf8_is_one_line(tmp_path):
    path = tmp_path / "apc2016-object-names.txt"
    path.write_bytes("duck\ncr\xe8me\n".encode("latin-1"))
    with pytest.raises(DataError, match="apc2016-object-names.txt is not UTF-8 text"):
        read_object_names(path)


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"camera_pose": [[BIG] * 4] * 4}, "camera_pose must be an array of finite numbers"),
        ({"bin_pose": "eye"}, "bin_pose must be an array of finite numbers"),
        ({"intrinsics": [[BIG] * 3] * 3}, "intrinsics must be an array of finite numbers"),
        ({"bin_box": BinBox(BIG, -0.1, 0.1, 0, 0.2)}, "bin_box depth must be a finite number"),
        ({"bin_box": BinBox("0.4", -0.1, 0.1, 0, 0.2)}, "bin_box depth must be a number"),
    ],
)
def test_frames_made_in_python_refuse_numbers_numpy_cannot_take(changes, message):
    with pytest.raises(DataError, match=f"frame 'f': {message}"):
        Frame("f", np.zeros((4, 4, 3), np.uint8), ("duck",), bin_mask=np.ones((4, 4)), **changes)


# -- generic data sets --------------------------------------------------------------------------


def _frame(folder, **changes):
    folder.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(folder / "color.png"), np.zeros((4, 4, 3), np.uint8))
    cv2.imwrite(str(folder / "bin.png"), np.full((4, 4), 255, np.uint8))
    info = {"candidates": ["duck"], "color": "color.png", "bin_mask": "bin.png", **changes}
    (folder / "frame.json").write_text(json.dumps(info))
    return folder


BOX = {"depth": 0.42, "right": -0.15, "left": 0.15, "floor": 0.0, "ceiling": 0.24}
K = [[600, 0, 2], [0, 600, 2], [0, 0, 1]]


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"intrinsics": [[BIG, 0, 2], [0, 600, 2], [0, 0, 1]]}, "intrinsics row 1, column 1"),
        ({"intrinsics": [["600", 0, 2], [0, 600, 2], [0, 0, 1]]}, "intrinsics row 1, column 1"),
        ({"intrinsics": [[True, 0, 2], [0, 600, 2], [0, 0, 1]]}, "intrinsics row 1, column 1"),
        ({"intrinsics": [[600, 0], [0, 600, 2], [0, 0, 1]]}, "intrinsics must be a 3x3 list"),
        ({"intrinsics": {"fx": 600}}, "intrinsics must be a 3x3 list"),
        ({"world_from_bin": [[1, 0, 0, BIG]] + np.eye(4)[1:].tolist()}, "world_from_bin row 1"),
        ({"world_from_camera": "eye"}, "world_from_camera must be a 4x4 list"),
        ({"bin_box": {**BOX, "depth": BIG}}, "bin_box depth must be a finite number"),
        ({"bin_box": {**BOX, "left": [0.15]}}, "bin_box left must be a number"),
        ({"bin_box": [0.42, -0.15, 0.15, 0, 0.24]}, "bin_box needs numbers"),
        ({"fully_labelled": [[True]]}, "fully_labelled must be true or false .*, not a list"),
    ],
)
def test_generic_frame_fields_of_the_wrong_json_type_are_one_line(tmp_path, changes, message):
    with pytest.raises(DataError, match=f"frame.json: {message}"):
        read_frame(_frame(tmp_path / "f", **changes), "f")


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"splits": {"train": [["f"]]}}, "'splits' must map split names to lists of frame names"),
        ({"splits": {"train": [{"f": 1}]}}, "'splits' must map split names to lists"),
        ({"name": {"a": 1}}, "'name' must be text, not an object"),
        ({"notes": [["x"]]}, "'notes' must be a list of strings"),
    ],
)
def test_generic_data_set_fields_of_the_wrong_json_type_are_one_line(tmp_path, changes, message):
    _frame(tmp_path / "frames" / "f")
    info = {"format": "jaxseg-generic", "version": 1, "frames": ["f"], **changes}
    (tmp_path / "dataset.json").write_text(json.dumps(info))
    with pytest.raises(DataError, match=f"dataset.json: {message}"):
        GenericDataset(tmp_path)


# -- frame selections and parameters ------------------------------------------------------------


@pytest.mark.parametrize(
    "text", [*BAD_VALUES[1:], "9" * 5000, "0-" + "9" * 5000, "3-1", ""], ids=shown
)
def test_frame_selections_raise_only_data_errors(text):
    with pytest.raises(DataError):
        parse_frame_selection(text, 8)
    with pytest.raises(DataError):
        select_frames(list("abcdefgh"), text)


@pytest.mark.parametrize("count", [None, -1, "8", 8.0, True, HUGE * -1], ids=shown)
def test_frame_counts_are_checked(count):
    with pytest.raises(DataError, match="a frame count must be a whole number"):
        parse_frame_selection("0", count)


@pytest.mark.parametrize("value", [*BAD_VALUES, float("inf"), -1.0, 1j, object(), BIG], ids=shown)
@pytest.mark.parametrize("key", ["table_sigma", "p_uni", "trust", "posterior_sigma"])
def test_make_params_raises_only_setting_errors(key, value):
    dicts = key in ("table_sigma", "p_uni", "trust")
    for given in (
        (value, {"color" if key != "table_sigma" else "hue": value}) if dicts else (value,)
    ):
        if given is None or given == {}:
            continue  # no change: the paper's values
        with pytest.raises(SettingError):
            make_params(**{key: given})


# -- counts -------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "arguments, bound",
    [
        (["demo", "--frames", "1000000000"], MAX_DEMO_FRAMES),
        (["learn", "d", "-o", "m.json", "--steps", "9" * 5000], MAX_STEPS),
        (["learn", "d", "-o", "m.json", "--batch-size", "100000"], MAX_BATCH_SIZE),
        (["segment", "m", "d", "-o", "o", "--extra-candidates", "1000000"], MAX_EXTRA_CANDIDATES),
        (["segment", "m", "d", "-o", "o", "--forest-trees", "1000000"], MAX_FOREST_TREES),
        (["segment", "m", "d", "-o", "o", "--forest-leaf", "10000000"], MAX_COUNT),
        (["segment", "m", "d", "-o", "o", "--seed", "9" * 5000], 2**32 - 1),
    ],
)
def test_every_count_option_has_an_upper_bound(capsys, arguments, bound):
    with pytest.raises(SystemExit) as stop:
        build_parser().parse_args(arguments)
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert "must be a whole number from " in error and f" to {bound}, got" in error
    assert len(error.splitlines()[-1]) < 200


def test_counts_outside_the_command_share_the_bounds():
    with pytest.raises(Exception, match=f"from 1 to {MAX_COUNT}"):
        whole_number(1)(str(MAX_COUNT + 1))  # the experiments' --repeats and others
    with pytest.raises(JaxsegError, match=f"frames of lab-train .* from 1 to {MAX_SPLIT_FRAMES}"):
        parse_split_sizes("1000000000")
    assert parse_split_sizes("30") == {"lab-train": 30, "lab-test": 30, "venue-test": 30}


# -- RBO pickles --------------------------------------------------------------------------------


def _rbo_folder(tmp_path, data):
    cv2.imwrite(str(tmp_path / "x_bin_a.jpg"), np.zeros((4, 4, 3), np.uint8))
    cv2.imwrite(str(tmp_path / "x_bin_a.pbm"), np.full((4, 4), 255, np.uint8))
    (tmp_path / "x_bin_a.pkl").write_bytes(pickle.dumps(data, protocol=2))
    return RboFolder(tmp_path)


def _dag(levels: int, leaf="duck") -> list:
    shared = [leaf]
    for _ in range(levels):
        shared = [shared, shared]  # pickled once: the memo refers to it twice
    return shared


def test_a_pickle_whose_objects_expand_is_refused_at_once(tmp_path):
    folder = _rbo_folder(tmp_path, {"objects": _dag(60)})
    assert (tmp_path / "x_bin_a.pkl").stat().st_size < 1000
    start = time.thread_time()  # CPU time: a busy machine changes nothing
    with pytest.raises(
        DataError, match=f"x_bin_a.pkl: its containers nest over {MAX_PICKLE_DEPTH}"
    ):
        folder.frame_candidates(0)
    assert time.thread_time() - start < 0.5  # expanding it would take minutes


def test_a_wide_shallow_dag_is_refused_by_the_object_count(tmp_path):
    shared = ["duck"] * 10
    for _ in range(7):
        shared = [shared] * 10  # 10**8 items as a tree, depth 8
    path = tmp_path / "wide.pkl"
    path.write_bytes(pickle.dumps({"objects": shared}, protocol=2))
    start = time.thread_time()  # CPU time: a busy machine changes nothing
    with pytest.raises(DataError, match=f"holds over {MAX_PICKLE_OBJECTS} objects"):
        load_pickle(path)
    assert time.thread_time() - start < 0.5


def _tuple_dag(levels: int) -> tuple:
    shared = ("duck",)
    for _ in range(levels):
        shared = (shared, shared)  # hashing it visits 2**levels tuples
    return shared


class _Reduce:
    def __init__(self, *reduced):
        self.reduced = reduced

    def __reduce__(self):
        return self.reduced


@pytest.mark.parametrize(
    "content, message",
    [
        ({"x": _Reduce(np.ndarray, ((10**6, 10**6),))}, "arrays would take over 1024 MiB"),
        (
            {"x": _Reduce(np.core.multiarray._reconstruct, (np.ndarray, (10**6, 10**6), b"b"))},
            "arrays would take over 1024 MiB",
        ),
        ({_tuple_dag(3): 1}, "dict keys and set members must be text or numbers"),
        ({"x": frozenset([_tuple_dag(3)])}, "dict keys and set members must be text"),
    ],
)
def test_what_the_unpickler_builds_is_bounded(tmp_path, content, message):
    path = tmp_path / "x.pkl"
    path.write_bytes(pickle.dumps(content, protocol=4))  # 4: FROZENSET is an opcode
    with pytest.raises(DataError, match=message):
        load_pickle(path)


def test_a_pickles_object_names_must_be_text(tmp_path):
    with pytest.raises(DataError, match="'objects' must list names"):
        _rbo_folder(tmp_path, {"objects": ["duck", 3]}).frame_candidates(0)


@pytest.mark.parametrize("protocol", [2, 5])
def test_arrays_and_names_still_load(tmp_path, protocol):
    data = {"objects": ["duck"], "depth_image": np.arange(12.0).reshape(3, 4), "h": np.float16(2)}
    path = tmp_path / "x.pkl"
    path.write_bytes(pickle.dumps(data, protocol=protocol))
    loaded = load_pickle(path)
    assert loaded["objects"] == ["duck"] and loaded["h"] == 2
    np.testing.assert_array_equal(loaded["depth_image"], data["depth_image"])


# -- PLY ----------------------------------------------------------------------------------------

POINTS = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]], np.float32)


def _ply(path, header: str, body: bytes, *, fmt="binary_little_endian") -> str:
    path.write_bytes(f"ply\nformat {fmt} 1.0\n{header}end_header\n".encode() + body)
    return path


FACES = "element face 1\nproperty list uchar int vertex_indices\n"
VERTICES = "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
FACE_BODY = bytes([3]) + np.array([0, 1, 1], "<i4").tobytes()


def test_ply_vertices_are_found_by_name_wherever_they_come(tmp_path):
    faces_first = _ply(tmp_path / "a.ply", FACES + VERTICES, FACE_BODY + POINTS.tobytes())
    np.testing.assert_array_equal(read_ply_points(faces_first), POINTS)
    text = "\n".join(" ".join(map(str, row)) for row in POINTS) + "\n"
    ascii_ply = _ply(tmp_path / "b.ply", VERTICES, text.encode(), fmt="ascii")
    np.testing.assert_array_equal(read_ply_points(ascii_ply), POINTS)


@pytest.mark.parametrize(
    "header, body, message",
    [
        (VERTICES, POINTS.tobytes()[:-3], "header claims at least 24 bytes"),  # truncated
        (VERTICES.replace("vertex 2", "vertex 2000000000000"), b"", "header claims at least"),
        (FACES + VERTICES, FACE_BODY[:-2] + POINTS.tobytes(), "not a readable PLY file"),
        (VERTICES.replace("property float z\n", ""), POINTS.tobytes()[:16], "need a vertex"),
        ("comment caf\xe9\n" + VERTICES, POINTS.tobytes(), "not a readable PLY file"),
        (VERTICES.replace("float", "quaternion"), POINTS.tobytes(), "not a readable PLY file"),
        (FACES, FACE_BODY, "no vertex element"),
        (VERTICES.replace("vertex 2", "vertex two"), POINTS.tobytes(), "not a readable PLY"),
    ],
)
def test_damaged_ply_files_are_one_line_naming_the_file(tmp_path, header, body, message):
    path = tmp_path / "bin.ply"
    if "\xe9" in header:
        path.write_bytes(b"ply\nformat binary_little_endian 1.0\n" + header.encode("latin-1"))
        path.write_bytes(path.read_bytes() + b"end_header\n" + body)
    else:
        _ply(path, header, body)
    with pytest.raises(DataError, match=f"bin.ply.*{message}") as caught:
        read_ply_points(path)
    assert "\n" not in str(caught.value)


def test_damaged_ascii_ply_bodies_are_one_line(tmp_path):
    for body in (b"0 1\n2 3 4\n", b"0 1 x\n2 3 4\n", b"\xff\xfe 1 2\n3 4 5\n", b"0 1 2\n"):
        path = _ply(tmp_path / "bin.ply", VERTICES, body, fmt="ascii")
        with pytest.raises(DataError, match="bin.ply"):
            read_ply_points(path)


# ---- did you mean, said once (issue 33) -----------------------------------------------------


def cli_error(capsys, argv) -> str:
    """The one error line of a command that fails on its arguments or data."""
    from jaxseg.cli import main

    try:
        status = main(argv)
    except SystemExit as stop:
        status = stop.code
    assert status == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(lines) == 1, lines
    return lines[0]


def test_no_prefix_matching_and_did_you_mean(capsys, tmp_path):
    out = str(tmp_path / "m.json")
    line = cli_error(capsys, ["fit", "data", "--frame", "0-7", "-o", out])
    assert line.endswith("error: unrecognized argument --frame (did you mean --frames?)")
    assert "did you mean fit?" in cli_error(capsys, ["fitt", "data", "-o", out])
    line = cli_error(capsys, ["segment", "m", "d", "-o", out, "--labelling", "max_smoth"])
    assert "invalid choice: 'max_smoth' (did you mean max_smooth?)" in line
    assert cli_error(capsys, ["fit", "data", "-o", out, "extra"]).endswith(
        "unrecognized argument extra"
    )
    assert not (tmp_path / "m.json").exists()


def test_data_set_names_are_said_once_with_the_closest(capsys, tmp_path, monkeypatch):
    for name in ("apc2016-mit-binB", "rbo-apc2016-sample"):
        (tmp_path / "shared" / name).mkdir(parents=True)
    monkeypatch.setenv("JAXSEG_DATA", str(tmp_path / "shared"))
    monkeypatch.chdir(tmp_path)
    out = str(tmp_path / "m.json")
    line = cli_error(capsys, ["-q", "fit", "apc2016-mit-binb", "-o", out])
    assert line.endswith(
        f"no data set folder apc2016-mit-binb here or in {tmp_path / 'shared'} ($JAXSEG_DATA); "
        "did you mean apc2016-mit-binB?"
    )
    line = cli_error(capsys, ["-q", "fit", str(tmp_path / "nowhere"), "-o", out])
    assert line.endswith(f"no data set folder {tmp_path / 'nowhere'}")  # once, no "(nor ..."


def test_a_plain_folder_of_images_names_jaxseg_import(capsys, tmp_path):
    from jaxseg.files import write_png

    (tmp_path / "shots").mkdir()
    write_png(tmp_path / "shots" / "0001_rgb.png", np.zeros((4, 4, 3), np.uint8))
    line = cli_error(capsys, ["-q", "fit", str(tmp_path / "shots"), "-o", str(tmp_path / "m")])
    assert "shots: unknown data set format; known formats: jaxseg generic" in line
    assert "for images of your own, make a data set with `jaxseg import DEST --color" in line


@pytest.mark.slow
def test_no_progress_bar_remains_before_an_error_line(tmp_path):
    """Through a pipe (a log), as a user's batch job sees it: one line, no carriage return."""
    import os
    import subprocess
    import sys

    from jaxseg.files import write_png

    (tmp_path / "rgb").mkdir()
    (tmp_path / "depth").mkdir()
    for n in range(3):
        write_png(tmp_path / "rgb" / f"{n}_rgb.png", np.zeros((8, 8, 3), np.uint8))
        depth = np.full((8, 8) if n < 2 else (4, 4), 1000, np.uint16)  # the last: wrong size
        write_png(tmp_path / "depth" / f"{n}_depth.png", depth)
    command = [sys.executable, "-m", "jaxseg", "import", str(tmp_path / "d"), "--color"]
    command += [str(tmp_path / "rgb"), "--depth", str(tmp_path / "depth"), "--objects", "a"]
    env = {**os.environ, "JAXSEG_CACHE": "off"}
    done = subprocess.run(
        [*command, "--depth-scale", "0.001"], capture_output=True, text=True, env=env
    )
    assert done.returncode == 2
    assert "\r" not in done.stderr
    assert done.stderr.splitlines()[-1].startswith("jaxseg: error: ")
    assert "2_depth.png: depth is 4 x 4, its colour image 8 x 8" in done.stderr


def test_path_arguments_the_file_system_cannot_take_are_one_line(capsys, tmp_path):
    long = "a" * 300
    for argv in (
        ["fit", "data", "-o", f"{tmp_path}/{long}.json"],
        ["segment", "m.json", "data", "-o", f"{tmp_path}/{long}"],
        ["fit", long, "-o", f"{tmp_path}/m.json"],
        ["import", f"{tmp_path}/{long}", "--color", "c"],
        ["evaluate", "m.json", "data", "--json", f"{tmp_path}/{long}.json"],
    ):
        line = cli_error(capsys, argv)
        assert "has a part of 30" in line and "file names allow at most 255" in line
