"""The generic format: lossless round trips from every reader, a hand-written robot frame, the
writer's refusals, damaged files; the convert and show verbs."""

import dataclasses
import json

import cv2
import numpy as np
import pytest

import jaxseg
from jaxseg import DataError, compute_features, open_dataset
from jaxseg.cli import main
from jaxseg.features import FEATURES, NO_VALUE
from jaxseg.io import read_dataset
from jaxseg.io.generic import write_generic_dataset

from .conftest import shared_path


def assert_same_frame(original, loaded):
    """Every field equal (NaN where NaN) and the same six feature images."""
    assert loaded.name == original.name and loaded.candidates == original.candidates
    for key in ("depth", "intrinsics", "camera_pose", "bin_pose", "bin_mask", "shelf_mask"):
        np.testing.assert_array_equal(getattr(loaded, key), getattr(original, key), key)
    np.testing.assert_array_equal(loaded.color, original.color)
    assert loaded.bin_box == original.bin_box
    assert (loaded.fully_labelled, loaded.pose_is_estimate) == (
        original.fully_labelled,
        original.pose_is_estimate,
    )
    assert (loaded.masks is None) == (original.masks is None)
    for name, mask in (original.masks or {}).items():
        np.testing.assert_array_equal(loaded.masks[name], mask, name)
    assert set(loaded.precomputed) == set(original.precomputed)
    for key, image in original.precomputed.items():
        np.testing.assert_array_equal(loaded.precomputed[key], image, key)
    ours, theirs = compute_features(loaded), compute_features(original)
    np.testing.assert_array_equal(ours.codes, theirs.codes)
    np.testing.assert_array_equal(ours.bin_mask, theirs.bin_mask)
    assert ours.crop == theirs.crop


def test_synthetic_round_trip_with_splits(tmp_path, synthetic_frames):
    frames = synthetic_frames[:3]
    names = [frame.name for frame in frames]
    steps = []
    path = write_generic_dataset(
        iter(frames),
        tmp_path / "bench",
        name="bench",
        splits={"train": names[:2], "test": names[2:]},
        notes=["synthetic"],
        progress=steps.append,
    )
    assert steps == [1, 1, 1] and sorted(p.name for p in tmp_path.iterdir()) == ["bench"]
    (tmp_path / "plain").mkdir()
    assert path.stat().st_mode == (tmp_path / "plain").stat().st_mode  # as mkdir() gives it
    dataset = open_dataset(path)
    assert (dataset.format, dataset.name, dataset.frame_names) == ("generic", "bench", tuple(names))
    assert dataset.splits == {"train": tuple(names[:2]), "test": tuple(names[2:])}
    assert dataset.notes == ("synthetic",)
    assert jaxseg.select_frames(dataset, "test") == [2]
    assert jaxseg.select_frames(dataset, "0-1") == [0, 1]
    assert jaxseg.select_frames(dataset, "train:1") == [1]
    with pytest.raises(DataError, match="or name a split: train, test"):
        jaxseg.select_frames(dataset, "validation")
    with pytest.raises(DataError, match="split 'train' has frames 0-1"):
        jaxseg.select_frames(dataset, "train:2")
    with pytest.raises(DataError, match="names no frames after the colon"):
        jaxseg.select_frames(dataset, "train:")
    with pytest.raises(DataError, match="has no named splits"):
        jaxseg.select_frames(list(names), "train")
    for index, frame in enumerate(frames):
        assert_same_frame(frame, dataset[index])
        assert dataset.frame_candidates(index) == frame.candidates


def test_mit_frames_round_trip(tmp_path, bin_b):
    path = write_generic_dataset((bin_b[index] for index in (0, 7)), tmp_path / "binB")
    dataset = open_dataset(path)
    assert_same_frame(bin_b[0], dataset[0])
    assert_same_frame(bin_b[7], dataset[1])


@pytest.mark.real_data
@pytest.mark.parametrize("name", ["rbo-apc2016-sample", "rbo-apc2015-sample"])
def test_rbo_samples_convert_losslessly(tmp_path, capsys, name):
    source = open_dataset(shared_path(name))
    destination = tmp_path / "converted"
    assert main(["-q", "convert", str(source.path), str(destination)]) == 0
    assert "converted 1 frame of" in capsys.readouterr().out
    converted = open_dataset(destination)
    assert converted.notes == source.notes
    assert_same_frame(source[0], converted[0])


@pytest.mark.slow
def test_a_robot_teams_hand_written_frame(tmp_path, synthetic_frames):
    """Depth as a millimetre PNG: metres are rounded to 1 mm, which moves dist2shelf and
    height3D codes of some pixels by one bin and nothing else (a reason to prefer depth.npy)."""
    frame = synthetic_frames[0]
    folder = tmp_path / "robot"
    (folder / "frames" / "view1" / "masks").mkdir(parents=True)
    (folder / "dataset.json").write_text(
        json.dumps({"format": "jaxseg-generic", "version": 1, "frames": ["view1"]})
    )
    view = folder / "frames" / "view1"
    cv2.imwrite(str(view / "rgb.png"), cv2.cvtColor(frame.color, cv2.COLOR_RGB2BGR))
    millimetres = np.nan_to_num(np.round(frame.depth * 1000)).astype(np.uint16)
    cv2.imwrite(str(view / "depth.png"), millimetres)
    for obj, mask in frame.masks.items():
        cv2.imwrite(str(view / "masks" / f"{obj}.png"), mask.astype(np.uint8) * 255)
    box = frame.bin_box
    info = {
        "candidates": list(frame.candidates),
        "color": "rgb.png",
        "depth": "depth.png",
        "intrinsics": frame.intrinsics.tolist(),
        "world_from_camera": frame.camera_pose.tolist(),
        "world_from_bin": frame.bin_pose.tolist(),
        "bin_box": box._asdict(),
        "pose_is_estimate": True,
        "masks": {obj: f"masks/{obj}.png" for obj in frame.masks},
    }
    (view / "frame.json").write_text(json.dumps(info))
    loaded = open_dataset(folder, refine_shelf=False)[0]
    assert loaded.pose_is_estimate and loaded.name == "view1"
    np.testing.assert_array_equal(read_dataset(folder)[0].bin_pose, loaded.bin_pose)  # as given
    opened = open_dataset(folder)
    refined = opened[0]  # marked as an estimate: refined by ICP (exact here)
    assert not np.array_equal(refined.bin_pose, loaded.bin_pose)
    assert opened.shelf_report is None  # each frame is refined on its own
    assert np.abs(refined.bin_pose[:3, 3] - loaded.bin_pose[:3, 3]).max() < 0.003
    np.testing.assert_array_equal(np.isfinite(loaded.depth), np.isfinite(frame.depth))
    assert np.nanmax(np.abs(loaded.depth - frame.depth)) <= 0.0005 + 1e-7
    ours, theirs = compute_features(loaded).codes, compute_features(frame).codes
    for index, name in enumerate(FEATURES):
        changed = ours[index] != theirs[index]
        if name in ("dist2shelf", "height3d"):
            assert changed.mean() < 0.1 and np.all(np.abs(ours - theirs)[index][changed] == 1)
            assert np.all(ours[index][changed] != NO_VALUE)
        else:
            assert not changed.any(), name


def test_writer_refuses_to_clobber(tmp_path, synthetic_frames):
    frames = synthetic_frames[:2]
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    with pytest.raises(DataError, match="not empty; pass --force"):
        write_generic_dataset(frames, photos)
    write_generic_dataset(frames[:1], photos, overwrite=True)  # told to: written beside
    assert (photos / "holiday.png").read_text() == "keep"
    assert open_dataset(photos).frame_names == (frames[0].name,)
    with pytest.raises(DataError, match="is a generic data set; pass --force"):
        write_generic_dataset(frames, photos)
    write_generic_dataset(frames[1:], photos, overwrite=True)
    assert open_dataset(photos).frame_names == (frames[1].name,)
    assert sorted(p.name for p in (photos / "frames").iterdir()) == [frames[1].name]
    anything = frames[0].color[..., 0] > 0
    bad = dataclasses.replace(frames[0], name="a/b")
    with pytest.raises(DataError, match="frame name 'a/b' is not usable"):
        write_generic_dataset([frames[0], bad], photos, overwrite=True)
    with pytest.raises(DataError, match="frame 'bad': object name 'a/b' is not usable"):
        jaxseg.Frame("bad", frames[0].color, ("a/b",), bin_mask=anything, masks={"a/b": anything})
    assert open_dataset(photos).frame_names == (frames[1].name,)  # untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["photos"]  # no partial folder left
    with pytest.raises(DataError, match="two frames are named"):
        write_generic_dataset([frames[0], frames[0]], tmp_path / "twice")
    upper = dataclasses.replace(frames[1], name=frames[0].name.upper())
    with pytest.raises(DataError, match="two frames are named .+ \\(case aside\\)"):
        write_generic_dataset([frames[0], upper], tmp_path / "twice")  # one folder on macOS
    with pytest.raises(DataError, match="not written"):
        write_generic_dataset(frames, tmp_path / "split", splits={"test": ["nope"]})
    scene = tmp_path / "scene"  # an MIT scene (it needs only its cam.info.txt to be one)
    scene.mkdir()
    (scene / "cam.info.txt").write_text("# Objects: a\n")
    with pytest.raises(DataError, match="holds a data set of another format; a generic one"):
        write_generic_dataset(frames, scene, overwrite=True)  # would hide the scene
    assert sorted(p.name for p in scene.iterdir()) == ["cam.info.txt"]
    mixed = tmp_path / "mixed"  # RBO frames of both years: damaged, but still a data set
    mixed.mkdir()
    for name in ("x_bin_A.jpg", "x_bin_A.pbm", "y_bin_b.jpg"):
        (mixed / name).write_text("")
    with pytest.raises(DataError, match="holds a data set of another format"):
        write_generic_dataset(frames, mixed, overwrite=True)


def test_damaged_generic_data_sets(tmp_path, synthetic_frames):
    path = write_generic_dataset(synthetic_frames[:1], tmp_path / "data")
    name = synthetic_frames[0].name
    frame_json = path / "frames" / name / "frame.json"
    info = json.loads(frame_json.read_text())
    cases = [
        ({**info, "color": "../../../secret.png"}, "must be a relative path inside the frame"),
        ({**info, "candidates": "duck"}, "'candidates' must list object names"),
        ({**info, "intrinsics": [[1, 2], [3, 4]]}, "intrinsics must be a 3x3 list of numbers"),
        ({**info, "bin_box": {"depth": 1}}, "bin_box needs numbers"),
        ({**info, "depth": "missing.npy"}, "missing file"),
    ]
    for content, message in cases:
        frame_json.write_text(json.dumps(content))
        with pytest.raises(DataError, match=message):
            open_dataset(path)[0]
    np.save(path / "frames" / name / "objects.npy", np.array([{"a": 1}], dtype=object))
    frame_json.write_text(json.dumps({**info, "depth": "objects.npy"}))
    with pytest.raises(DataError, match="cannot read .*objects.npy"):
        open_dataset(path)[0]
    description = json.loads((path / "dataset.json").read_text())
    (path / "dataset.json").write_text(json.dumps({**description, "splits": ["a"]}))
    with pytest.raises(DataError, match="'splits' must map"):
        open_dataset(path)
    (path / "dataset.json").write_text(json.dumps({**description, "splits": {"a": ["nope"]}}))
    with pytest.raises(DataError, match="split 'a' names unknown frame 'nope'"):
        open_dataset(path)
    (path / "dataset.json").write_text(json.dumps({**description, "version": 7}))
    with pytest.raises(DataError, match="version 7; this jaxseg reads version 1"):
        open_dataset(path)


@pytest.mark.slow
def test_show_draws_one_picture_per_frame(tmp_path, capsys, synthetic_frames):
    data = write_generic_dataset(synthetic_frames[:2], tmp_path / "data")
    out = tmp_path / "pictures"
    assert main(["-q", "show", str(data), "--frames", "1", "-o", str(out)]) == 0
    pictures = sorted(out.glob("*.png"))
    assert [p.stem for p in pictures] == [synthetic_frames[1].name]
    image = cv2.imread(str(pictures[0]))
    assert image.shape[0] > 800 and image.shape[1] > 1000
    assert main(["-q", "convert", str(data), str(out)]) == 2  # a folder of other files
    assert "not empty; pass --force" in capsys.readouterr().err
