"""What a user says about the camera and the bin, read and checked once: intrinsics (four
numbers, a ROS ``camera_info``-style JSON, a BOP ``scene_camera.json`` or ``camera.json``), and
the bin (a measured box with the camera's pose in the bin frame, or the bin's pose in the
camera's frame for a fixed camera)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import NamedTuple

import numpy as np

from ..checks import check_bin_box, check_pose, finite_float, json_kind
from ..errors import DataError
from ..files import read_json
from ..frame import check_intrinsics
from ..geometry import BinBox
from .camera_files import (
    BIN_TO_WORLD,
    CAMERA_TO_WORLD,
    cam_info_intrinsics,
    cam_info_poses,
    is_cam_info,
    read_matrix_npy,
    read_ros_yaml,
)


def camera_matrix(fx: float, fy: float, cx: float, cy: float) -> np.ndarray:
    """The 3x3 camera matrix of focal lengths and principal point (pixels).

    >>> camera_matrix(600, 600, 320, 240)[0].tolist()
    [600.0, 0.0, 320.0]
    """
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def parse_intrinsics_numbers(text: str, what: str = "intrinsics") -> np.ndarray:
    """``"fx,fy,cx,cy"`` as a checked camera matrix.

    >>> parse_intrinsics_numbers("615,615,320,240")[1].tolist()
    [0.0, 615.0, 240.0]
    """
    parts = [part.strip() for part in text.split(",")]
    if len(parts) != 4:
        raise DataError(f"{what}: give four numbers fx,fy,cx,cy (pixels), not {text!r}")
    names = ("fx", "fy", "cx", "cy")
    numbers = [finite_float(part, f"{what} {name}", text=True) for part, name in zip(parts, names)]
    return check_intrinsics(camera_matrix(*numbers), what)


def _nine(value, where: str) -> np.ndarray:
    """A 3x3 matrix from 9 numbers in a row or three rows of three."""
    if isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) for r in value):
        value = [number for row in value for number in row]
    if not isinstance(value, list) or len(value) != 9:
        raise DataError(f"{where} must be 9 numbers (row by row), not {json_kind(value)}")
    numbers = [finite_float(number, f"{where} entry {i + 1}") for i, number in enumerate(value)]
    return check_intrinsics(np.array(numbers).reshape(3, 3), where)


class Intrinsics(NamedTuple):
    """The camera matrix of every frame (``matrix``), or per frame (``per_frame``: an image id
    of a BOP ``scene_camera.json`` -> matrix), and a depth scale the file gave (metres per
    depth unit; None where it gave none)."""

    matrix: np.ndarray | None
    per_frame: Mapping[int, np.ndarray]
    depth_scale: float | None
    size: tuple[int, int] | None = None  # (width, height) where the file gives them

    def check_size(self, shape: tuple[int, int], where) -> None:
        """Refuse an image of another size than the camera file's (``shape``: rows, columns)."""
        if self.size is not None and (shape[1], shape[0]) != self.size:
            raise DataError(
                f"{where} is {shape[1]} x {shape[0]}, but the intrinsics are for "
                f"{self.size[0]} x {self.size[1]} images (another camera, or resized images)"
            )

    def for_frame(self, image_id: int | None, where: str) -> np.ndarray:
        if self.matrix is not None:
            return self.matrix
        if image_id not in self.per_frame:
            raise DataError(f"{where}: the camera file has no intrinsics for image {image_id}")
        return self.per_frame[image_id]


def read_intrinsics(path: str | Path) -> Intrinsics:
    """Intrinsics from a JSON file: ROS ``camera_info`` (``K`` or ``k``: 9 numbers), a camera
    calibration file (``camera_matrix: {data: [9 numbers]}``), BOP's ``camera.json`` (``fx``,
    ``fy``, ``cx``, ``cy``, ``depth_scale``) or BOP's ``scene_camera.json`` (image id ->
    ``cam_K``, ``depth_scale``)."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        return Intrinsics(read_matrix_npy(path), {}, None)
    if path.suffix.lower() in (".yaml", ".yml"):
        matrix, size = read_ros_yaml(path)
        return Intrinsics(matrix, {}, None, size)
    if is_cam_info(path):
        return Intrinsics(cam_info_intrinsics(path), {}, None)
    info = read_json(path)
    if isinstance(info, list):
        return Intrinsics(_nine(info, f"{path}: the camera matrix"), {}, None)
    if not isinstance(info, dict):
        raise DataError(f"{path} must hold a JSON object or a 3x3 matrix, not {json_kind(info)}")
    size = _json_size(info)
    for key in ("K", "k"):
        if key in info:
            return Intrinsics(_nine(info[key], f"{path}: {key}"), {}, None, size)
    if isinstance(info.get("camera_matrix"), dict):
        return Intrinsics(
            _nine(info["camera_matrix"].get("data"), f"{path}: camera_matrix"), {}, None, size
        )
    if {"fx", "fy", "cx", "cy"} <= info.keys():
        numbers = [finite_float(info[key], f"{path}: {key}") for key in ("fx", "fy", "cx", "cy")]
        matrix = check_intrinsics(camera_matrix(*numbers), str(path))
        return Intrinsics(matrix, {}, _bop_depth_scale(info, path))
    if info and all(isinstance(entry, dict) and "cam_K" in entry for entry in info.values()):
        return read_scene_camera(path, info)
    raise DataError(
        f"{path}: no intrinsics found: expected K (camera_info), camera_matrix.data, "
        "fx/fy/cx/cy (BOP camera.json) or image ids with cam_K (BOP scene_camera.json)"
    )


def _json_size(info: dict) -> tuple[int, int] | None:
    """(width, height) of a camera JSON (``width``/``height`` or ``image_width``/...)."""
    for keys in (("width", "height"), ("image_width", "image_height")):
        values = [info.get(key) for key in keys]
        if all(isinstance(v, int) and not isinstance(v, bool) and 0 < v < 1e6 for v in values):
            return values[0], values[1]
    return None


def read_scene_camera(path: Path, info: dict | None = None) -> Intrinsics:
    """A BOP ``scene_camera.json``: per image id its ``cam_K`` and ``depth_scale`` (one scale
    for the scene: differing ones are refused)."""
    info = read_json(path) if info is None else info
    if not isinstance(info, dict) or not info:
        raise DataError(f"{path} must map image ids to camera entries")
    matrices, scales = {}, set()
    for key, entry in info.items():
        image_id = image_id_of(key, path)
        if not isinstance(entry, dict) or "cam_K" not in entry:
            raise DataError(f"{path}: image {key}: needs cam_K")
        matrices[image_id] = _nine(entry["cam_K"], f"{path}: image {key} cam_K")
        scales.add(_bop_depth_scale(entry, path, f"image {key} "))
    if len(scales) > 1:
        raise DataError(f"{path}: images differ in depth_scale ({sorted(map(str, scales))})")
    return Intrinsics(None, matrices, scales.pop())


def image_id_of(key: str, path: Path) -> int:
    """A BOP image id: the digits of a JSON key."""
    if not (isinstance(key, str) and key.isascii() and key.isdigit() and len(key) <= 9):
        raise DataError(f"{path}: {key!r} is not an image id (digits)")
    return int(key)


def _bop_depth_scale(entry: dict, path: Path, what: str = "") -> float | None:
    """BOP's ``depth_scale`` (depth unit in millimetres) as metres per unit."""
    if "depth_scale" not in entry:
        return None
    scale = finite_float(entry["depth_scale"], f"{path}: {what}depth_scale")
    if scale <= 0:
        raise DataError(f"{path}: {what}depth_scale must be positive, not {scale}")
    return scale / 1000.0


def check_depth_scale(scale, what: str = "depth scale") -> float:
    """A positive, finite number of metres per depth unit."""
    scale = finite_float(scale, what)
    if scale <= 0:
        raise DataError(
            f"{what} must be positive metres per depth unit (0.001 for mm), not {scale}"
        )
    return scale


def measured_box(width: float, height: float, depth: float, where: str = "bin box") -> BinBox:
    """The box of a bin ``width`` (y), ``height`` (z) and ``depth`` (x) metres, in the bin frame
    whose origin is the middle of the front opening's bottom edge (x into the bin, y to the left,
    z up).

    >>> measured_box(0.3, 0.2, 0.4)
    BinBox(depth=0.4, right=-0.15, left=0.15, floor=0.0, ceiling=0.2)
    """
    sizes = {"width": width, "height": height, "depth": depth}
    for name, value in sizes.items():
        if finite_float(value, f"{where} {name}") <= 0:
            raise DataError(f"{where} {name} must be positive metres, not {value}")
    return check_bin_box(BinBox(float(depth), -width / 2, width / 2, 0.0, float(height)), where)


def parse_box_numbers(text: str, what: str = "bin box") -> BinBox:
    """``"width,height,depth"`` (metres) as the measured box."""
    parts = [part.strip() for part in text.split(",")]
    if len(parts) != 3:
        raise DataError(f"{what}: give three numbers width,height,depth (metres), not {text!r}")
    names = ("width", "height", "depth")
    numbers = [finite_float(p, f"{what} {n}", text=True) for p, n in zip(parts, names)]
    return measured_box(*numbers, where=what)


def _pose(value, where: str) -> np.ndarray:
    if (
        not isinstance(value, list)
        or len(value) != 4
        or not all(isinstance(row, list) and len(row) == 4 for row in value)
    ):
        raise DataError(f"{where} must be a 4x4 list of numbers, not {json_kind(value)}")
    numbers = [
        [finite_float(x, f"{where} row {i + 1}, column {j + 1}") for j, x in enumerate(row)]
        for i, row in enumerate(value)
    ]
    return check_pose(np.array(numbers), where)


class BinPlacement(NamedTuple):
    """Where the bin is: its box (bin frame) and the camera's pose in the bin frame
    (``bin_from_camera``), one for every frame (``pose``) or per frame name (``per_frame``);
    ``notes`` say what is only estimated."""

    box: BinBox | None  # None: to be estimated from the depth (``--bin-box auto``)
    pose: np.ndarray | None
    per_frame: Mapping[str, np.ndarray]
    pose_is_estimate: bool = False
    source: str = "the camera poses"
    notes: tuple[str, ...] = ()  # what the data set records about it (an estimated box)
    world: tuple = ()  # (world_from_bin, world_from_camera) per frame name, where given so

    def mistaken(self, frame: str) -> dict[str, np.ndarray]:
        """The poses a user's likely mistakes with world poses give, by what was mistaken."""
        poses = dict(self.world)
        bin_pose, camera_pose = poses.get(frame, poses.get("*", (None, None)))
        if bin_pose is None:
            return {}
        given = "--bin-to-world and --camera-to-world"
        return {
            f"{given}: the bin's pose is given the other way round (world-to-bin; that": bin_pose
            @ camera_pose,
            f"{given}: the camera's pose is given the other way round (world-to-camera; that": (
                np.linalg.inv(bin_pose) @ np.linalg.inv(camera_pose)
            ),
        }

    def bin_from_camera(self, frame: str) -> np.ndarray:
        if self.pose is not None:
            return self.pose
        if frame not in self.per_frame:
            raise DataError(f"{self.source} gives no pose for frame {frame!r}")
        return self.per_frame[frame]


def read_poses(
    path: str | Path, title: str | None = None
) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """A JSON file of one 4x4 pose, or of frame name -> 4x4 pose; with ``title``
    (``BIN_TO_WORLD`` or ``CAMERA_TO_WORLD``) a cam.info.txt's blocks of that title too."""
    path = Path(path)
    if title is not None and is_cam_info(path):
        return cam_info_poses(path, title)
    value = read_json(path)
    if isinstance(value, list):
        return _pose(value, str(path)), {}
    if isinstance(value, dict) and value:
        return None, {str(k): _pose(v, f"{path}: {k}") for k, v in value.items()}
    raise DataError(f"{path} must hold a 4x4 pose or map frame names to 4x4 poses")


def place_bin(
    box: BinBox | None,
    *,
    camera_in_bin: str | Path | None = None,
    bin_in_camera: str | Path | None = None,
    bin_to_world: str | Path | None = None,
    camera_to_world: str | Path | None = None,
    pose_is_estimate: bool = False,
) -> BinPlacement:
    """The bin's placement from a box and its poses, one way of three: ``camera_in_bin``, the
    camera's pose in the bin frame (``bin_from_camera``: one 4x4, or frame name -> 4x4 for a
    moving camera); ``bin_in_camera``, the bin's pose in the camera frame (``camera_from_bin``,
    one 4x4: a fixed camera); or ``bin_to_world`` with ``camera_to_world`` (JSON as above, or a
    cam.info.txt): camera_in_bin = inv(bin_to_world) @ camera_to_world."""
    given = [p is not None for p in (camera_in_bin, bin_in_camera, bin_to_world or camera_to_world)]
    if sum(given) != 1 or (bin_to_world is None) != (camera_to_world is None):
        raise DataError(
            "place the bin one way: the camera in the bin, the bin in the camera, or the bin "
            "to world together with the camera to world"
        )
    if bin_to_world is not None:
        return _from_world(box, bin_to_world, camera_to_world, pose_is_estimate)
    if camera_in_bin is not None:
        pose, per_frame = read_poses(camera_in_bin)
        return BinPlacement(box, pose, per_frame, pose_is_estimate, str(camera_in_bin))
    pose, per_frame = read_poses(bin_in_camera)
    if pose is None:
        raise DataError(
            f"{bin_in_camera}: the bin's pose in the camera is one 4x4 (a fixed camera)"
        )
    return BinPlacement(box, np.linalg.inv(pose), {}, pose_is_estimate)


def _from_world(box, bin_to_world, camera_to_world, pose_is_estimate) -> BinPlacement:
    """camera_in_bin = inv(bin_to_world) @ camera_to_world, per frame where either is."""
    bin_pose, bin_poses = read_poses(bin_to_world, BIN_TO_WORLD)
    camera_pose, camera_poses = read_poses(camera_to_world, CAMERA_TO_WORLD)
    if bin_pose is not None and camera_pose is not None:  # "*": every frame's
        pose, world = np.linalg.inv(bin_pose) @ camera_pose, (("*", (bin_pose, camera_pose)),)
        return BinPlacement(box, pose, {}, pose_is_estimate, world=world)
    names = sorted(set(bin_poses) | set(camera_poses))
    world = {}
    for name in names:
        world_from_bin = bin_pose if bin_pose is not None else bin_poses.get(name)
        world_from_camera = camera_pose if camera_pose is not None else camera_poses.get(name)
        if world_from_bin is not None and world_from_camera is not None:
            world[name] = (world_from_bin, world_from_camera)
    per_frame = {name: np.linalg.inv(b) @ c for name, (b, c) in world.items()}
    source = f"{bin_to_world} with {camera_to_world}"
    return BinPlacement(box, None, per_frame, pose_is_estimate, source, world=tuple(world.items()))


def read_bin_file(path: str | Path, frame_name: Callable[[str], str] = str) -> BinPlacement:
    """A bin file (JSON): ``box`` ({width, height, depth} measured, or the generic format's
    {depth, right, left, floor, ceiling}) and one of ``camera_in_bin`` (one 4x4, or frame name ->
    4x4; ``frame_name`` maps the file's keys to frame names) and ``bin_in_camera`` (one 4x4),
    metres; optionally ``pose_is_estimate`` (true/false)."""
    path = Path(path)
    info = read_json(path)
    if not isinstance(info, dict) or not isinstance(info.get("box"), dict):
        raise DataError(f"{path} must hold an object with a box (width, height, depth)")
    box = info["box"]
    if set(BinBox._fields) <= box.keys():
        fields = {key: finite_float(box[key], f"{path}: box {key}") for key in BinBox._fields}
        checked = check_bin_box(BinBox(**fields), str(path))
    elif {"width", "height", "depth"} <= box.keys():
        sizes = [box[key] for key in ("width", "height", "depth")]
        checked = measured_box(*sizes, where=f"{path}: box")
    else:
        raise DataError(f"{path}: box needs width, height, depth (or {', '.join(BinBox._fields)})")
    estimate = info.get("pose_is_estimate", False)
    if not isinstance(estimate, bool):
        raise DataError(
            f"{path}: pose_is_estimate must be true or false, not {json_kind(estimate)}"
        )
    if ("camera_in_bin" in info) == ("bin_in_camera" in info):
        raise DataError(f"{path}: give one of camera_in_bin and bin_in_camera")
    if "bin_in_camera" in info:
        pose = _pose(info["bin_in_camera"], f"{path}: bin_in_camera")
        return BinPlacement(checked, np.linalg.inv(pose), {}, estimate)
    value = info["camera_in_bin"]
    if isinstance(value, dict):
        if not value:
            raise DataError(f"{path}: camera_in_bin must be a 4x4 or map frame names to 4x4s")
        per_frame = {
            frame_name(str(key)): _pose(pose, f"{path}: camera_in_bin {key}")
            for key, pose in value.items()
        }
        return BinPlacement(checked, None, per_frame, estimate, str(path))
    return BinPlacement(checked, _pose(value, f"{path}: camera_in_bin"), {}, estimate)
