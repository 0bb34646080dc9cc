"""jaxseg import (a user's files -> a generic data set), and the degraded paths around it: frames
without 3D information, a failed shelf refinement, evaluating unlabelled or training frames."""

from __future__ import annotations

import dataclasses
import json
import re
import shlex
import sys
from pathlib import Path
from unittest import mock

import numpy as np
import pytest

import jaxseg
from jaxseg.cli import main
from jaxseg.errors import DataError
from jaxseg.features import compute_features
from jaxseg.files import write_png
from jaxseg.io.importer import (
    NO_BIN_NOTE,
    Labels,
    frame_key,
    import_frames,
    pair_files,
    read_label_values,
)
from jaxseg.io.rig import (
    parse_box_numbers,
    parse_intrinsics_numbers,
    place_bin,
    read_bin_file,
    read_intrinsics,
)

ROOT = Path(__file__).resolve().parents[1]


def user_files(frames, folder: Path, *, instance: bool = False) -> dict:
    """Frames as a user has them: colour PNGs, millimetre depth PNGs, label PNGs (per object,
    or one instance PNG per frame with a name map), a camera_info JSON and the camera poses in
    the bin frame (the synthetic bin's frame is the measured box's)."""
    for sub in ("rgb", "depth", "labels"):
        (folder / sub).mkdir(parents=True, exist_ok=True)
    objects = sorted({obj for frame in frames for obj in frame.candidates})
    poses = {}
    for frame in frames:
        write_png(folder / "rgb" / f"{frame.name}_rgb.png", frame.color)
        depth = np.where(np.isfinite(frame.depth), np.round(frame.depth * 1000), 0)
        write_png(folder / "depth" / f"{frame.name}_depth.png", depth.astype(np.uint16))
        if instance:
            labels = np.zeros(frame.shape, np.uint8)
            for obj, mask in frame.masks.items():
                labels[mask] = objects.index(obj) + 1
            write_png(folder / "labels" / f"{frame.name}.png", labels)
        else:
            for obj, mask in frame.masks.items():
                write_png(folder / "labels" / f"{frame.name}_{obj}.png", mask.astype(np.uint8) * 9)
        poses[frame.name] = frame.bin_from_camera.tolist()
    (folder / "camera_info.json").write_text(
        json.dumps({"K": frames[0].intrinsics.ravel().tolist()})
    )
    (folder / "poses.json").write_text(json.dumps(poses))
    (folder / "names.json").write_text(json.dumps({i + 1: o for i, o in enumerate(objects)}))
    return {"objects": objects}


def test_frame_names_and_pairing(tmp_path):
    assert frame_key(Path("frame-000003.color.png")) == "frame-000003"
    assert frame_key(Path("0007_depth.png")) == "0007"
    assert frame_key(Path("rgb-12.png")) == "12"
    colours = [Path("c/a_rgb.png"), Path("c/b_rgb.png")]
    depths = [Path("d/a_depth.png"), Path("d/c_depth.png")]
    with pytest.raises(DataError, match=r"colour without depth: c/b_rgb.png; depth without "):
        pair_files(colours, depths)
    assert [key for key, _, _ in pair_files(colours, depths, "order")] == ["a", "b"]
    with pytest.raises(DataError, match="2 colour files but 1 depth file.*unpaired: c/b_rgb"):
        pair_files(colours, depths[:1], "order")
    with pytest.raises(DataError, match="make the same frame name 'a'"):
        pair_files([Path("a.color.png"), Path("a.rgb.png")], None)


def test_camera_and_bin_inputs(tmp_path):
    assert parse_intrinsics_numbers("600,610,320,240")[1, 1] == 610
    with pytest.raises(DataError, match="intrinsics fy must be a number"):
        parse_intrinsics_numbers("600,x,320,240")
    K = [500, 0, 320, 0, 500, 240, 0, 0, 1]
    files = {
        "info.json": {"K": K},
        "calib.json": {"camera_matrix": {"rows": 3, "cols": 3, "data": K}},
        "camera.json": {"fx": 500, "fy": 500, "cx": 320, "cy": 240, "depth_scale": 0.1},
        "scene_camera.json": {"0": {"cam_K": K, "depth_scale": 0.1}},
    }
    for name, content in files.items():
        (tmp_path / name).write_text(json.dumps(content))
        read = read_intrinsics(tmp_path / name)
        assert read.for_frame(0, name)[0, 2] == 320, name
    assert read_intrinsics(tmp_path / "camera.json").depth_scale == pytest.approx(1e-4)
    (tmp_path / "bad.json").write_text(json.dumps({"K": K[:8]}))
    with pytest.raises(DataError, match="bad.json: K must be 9 numbers"):
        read_intrinsics(tmp_path / "bad.json")
    box = parse_box_numbers("0.3,0.25,0.42")
    assert (box.right, box.left, box.floor, box.ceiling, box.depth) == (-0.15, 0.15, 0, 0.25, 0.42)
    with pytest.raises(DataError, match="bin box height must be positive"):
        parse_box_numbers("0.3,-0.25,0.42")
    pose = np.eye(4)
    pose[:3, 3] = [0.1, 0.2, 0.3]
    (tmp_path / "pose.json").write_text(json.dumps(pose.tolist()))
    fixed = place_bin(box, bin_in_camera=tmp_path / "pose.json")
    np.testing.assert_allclose(fixed.bin_from_camera("any")[:3, 3], [-0.1, -0.2, -0.3])
    (tmp_path / "bin.json").write_text(json.dumps({"box": box._asdict(), "camera_in_bin": {}}))
    with pytest.raises(DataError, match="bin.json: camera_in_bin must be a 4x4 or map"):
        read_bin_file(tmp_path / "bin.json")
    (tmp_path / "bin.json").write_text(json.dumps({"box": {"width": 1, "height": 1}}))
    with pytest.raises(DataError, match="bin.json: box needs width, height, depth"):
        read_bin_file(tmp_path / "bin.json")


@pytest.mark.parametrize("instance", [False, True])
def test_imported_frames_give_the_features_of_the_originals(tmp_path, synthetic_frames, instance):
    frames = synthetic_frames[:3]
    given = user_files(frames, tmp_path / "user", instance=instance)
    user = tmp_path / "user"
    labels = (
        Labels(f"{user}/labels/{{frame}}.png", read_label_values(user / "names.json"))
        if instance
        else Labels(f"{user}/labels/{{frame}}_{{object}}.png")
    )
    imported = import_frames(
        tmp_path / "data",
        color=user / "rgb",
        depth=f"{user}/depth/*.png",
        depth_scale=0.001,
        intrinsics=read_intrinsics(user / "camera_info.json"),
        bin=place_bin(frames[0].bin_box, camera_in_bin=user / "poses.json"),
        labels=labels,
    )
    assert imported.frames == tuple(frame.name for frame in frames) == imported.labelled
    assert imported.notes == ()
    data = jaxseg.open_dataset(imported.folder)
    for original, index in zip(frames, range(len(frames))):
        frame = data[index]
        assert frame.candidates == tuple(given["objects"])  # every object named in the labels
        for obj in original.candidates:
            np.testing.assert_array_equal(frame.masks[obj], original.masks[obj])
        ours, theirs = compute_features(frame), compute_features(original)
        assert ours.crop == theirs.crop
        np.testing.assert_array_equal(ours.codes[:3], theirs.codes[:3])  # colour, edge, miss3d
        same = np.mean(ours.codes[3:] == theirs.codes[3:], axis=(1, 2))  # depth rounded to mm
        assert np.all(same > 0.9), same


def test_without_a_bin_the_frames_say_what_they_lack(tmp_path, synthetic_frames):
    user_files(synthetic_frames[:2], tmp_path / "user")
    imported = import_frames(
        tmp_path / "data",
        color=tmp_path / "user" / "rgb",
        objects=["red_cereal_box", "white_cards", "blue_can", "orange_duck", "green_sponge"],
    )
    assert imported.notes == (NO_BIN_NOTE,) and imported.labelled == ()
    frame = jaxseg.open_dataset(imported.folder)[0]
    assert frame.bin_mask.all() and frame.depth is None and frame.masks is None
    (warning,) = [w for w in jaxseg.frame.frame_warnings(frame) if "3D" in w]
    assert "dist2shelf, height3d and height2d are missing" in warning
    with pytest.raises(DataError, match="not among the objects named"):
        import_frames(
            tmp_path / "other",
            color=tmp_path / "user" / "rgb",
            labels=Labels(f"{tmp_path}/user/labels/{{frame}}_{{object}}.png"),
            objects=["blue_can"],
        )


def test_bad_depth_scale_and_labels_are_named(tmp_path, synthetic_frames):
    user_files(synthetic_frames[:1], tmp_path / "user")
    user = tmp_path / "user"
    common = {"color": user / "rgb", "depth": user / "depth", "objects": ["blue_can"]}
    wrong = r"_depth.png: median depth .* m is outside 0.1-10 m.* \(0.001 metres per unit, not 1"
    with pytest.raises(DataError, match=wrong):
        import_frames(tmp_path / "a", depth_scale=1, **common)
    with pytest.raises(DataError, match="need a depth scale"):
        import_frames(tmp_path / "a", **common)
    with pytest.raises(DataError, match="matches no file of any frame"):
        import_frames(
            tmp_path / "a", depth_scale=0.001, labels=Labels("x/{frame}_{object}.png"), **common
        )
    (user / "names.json").write_text(json.dumps({"1": "blue_can"}))
    pattern = f"{user}/labels/{synthetic_frames[0].name}_blue_can.png".replace(
        synthetic_frames[0].name, "{frame}"
    )
    imported = import_frames(
        tmp_path / "b", depth_scale=0.001, labels=Labels(pattern, {9: "blue_can"}), **common
    )
    assert imported.labelled == (synthetic_frames[0].name,)
    with pytest.raises(DataError, match=r"blue_can.png: pixel value 9 is not in the name map"):
        import_frames(
            tmp_path / "c", depth_scale=0.001, labels=Labels(pattern, {1: "blue_can"}), **common
        )


def test_a_failed_shelf_refinement_keeps_the_given_pose_and_names_the_frame(synthetic_frames):
    from jaxseg.shelf.stage import TrackedFrames

    frame = synthetic_frames[0]
    sparse = np.full(frame.shape, np.nan, np.float32)
    sparse[::40, ::40] = frame.depth[::40, ::40]  # far too few points on the walls
    frames = [dataclasses.replace(frame, depth=sparse, pose_is_estimate=True)]

    class Reader:
        name, format, notes, frame_names = "few", "test", (), (frame.name,)

        def __len__(self):
            return 1

        def __getitem__(self, index):
            return frames[index]

    tracked = TrackedFrames(Reader(), None)
    np.testing.assert_array_equal(tracked[0].bin_pose, frame.bin_pose)
    (line,) = jaxseg.runs.shelf_warnings(tracked)
    assert line.startswith(f"frame {frame.name!r}: shelf refinement failed (")
    assert line.endswith("it keeps the given bin pose")


@pytest.mark.slow
def test_evaluate_refuses_unlabelled_frames_and_warns_about_training_frames(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg.io import write_generic_dataset

    blind = dataclasses.replace(synthetic_frames[1], masks=None)
    data = write_generic_dataset([synthetic_frames[0], blind, synthetic_frames[2]], tmp_path / "d")
    model = tmp_path / "model.json"
    info = jaxseg.runs.training_info(data, "0-1")
    jaxseg.save_model(dataclasses.replace(synthetic_model, info=info), model)
    assert main(["-q", "evaluate", str(model), str(data)]) == 2
    error = capsys.readouterr().err
    assert f"error: 1 frame of the 3 to score has no labels: {blind.name}; select" in error
    assert main(["-q", "evaluate", str(model), str(data), "--frames", "0,2"]) == 0
    error = capsys.readouterr().err
    assert f"warning: 1 test frame of 2 ({synthetic_frames[0].name}) is a training frame" in error


@pytest.mark.slow
def test_info_says_which_features_a_model_did_not_use(tmp_path, capsys, synthetic_model):
    counts = synthetic_model.counts.copy()
    counts[:, 3:] = 0  # as fitted on frames without 3D information
    blind = dataclasses.replace(synthetic_model, counts=counts)
    assert blind.features_without_data == ("dist2shelf", "height3d", "height2d")
    assert synthetic_model.features_without_data == ()
    jaxseg.save_model(blind, tmp_path / "m.json")
    assert main(["info", str(tmp_path / "m.json")]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].endswith("features color,edge,miss3d")
    assert lines[1].startswith("  not used: dist2shelf,height3d,height2d (no training pixel")


def readme_commands() -> list[list[str]]:
    """The commands of the README's "Your own frames" example."""
    text = (ROOT / "README.md").read_text()
    section = text.split("## Your own frames", 1)[1].split("\n## ", 1)[0]
    block = section.split("```bash\n", 1)[1].split("```", 1)[0]
    return [shlex.split(line) for line in block.replace("\\\n", " ").splitlines() if line]


def _run_example(argv: list[str]) -> None:
    """Run an experiments/ script as ``python SCRIPT ARGS`` would, in this process (its output
    unseen): JAX's start-up is paid once."""
    import contextlib
    import io
    import runpy

    with mock.patch.object(sys, "argv", argv), contextlib.redirect_stdout(io.StringIO()):
        runpy.run_path(argv[0], run_name="__main__")


@pytest.mark.slow
@pytest.mark.real_data
def test_the_readme_own_frames_example_runs(tmp_path, monkeypatch):
    from tests.conftest import BIN_B, shared_path

    shared_path(BIN_B)
    monkeypatch.chdir(tmp_path)
    commands = readme_commands()
    assert [c[0] for c in commands] == ["python", "jaxseg", "jaxseg", "jaxseg", "jaxseg"]
    assert commands[0][1] == "experiments/make_own_frames_example.py"
    commands[0] = [sys.executable, str(ROOT / commands[0][1]), *commands[0][2:], "--frames", "0-4"]
    for command in commands[1:]:  # a few frames: fit on 0-2, segment and score 3-4
        if "--frames" in command:
            place = command.index("--frames") + 1
            command[place] = "0-2" if command[place] == "0-7" else "3-4"
    _run_example(commands[0][1:])
    for command in commands[1:]:
        assert main(["-q", *command[1:]]) == 0, command
    assert (tmp_path / "own-segments" / "frame-000003" / "overlay.png").is_file()


def test_a_label_file_belongs_to_one_frame(tmp_path, synthetic_frames):
    frame = synthetic_frames[0]
    (tmp_path / "labels").mkdir()
    for name in ("a", "a_b"):
        write_png(tmp_path / f"{name}.png", frame.color)
    write_png(tmp_path / "labels" / "a_cup.png", np.ones(frame.shape, np.uint8))
    write_png(tmp_path / "labels" / "a_b_cup.png", np.ones(frame.shape, np.uint8))
    imported = import_frames(
        tmp_path / "data",
        color=f"{tmp_path}/*.png",
        labels=Labels(f"{tmp_path}/labels/{{frame}}_{{object}}.png"),
    )
    data = jaxseg.open_dataset(imported.folder)
    assert [data.frame_candidates(i) for i in range(2)] == [("cup",), ("cup",)]


@pytest.mark.slow
@pytest.mark.real_data
def test_a_scene_whose_refinement_fails_keeps_its_pose(monkeypatch):
    from jaxseg.shelf import stage
    from tests.conftest import BIN_B, shared_path

    def fails(*args, **kwargs):
        raise stage.IcpError("shelf refinement needs both side walls in view: only 87 points")

    monkeypatch.setattr(stage, "refine_bin_pose", fails)
    scene = jaxseg.open_dataset(shared_path(BIN_B), refine_shelf=True)
    np.testing.assert_array_equal(scene.bin_pose, scene.reader.bin_pose)
    assert scene.shelf_report is None
    (line,) = jaxseg.runs.shelf_warnings(scene)
    assert line.startswith(
        "scene apc2016-mit-binB: shelf refinement failed (shelf refinement needs"
    )


@pytest.mark.slow
def test_fit_warns_about_a_frame_whose_refinement_failed(tmp_path, capsys, synthetic_frames):
    from jaxseg.io import write_generic_dataset

    first, second = synthetic_frames[:2]
    sparse = np.full(first.shape, np.nan, np.float32)
    sparse[::40, ::40] = first.depth[::40, ::40]
    few = dataclasses.replace(first, depth=sparse, pose_is_estimate=True)
    data = write_generic_dataset([few, second], tmp_path / "data")
    assert main(["-q", "fit", str(data), "-o", str(tmp_path / "m.json")]) == 0
    error = capsys.readouterr().err
    assert f"warning: frame {first.name!r}: shelf refinement failed (shelf refinement" in error


# ---- own frames without guesswork (issue 33) -----------------------------------------------

ROS1_YAML = """image_width: {w}
image_height: {h}
camera_name: narrow_stereo
camera_matrix:
  rows: 3
  cols: 3
  data: [{fx}, 0.0, {cx},
         0.0, {fy}, {cy}, 0.0, 0.0, 1.0]
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.1, 0, 0, 0, 0]
"""
ROS2_YAML = "header:\n  frame_id: camera\nheight: {h}\nwidth: {w}\nd:\n- 0.0\nk:\n" + "".join(
    f"- {{{key}}}\n" for key in ("fx", "z", "cx", "z", "fy", "cy", "z", "z", "one")
)
CAM_INFO = """# Environment: shelf
# Bin ID: B

# Color camera intrinsic matrix
 {fx} 0 {cx}
 0 {fy} {cy}
 0 0 1

# Depth camera intrinsic matrix
 1 0 0
 0 1 0
 0 0 1
"""


def test_intrinsics_in_every_format_give_one_matrix(tmp_path):
    values = {"fx": 612.5, "fy": 611.0, "cx": 318.0, "cy": 241.5, "w": 640, "h": 480}
    K = [[612.5, 0, 318.0], [0, 611.0, 241.5], [0, 0, 1]]
    files = {
        "ros.yaml": ROS1_YAML.format(**values),
        "ros2.yml": ROS2_YAML.format(**values, z=0.0, one=1.0),
        "cam.info.txt": CAM_INFO.format(**values),
        "matrix.json": json.dumps(K),
    }
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    np.save(tmp_path / "matrix.npy", np.array(K))
    for name in [*files, "matrix.npy"]:
        read = read_intrinsics(tmp_path / name)
        np.testing.assert_array_equal(read.matrix, K, err_msg=name)
        assert read.size == ((640, 480) if "yaml" in name or "yml" in name else None), name
    np.testing.assert_array_equal(parse_intrinsics_numbers("612.5,611,318,241.5"), K)
    (tmp_path / "short.yaml").write_text("camera_matrix:\n  data: [1, 0, 0, 1]\n")
    with pytest.raises(DataError, match="short.yaml: the camera matrix must be 9 numbers, got 4"):
        read_intrinsics(tmp_path / "short.yaml")
    (tmp_path / "bad.yaml").write_text("K: [600, 0, 320, 0, x, 240, 0, 0, 1]\n")
    with pytest.raises(DataError, match="bad.yaml: camera matrix entry 5 must be a number"):
        read_intrinsics(tmp_path / "bad.yaml")


def test_intrinsics_for_images_of_another_size_are_refused(tmp_path, synthetic_frames):
    user_files(synthetic_frames[:1], tmp_path / "user")
    user = tmp_path / "user"
    K = synthetic_frames[0].intrinsics
    values = {"fx": K[0, 0], "fy": K[1, 1], "cx": K[0, 2], "cy": K[1, 2], "w": 1280, "h": 720}
    (user / "camera.yaml").write_text(ROS1_YAML.format(**values))
    with pytest.raises(DataError, match=r"_rgb.png is 320 x 240, but the intrinsics are for 1280"):
        import_frames(
            tmp_path / "data",
            color=user / "rgb",
            intrinsics=read_intrinsics(user / "camera.yaml"),
            objects=["blue_can"],
        )


def test_label_names_inline_or_from_a_file(tmp_path):
    import argparse

    from jaxseg.cli.importing import labels_option

    (tmp_path / "names.json").write_text('{"1": "cup", "2": "book"}')
    for given in ['{"1": "cup", "2": "book"}', str(tmp_path / "names.json")]:
        args = argparse.Namespace(labels="l/{frame}.png", label_names=given)
        assert labels_option(args).values == {1: "cup", 2: "book"}, given
    args = argparse.Namespace(labels="l/{frame}.png", label_names='{"0": "cup"}')
    with pytest.raises(DataError, match="--label-names: '0' is not a pixel value from 1 to 65535"):
        labels_option(args)
    args = argparse.Namespace(labels="l/{frame}.png", label_names='{"1": "cup"')
    with pytest.raises(DataError, match="--label-names"):
        labels_option(args)


def world_poses(frames, folder: Path, moving_bin: bool = False) -> tuple[Path, Path]:
    """The frames' bin-to-world and camera-to-world poses as JSON files."""
    bins = {f.name: f.bin_pose.tolist() for f in frames} if moving_bin else frames[0].bin_pose
    (folder / "bin_to_world.json").write_text(json.dumps(bins if moving_bin else bins.tolist()))
    cameras = {f.name: f.camera_pose.tolist() for f in frames}
    (folder / "camera_to_world.json").write_text(json.dumps(cameras))
    return folder / "bin_to_world.json", folder / "camera_to_world.json"


@pytest.mark.parametrize("moving_bin", [False, True])
def test_poses_to_the_world_give_the_camera_in_the_bin(tmp_path, synthetic_frames, moving_bin):
    frames = synthetic_frames[:3]
    if not moving_bin:  # one bin pose for all: give each camera its pose to that bin
        frames = [
            dataclasses.replace(
                f, bin_pose=frames[0].bin_pose, camera_pose=frames[0].bin_pose @ f.bin_from_camera
            )
            for f in frames
        ]
    bin_to_world, camera_to_world = world_poses(frames, tmp_path, moving_bin)
    placed = place_bin(
        frames[0].bin_box, bin_to_world=bin_to_world, camera_to_world=camera_to_world
    )
    for frame in frames:
        expected = np.linalg.inv(frame.bin_pose) @ frame.camera_pose
        np.testing.assert_allclose(placed.bin_from_camera(frame.name), expected, atol=1e-12)
    with pytest.raises(DataError, match="place the bin one way"):
        place_bin(frames[0].bin_box, bin_to_world=bin_to_world)


def test_poses_from_a_cam_info_file(tmp_path):
    from tests.conftest import BIN_B, shared_path

    try:
        cam_info = shared_path(BIN_B) / "cam.info.txt"
    except BaseException:  # noqa: BLE001  (skipped: the real data is absent)
        pytest.skip("real data absent")
    placed = place_bin(
        parse_box_numbers("0.295,0.258,0.429"), bin_to_world=cam_info, camera_to_world=cam_info
    )
    assert len(placed.per_frame) == 15
    from jaxseg.io.mit import parse_cam_info

    info = parse_cam_info(cam_info.read_text())
    expected = np.linalg.inv(info["bin_pose"]) @ info["poses"]["frame-000003"]
    np.testing.assert_allclose(placed.bin_from_camera("frame-000003"), expected)


def test_eight_bit_depth_is_refused(tmp_path, synthetic_frames):
    user_files(synthetic_frames[:1], tmp_path / "user")
    user = tmp_path / "user"
    (path,) = (user / "depth").iterdir()
    centimetres = np.nan_to_num(np.clip(synthetic_frames[0].depth * 100, 0, 255))
    write_png(path, centimetres.astype(np.uint8))
    with pytest.raises(DataError, match=r"_depth.png: 8-bit depth \(uint8: 256 levels\)"):
        import_frames(
            tmp_path / "data",
            color=user / "rgb",
            depth=user / "depth",
            depth_scale=0.01,
            objects=["blue_can"],
        )


def own_import(tmp_path, frames, **changes):
    """``import_frames`` of ``frames`` as a user's files, with a bin; ``changes`` override."""
    user, dest = tmp_path / "user", tmp_path / changes.pop("dest", "data")
    if not user.exists():
        user_files(frames, user)
    options = {
        "color": user / "rgb",
        "depth": user / "depth",
        "depth_scale": 0.001,
        "intrinsics": read_intrinsics(user / "camera_info.json"),
        "bin": place_bin(frames[0].bin_box, camera_in_bin=user / "poses.json"),
        "labels": Labels(f"{user}/labels/{{frame}}_{{object}}.png"),
        **changes,
    }
    return import_frames(dest, **options)


def test_depth_or_poses_that_miss_the_bin_are_refused_with_the_likely_fix(
    tmp_path, synthetic_frames
):
    frames = synthetic_frames[:2]
    own_import(tmp_path, frames)  # as given: plausible
    with pytest.raises(
        DataError,
        match=r"median depth .* but the pose puts the camera .* m from "
        r"the bin's centre \(\d.\d x\).*0.001 metres per unit, not 0.01\?",
    ):
        own_import(tmp_path, frames, dest="ten", depth_scale=0.01)
    poses = json.loads((tmp_path / "user" / "poses.json").read_text())
    inverse = {name: np.linalg.inv(pose).tolist() for name, pose in poses.items()}
    (tmp_path / "inverse.json").write_text(json.dumps(inverse))
    turned = place_bin(frames[0].bin_box, camera_in_bin=tmp_path / "inverse.json")
    with pytest.raises(
        DataError,
        match=r"of the depth points lie within 0.1 m of the bin box.*"
        r"the pose is given the other way round \(its inverse puts (9\d|100)% of the points in",
    ):
        own_import(tmp_path, frames, dest="turned", bin=turned)
    kept = own_import(
        tmp_path, frames, dest="kept", depth_scale=0.01, accept_implausible_depth=True
    )
    assert kept.notes[-1].startswith("depth kept as imported although implausible")
    data = jaxseg.open_dataset(kept.folder)
    assert np.nanmedian(data[0].depth) > 4  # kept as it was (10 x), and read


def test_the_generic_reader_refuses_implausible_depth_too(tmp_path, synthetic_frames):
    from jaxseg.io import write_generic_dataset

    frame = synthetic_frames[0]
    far = dataclasses.replace(frame, depth=frame.depth * 10)
    folder = write_generic_dataset([synthetic_frames[1], far], tmp_path / "d")
    data = jaxseg.io.read_dataset(folder)
    data[0]
    with pytest.raises(
        DataError,
        match=rf"d: frame {frame.name}: median depth .* \(\d+.\d x\).*"
        "re-import it with --accept-implausible-depth",
    ):
        data[1]
    assert main(["-q", "fit", str(folder), "-o", str(tmp_path / "m.json")]) == 2


@pytest.mark.slow
@pytest.mark.real_data
def test_bin_box_auto_estimates_the_box_and_says_so(tmp_path, capsys, monkeypatch):
    from tests.conftest import BIN_B, shared_path

    truth = jaxseg.open_dataset(shared_path(BIN_B))[0].bin_box
    user = tmp_path / "user"
    example = ROOT / "experiments" / "make_own_frames_example.py"
    monkeypatch.chdir(tmp_path)
    _run_example([str(example), str(user), "--frames", "0,4,8,12"])
    argv = ["-q", "import", str(tmp_path / "data"), "--color", str(user / "color")]
    argv += ["--depth", str(user / "depth"), "--depth-scale", "0.001", "--objects", "a"]
    argv += ["--intrinsics", str(user / "camera_info.json"), "--bin-box", "auto"]
    assert main([*argv, "--camera-pose", str(user / "camera_poses.json")]) == 0
    assert (
        "warning: bin box estimated from the depth of 4 frames at import" in capsys.readouterr().err
    )
    notes = json.loads((tmp_path / "data" / "dataset.json").read_text())["notes"]
    assert notes[0].startswith("bin box estimated from the depth of 4 frames")
    box = jaxseg.io.read_dataset(tmp_path / "data")[0].bin_box
    width, height = box.left - box.right, box.ceiling - box.floor
    assert abs(width - (truth.left - truth.right)) < 0.03, box
    assert abs(box.depth - truth.depth) < 0.03, box
    assert abs(height - (truth.ceiling - truth.floor)) < 0.06, box


@pytest.mark.real_data
def test_mit_raw_depth_read_as_plain_numbers_is_refused(tmp_path, capsys):
    """The issue's case: MIT's bit-rotated depth PNGs imported with 0.0001 m per unit (median
    4.1-4.4 m; the truth is 0.52-0.55 m), intrinsics and poses from its cam.info.txt."""
    from tests.conftest import BIN_B, shared_path

    scene = shared_path(BIN_B)
    cam_info = str(scene / "cam.info.txt")
    argv = ["-q", "import", str(tmp_path / "data"), "--color", f"{scene}/*.color.png"]
    argv += ["--depth", f"{scene}/*.depth.png", "--depth-scale", "0.0001", "--objects", "a"]
    argv += ["--intrinsics", cam_info, "--bin-to-world", cam_info, "--camera-to-world", cam_info]
    assert main([*argv, "--bin-box", "0.295,0.258,0.429"]) == 2
    (line,) = capsys.readouterr().err.splitlines()
    wrong = r"frame-000000.depth.png: median depth 4.\d+ m, but the pose puts the camera 0.5\d m"
    assert re.search(wrong, line), line
    assert "multiples of 8, as MIT-Princeton's bit-rotated depth PNGs" in line
    assert not (tmp_path / "data").exists()


def test_world_poses_given_the_other_way_round_are_named(tmp_path, synthetic_frames):
    frames = synthetic_frames[:2]
    bin_to_world, camera_to_world = world_poses(frames, tmp_path, moving_bin=True)
    own_import(
        tmp_path,
        frames,
        bin=place_bin(
            frames[0].bin_box, bin_to_world=bin_to_world, camera_to_world=camera_to_world
        ),
    )  # as given: plausible
    turned = {f.name: np.linalg.inv(f.bin_pose).tolist() for f in frames}  # world-to-bin
    bin_to_world.write_text(json.dumps(turned))
    placed = place_bin(
        frames[0].bin_box, bin_to_world=bin_to_world, camera_to_world=camera_to_world
    )
    with pytest.raises(
        DataError,
        match=r"--bin-to-world and --camera-to-world: the bin's pose is "
        r"given the other way round \(world-to-bin; that puts \d+% of the points in the box\)",
    ):
        own_import(tmp_path, frames, dest="turned", bin=placed)


def test_the_box_estimate_finds_a_synthetic_bins_walls(synthetic_frames):
    from jaxseg.io.bin_estimate import bin_points, estimate_box

    frames = synthetic_frames[:6]
    points = [bin_points(f.depth, f.intrinsics, f.bin_from_camera) for f in frames]
    box, truth = estimate_box(np.concatenate(points)), frames[0].bin_box
    for field in ("depth", "right", "left", "ceiling"):
        assert abs(getattr(box, field) - getattr(truth, field)) < 0.01, (field, box, truth)
    with pytest.raises(DataError, match="--bin-box auto: only 0 depth points lie ahead"):
        estimate_box(points[0] - [5.0, 0, 0])  # the poses put the bin far from the points
