"""The BOP scene reader, on small BOP-layout scenes written here from synthetic and binB frames;
and PLY files (BOP's models are meshes) read through plyfile in any element order."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import jaxseg
from jaxseg.errors import DataError
from jaxseg.features import compute_features
from jaxseg.files import write_png
from jaxseg.io import BopScene, read_dataset
from jaxseg.io.bop import BIN_FILE, NAMES_FILE
from jaxseg.io.ply import read_ply_points

DEPTH_SCALE = 0.1  # BOP's unit: depth x depth_scale = millimetres


def write_bop_scene(frames, folder: Path, *, bin_file: bool = True, names: bool = True) -> Path:
    """A BOP scene: image ids 0.., rgb/, depth/ (0.1 mm), mask_visib/ per object, the three JSON
    files, object ids 1.. by name; with ``bin_file`` a jaxseg-bin.json of the frames' bin."""
    for sub in ("rgb", "depth", "mask_visib"):
        (folder / sub).mkdir(parents=True)
    objects = sorted({obj for frame in frames for obj in frame.candidates})
    camera, gt, gt_info, poses = {}, {}, {}, {}
    for image_id, frame in enumerate(frames):
        stem = f"{image_id:06d}"
        write_png(folder / "rgb" / f"{stem}.png", frame.color)
        units = np.where(np.isfinite(frame.depth), np.round(frame.depth * 1e4), 0)
        write_png(folder / "depth" / f"{stem}.png", units.astype(np.uint16))
        camera[str(image_id)] = {
            "cam_K": frame.intrinsics.ravel().tolist(),
            "depth_scale": DEPTH_SCALE,
        }
        gt[str(image_id)] = [
            {"obj_id": objects.index(obj) + 1, "cam_R_m2c": [1, 0, 0, 0, 1, 0, 0, 0, 1]}
            for obj in frame.candidates
        ]
        gt_info[str(image_id)] = [
            {"px_count_visib": int(frame.masks[o].sum())} for o in frame.candidates
        ]
        for k, obj in enumerate(frame.candidates):
            mask = frame.masks[obj].astype(np.uint8) * 255
            write_png(folder / "mask_visib" / f"{stem}_{k:06d}.png", mask)
        poses[str(image_id)] = frame.bin_from_camera.tolist()
    for name, content in (
        ("scene_camera.json", camera),
        ("scene_gt.json", gt),
        ("scene_gt_info.json", gt_info),
    ):
        (folder / name).write_text(json.dumps(content))
    if bin_file:
        box = frames[0].bin_box._asdict()
        (folder / BIN_FILE).write_text(json.dumps({"box": box, "camera_in_bin": poses}))
    if names:
        (folder.parent / NAMES_FILE).write_text(
            json.dumps({str(i + 1): obj for i, obj in enumerate(objects)})
        )
    return folder


def check_same_frames(scene, originals) -> None:
    assert len(scene) == len(originals)
    for index, original in enumerate(originals):
        frame = scene[index]
        assert frame.name == f"{index:06d}"
        assert set(frame.candidates) == set(original.candidates)
        for obj in original.candidates:
            np.testing.assert_array_equal(frame.masks[obj], original.masks[obj])
        ours, theirs = compute_features(frame), compute_features(original)
        assert ours.crop == theirs.crop
        np.testing.assert_array_equal(ours.codes[:3], theirs.codes[:3])
        same = np.mean(ours.codes[3:] == theirs.codes[3:], axis=(1, 2))
        assert np.all(same > 0.95), same  # depth in 0.1 mm: a few codes move by one


@pytest.mark.slow
def test_a_bop_scene_reads_as_its_frames(tmp_path, synthetic_frames):
    frames = synthetic_frames[:3]
    folder = write_bop_scene(frames, tmp_path / "test" / "000001")
    scene = read_dataset(folder)
    assert isinstance(scene, BopScene) and scene.notes == ()
    assert scene.depth_scale == pytest.approx(1e-4)
    assert scene.frame_labelled(0) and scene.frame_candidates(0) == tuple(
        sorted(frames[0].candidates)
    )
    check_same_frames(scene, frames)
    assert jaxseg.open_dataset(folder)[1].bin_box == frames[1].bin_box


@pytest.mark.slow
def test_bop_without_a_bin_or_names_or_masks(tmp_path, synthetic_frames):
    frames = synthetic_frames[:2]
    folder = write_bop_scene(frames, tmp_path / "scene", bin_file=False, names=False)
    scene = read_dataset(folder)
    (note,) = scene.notes
    assert f"{BIN_FILE} is absent" in note and "dist2shelf, height3d and height2d" in note
    frame = scene[0]
    assert frame.bin_mask.all() and not frame.has_geometry
    assert all(name.startswith("obj_00000") for name in frame.candidates)
    (folder / "mask_visib" / "000001_000001.png").unlink()
    with pytest.raises(DataError, match="000001_000001.png is missing"):
        scene[1]
    for path in (folder / "mask_visib").glob("000001_*.png"):
        path.unlink()
    assert scene[1].masks is None and not scene.frame_labelled(1)
    (tmp_path / NAMES_FILE).write_text(json.dumps({"1": "blue_can"}))
    with pytest.raises(DataError, match=f"{NAMES_FILE}: no name for object id 2"):
        BopScene(folder)
    with pytest.raises(DataError, match="the object names: no name for object id 2"):
        BopScene(folder, names={1: "blue_can"})
    camera = json.loads((folder / "scene_camera.json").read_text())
    camera["1"]["depth_scale"] = 1.0
    (folder / "scene_camera.json").write_text(json.dumps(camera))
    with pytest.raises(DataError, match="scene_camera.json: images differ in depth_scale"):
        read_dataset(folder)


@pytest.mark.real_data
def test_a_bop_scene_of_bin_b_frames(tmp_path, bin_b):
    frames = [bin_b[index] for index in (0, 9)]
    folder = write_bop_scene(frames, tmp_path / "binB-bop" / "000000")
    check_same_frames(read_dataset(folder), frames)


POINTS = np.array([[0.0, 1.0, 2.0], [3.0, 4.0, 5.0], [6.5, 7.5, 8.5]], np.float32)


@pytest.mark.parametrize("fmt", ["ascii", "binary_big_endian"])
def test_ply_faces_before_vertices(tmp_path, fmt):
    header = (
        f"ply\nformat {fmt} 1.0\nelement face 1\nproperty list uchar int vertex_indices\n"
        "element vertex 3\nproperty float x\nproperty float y\nproperty float z\nend_header\n"
    )
    if fmt == "ascii":
        body = "3 0 1 2\n" + "".join(" ".join(map(str, row)) + "\n" for row in POINTS)
        data = (header + body).encode()
    else:
        face = bytes([3]) + np.array([0, 1, 2], ">i4").tobytes()
        data = header.encode() + face + POINTS.astype(">f4").tobytes()
    (tmp_path / "model.ply").write_bytes(data)
    np.testing.assert_array_equal(read_ply_points(tmp_path / "model.ply"), POINTS)
