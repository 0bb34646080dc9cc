"""The MIT-Princeton loader on the real files, and the readers' errors on damaged copies."""

import ast
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from jaxseg import DataError, compute_features, open_dataset, parse_frame_selection, select_frames
from jaxseg.files import read_image
from jaxseg.io.generic import read_frame
from jaxseg.io.mit import decode_depth
from jaxseg.model import training_masks

from .conftest import BIN_B, shared_path


def test_bin_b_loads_with_geometry_and_labels(bin_b):
    assert len(bin_b) == 15 and bin_b.frame_names[0] == "frame-000000"
    frame = bin_b[3]
    assert frame.color.shape == (480, 640, 3) and frame.depth.dtype == np.float32
    has_depth = np.isfinite(frame.depth)
    assert 0.2 < has_depth.mean() < 0.45  # sparse registered depth, as the data README says
    assert 0.05 < np.nanmin(frame.depth) and np.nanmax(frame.depth) < 2.0
    assert frame.candidates == (
        "creativity_chenille_stems",
        "i_am_a_bunny_book",
        "kleenex_tissue_box",
        "laugh_out_loud_joke_book",
    )
    assert bin_b.frame_candidates(3) == frame.candidates
    sizes = {name: int(mask.sum()) for name, mask in frame.masks.items()}
    assert all(size > 1000 for size in sizes.values())
    box = frame.bin_box
    assert 0.40 < box.depth < 0.46 and 0.28 < box.width < 0.32 and 0.2 < box.height < 0.3


def test_depth_bit_rotation():
    metres = np.array([[0.5, 1.2345]])
    stored = np.round(metres * 10000).astype(np.uint16)
    rotated = ((stored >> 13) | (stored << 3)) & 0xFFFF
    np.testing.assert_allclose(decode_depth(rotated.astype(np.uint16)), metres, atol=1e-4)


def _copy_scene(tmp_path):
    source = shared_path(BIN_B)
    scene = tmp_path / "scene"
    shutil.copytree(source, scene, ignore=shutil.ignore_patterns("masks", "raw"))
    shutil.copytree(source.parent / "apc2016-mit-bins", tmp_path / "apc2016-mit-bins")
    shutil.copy(source.parent / "apc2016-object-names.txt", tmp_path)
    for path in scene.rglob("*"):
        path.chmod(0o644 if path.is_file() else 0o755)
    scene.chmod(0o755)
    return scene


@pytest.mark.real_data
def test_damaged_scenes_give_clear_errors(tmp_path):
    scene = _copy_scene(tmp_path)
    (scene / "frame-000004.color.png").write_bytes(b"not a png")
    dataset = open_dataset(scene)
    with pytest.raises(DataError, match="cannot decode image .*frame-000004.color.png"):
        dataset[4]
    (scene / "frame-000005.depth.png").unlink()
    with pytest.raises(DataError, match="missing file .*frame-000005.depth.png"):
        dataset[5]
    info = scene / "cam.info.txt"
    (scene / "frame-000002.color.png").rename(tmp_path / "aside.png")
    with pytest.raises(DataError, match="pose for frame-000002, but .* no frame-000002.color.png"):
        open_dataset(scene)  # not frames 3-14 quietly renumbered 2-13
    (tmp_path / "aside.png").rename(scene / "frame-000002.color.png")
    (scene / "frame-000014.color.png").rename(tmp_path / "aside.png")
    assert len(open_dataset(scene)) == 14  # the first frames of a scene: nothing renumbered
    (tmp_path / "aside.png").rename(scene / "frame-000014.color.png")
    info.write_text(info.read_text().replace("# Bin ID: B", "# Bin ID: Q"))
    with pytest.raises(DataError, match="no shelf model .*binQ.ply"):
        open_dataset(scene)
    info.write_text("# Environment: shelf\n# Bin ID: B\n")
    with pytest.raises(DataError, match="missing blocks"):
        open_dataset(scene)
    with pytest.raises(DataError, match="no data set folder"):
        open_dataset(tmp_path / "nowhere")


@pytest.mark.real_data
def test_mit_depth_must_be_single_channel_16_bit(tmp_path):
    scene = _copy_scene(tmp_path)
    depth = scene / "frame-000002.depth.png"
    raw = cv2.imread(str(depth), cv2.IMREAD_UNCHANGED)
    for image, kind in [(np.dstack([raw] * 3), "3-channel uint16"), (raw >> 8, "1-channel uint8")]:
        cv2.imwrite(str(depth), image.astype(kind.split()[1]))
        with pytest.raises(DataError, match=f"frame-000002.depth.png: .*16-bit, not {kind}"):
            open_dataset(scene)[0]  # every frame's depth goes into the bin's box fit


@pytest.mark.real_data
def test_mit_label_values_must_be_listed_objects(tmp_path):
    scene = _copy_scene(tmp_path)
    segm = scene / "segm" / "frame-000001.segm.png"
    labels = cv2.imread(str(segm), cv2.IMREAD_UNCHANGED)
    dataset = open_dataset(scene)
    assert set(dataset[1].masks) == set(dataset.candidates)
    stray = labels.copy()
    stray[:10, :10] = 7
    cv2.imwrite(str(segm), stray)
    with pytest.raises(DataError, match="frame-000001.segm.png: label value 7 .*no object.*48 "):
        dataset[1]
    moved = np.where(labels == 48, 180, labels)  # the chenille stems relabelled as the pencil cup
    cv2.imwrite(str(segm), moved)
    with pytest.raises(DataError, match="label value 180 \\(rolodex_jumbo_pencil_cup\\) is"):
        dataset[1]
    cv2.imwrite(str(segm), labels)
    info = scene / "cam.info.txt"
    info.write_text(info.read_text().replace('"kleenex_tissue_box",', ""))
    with pytest.raises(DataError, match="label value 132 \\(kleenex_tissue_box\\)"):
        open_dataset(scene)[1]


@pytest.mark.real_data
def test_truncated_jpeg_is_refused(tmp_path):
    source = shared_path("rbo-apc2016-sample")
    folder = tmp_path / "rbo"
    shutil.copytree(source, folder)
    jpeg = next(folder.glob("*.jpg"))
    jpeg.chmod(0o644)
    whole = jpeg.read_bytes()
    jpeg.write_bytes(whole + b"\x00\x00 \n")  # padding after the end marker is fine
    assert read_image(jpeg, cv2.IMREAD_COLOR).shape == (480, 640, 3)
    jpeg.write_bytes(whole[:4000])
    with pytest.raises(DataError, match="_bin_i.jpg: truncated JPEG"):
        open_dataset(folder)[0]


def _tiny_frame(folder, **changes):
    """A 4x4 generic frame folder with a bin mask, the entries of its frame.json changed."""
    folder.mkdir(exist_ok=True)
    cv2.imwrite(str(folder / "color.png"), np.zeros((4, 4, 3), np.uint8))
    cv2.imwrite(str(folder / "bin.png"), np.full((4, 4), 255, np.uint8))
    info = {"candidates": ["duck"], "color": "color.png", "bin_mask": "bin.png", **changes}
    (folder / "frame.json").write_text(json.dumps(info))
    return folder


@pytest.mark.parametrize("name", ["../../escaped", "overlay", ""])
def test_generic_object_names_must_be_usable_as_mask_file_names(tmp_path, name):
    folder = _tiny_frame(tmp_path, candidates=[name])
    with pytest.raises(DataError, match="frame.json: object name .*(not usable|is taken)"):
        read_frame(folder, "f")


def test_a_fully_labelled_frame_trains_only_with_a_mask_for_each_candidate(tmp_path):
    cv2.imwrite(str(tmp_path / "duck.png"), np.zeros((4, 4), np.uint8))
    both = {"candidates": ["duck", "crayons"], "masks": {"duck": "duck.png"}}
    frame = read_frame(_tiny_frame(tmp_path, **both), "f")  # segment and evaluate can use it
    with pytest.raises(DataError, match="candidate 'crayons' has no mask, but the frame is fully"):
        training_masks(frame, compute_features(frame))
    for changes in ({"fully_labelled": False}, {"shelf_mask": "bin.png"}):
        frame = read_frame(_tiny_frame(tmp_path, **both, **changes), "f")
        assert (
            list(training_masks(frame, compute_features(frame)))
            == ["duck", "shelf"][: 1 + ("shelf_mask" in changes)]
        )


def test_intrinsics_must_be_a_camera_matrix(tmp_path):
    for intrinsics, message in [
        ([[0, 0, 2], [0, 2, 2], [0, 0, 1]], "focal lengths \\(fx 0.0, fy 2.0\\) must be positive"),
        ([[2, 0, 2], [0, 2, 2], [0, 0, 0]], "intrinsics' last row must be 0 0 1"),
    ]:
        with pytest.raises(DataError, match=message):
            read_frame(_tiny_frame(tmp_path, intrinsics=intrinsics), "f")


def test_a_damaged_dataset_json_is_named_not_an_unknown_format(tmp_path):
    (tmp_path / "dataset.json").write_text('{"format": "jaxseg-generic", "frames": [')
    with pytest.raises(DataError, match="dataset.json is not valid JSON .*line 1"):
        open_dataset(tmp_path)
    (tmp_path / "dataset.json").write_text('{"format": "jaxseg-generic", "version": "1"}')
    with pytest.raises(DataError, match="is version '1'; this jaxseg reads version 1"):
        open_dataset(tmp_path)
    good = {"format": "jaxseg-generic", "version": 1, "frames": ["f"]}
    (tmp_path / "dataset.json").write_text(json.dumps({**good, "notes": [{"a": 1}]}))
    with pytest.raises(DataError, match="'notes' must be a list of strings"):
        open_dataset(tmp_path)


def test_a_split_named_like_a_frame_selection_is_ambiguous_only_where_both_read(tmp_path):
    splits = {"0": ["b"], "2015": ["a"]}
    description = {"format": "jaxseg-generic", "version": 1, "frames": ["a", "b"], "splits": splits}
    (tmp_path / "dataset.json").write_text(json.dumps(description))
    dataset = open_dataset(tmp_path)
    assert select_frames(dataset, "2015") == [0]  # no frame 2015: the split
    assert select_frames(dataset, "0:0") == [1]
    with pytest.raises(DataError, match="'0' is both a split and a frame selection of"):
        select_frames(dataset, "0")


def test_generic_flags_must_be_json_booleans(tmp_path):
    frame = read_frame(_tiny_frame(tmp_path, pose_is_estimate=True, fully_labelled=False), "f")
    assert frame.pose_is_estimate and not frame.fully_labelled
    for key in ("pose_is_estimate", "fully_labelled"):
        for value in ("false", 1, None):
            folder = _tiny_frame(tmp_path, **{key: value})
            with pytest.raises(DataError, match=f"frame.json: {key} must be true or false"):
                read_frame(folder, "f")


def test_generic_bin_box_must_be_a_box(tmp_path):
    box = {"depth": 0.42, "right": -0.15, "left": 0.15, "floor": 0.0, "ceiling": 0.24}
    assert read_frame(_tiny_frame(tmp_path, bin_box=box), "f").bin_box.width == 0.3
    for changes, message in [
        ({"depth": -1}, "bin_box depth is -1.0: the back wall's x must be > 0"),
        ({"depth": 0}, "bin_box depth is 0.0"),
        ({"right": 0.15, "left": -0.15}, "bin_box right \\(0.15\\) must be less than left"),
        ({"floor": 0.24, "ceiling": 0.0}, "bin_box floor \\(0.24\\) must be less than ceiling"),
        ({"depth": float("nan")}, "bin_box depth must be a finite number, got nan"),
        ({"depth": True}, "bin_box depth must be a number, got True"),
        ({"depth": "0.4"}, "bin_box depth must be a number, got '0.4'"),
    ]:
        folder = _tiny_frame(tmp_path, bin_box={**box, **changes})
        with pytest.raises(DataError, match=f"frame.json: {message}"):
            read_frame(folder, "f")


def test_generic_depth_npy_must_be_float_metres(tmp_path):
    folder = _tiny_frame(tmp_path, depth="depth.npy")
    np.save(folder / "depth.npy", np.full((4, 4), 0.8, np.float32))
    assert read_frame(folder, "f").depth[0, 0] == np.float32(0.8)
    np.save(folder / "depth.npy", np.full((4, 4), 800, np.int32))
    with pytest.raises(DataError, match="depth.npy holds int32: .*float metres.*/ 1000"):
        read_frame(folder, "f")


def test_frame_selection():
    assert parse_frame_selection("8-14", 15) == list(range(8, 15))
    assert parse_frame_selection(None, 3) == [0, 1, 2]
    for bad, message in [
        ("3-1", "bad frame"),
        ("x", "bad frame"),
        ("15", "out of range"),
        ("1,1", "twice"),
        ("+1", "bad frame"),
        ("\uff11", "bad frame"),  # a full-width 1: int() reads it, a selection does not
        ("0-99999999999", "frame 15 is out of range"),  # refused before the range is built
    ]:
        with pytest.raises(DataError, match=message):
            parse_frame_selection(bad, 15)


def test_readers_only_read():
    """No module under jaxseg/io imports the shelf stage (box fitting, ICP) or the CLI."""
    io = Path(__file__).parents[1] / "jaxseg" / "io"
    banned = ("shelf", "icp", "cli")
    for path in sorted(io.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                parts = [*(node.module or "").split("."), *(a.name for a in node.names)]
            elif isinstance(node, ast.Import):
                parts = [part for alias in node.names for part in alias.name.split(".")]
            else:
                continue
            found = [p for p in parts if p in banned or p.startswith(("fit_", "refine_"))]
            assert not found, f"{path.relative_to(io.parent)} imports {found}"
