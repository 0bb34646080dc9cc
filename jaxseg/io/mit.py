"""The MIT-Princeton APC 2016 scene format (cam.info.txt + frame-NNNNNN.{color,depth}.png + segm/).

Depth PNGs hold 16-bit values with their bits rotated; label images hold 6 x the object's 1-based
index in the APC 2016 object list (``apc2016-object-names.txt``), any other value is refused
(docs/formats.md).
"""

from __future__ import annotations

import re
from collections.abc import Iterator
from functools import cache, cached_property
from pathlib import Path

import cv2
import numpy as np

from ..checks import check_name, check_pose, finite_float, json_kind, shown
from ..errors import DataError
from ..files import CAM_INFO, NAMES, parse_json, read_image, read_rgb, read_text
from ..frame import Frame, check_intrinsics
from ..geometry import BinBox
from .ply import read_ply_points

OBJECT_NAMES_FILE = "apc2016-object-names.txt"
SHELF_MODELS_DIR = "apc2016-mit-bins"
LABEL_STEP = 6
BACKGROUND_LABEL = 0


def is_mit_scene(path: Path) -> bool:
    return (path / "cam.info.txt").is_file()


def rotated_depth(raw: np.ndarray) -> np.ndarray:
    """Metres (NaN = no depth) from a bit-rotated 16-bit MIT depth image: the formula.

    >>> rotated_depth(np.array([[0, 10000 >> 13 | (10000 << 3) & 0xFFFF]], np.uint16)).tolist()
    [[nan, 1.0]]
    """
    value = raw.astype(np.uint32)
    depth = (((value << 13) | (value >> 3)) & 0xFFFF).astype(np.float32) / 10000.0
    depth[depth == 0] = np.nan
    return depth


@cache
def _depth_table() -> np.ndarray:
    return rotated_depth(np.arange(2**16, dtype=np.uint16))


def decode_depth(raw: np.ndarray) -> np.ndarray:
    """``rotated_depth`` of a uint16 image, looked up in a table of its 65,536 values."""
    return np.take(_depth_table(), raw)


def parse_cam_info(text: str, source: str = "cam.info.txt") -> dict:
    """The blocks of a cam.info.txt: bin id, objects, matrices, the camera pose of each frame."""
    blocks = {}
    for block in re.split(r"\n(?=#)", text.strip()):
        lines = block.strip().splitlines()
        if lines:
            blocks[lines[0].lstrip("#").strip()] = lines[1:]
    info = {"environment": "shelf", "poses": {}}
    try:
        for title, lines in blocks.items():
            if title.startswith("Environment:"):
                info["environment"] = title.split(":", 1)[1].strip()
            elif title.startswith("Bin ID:"):  # names the bin model's file: bin<ID>.ply
                info["bin"] = check_name(title.split(":", 1)[1].strip(), "Bin ID: bin")
            elif title.startswith("Objects:"):
                objects = parse_json(title.split(":", 1)[1], "the # Objects: list")
                info["objects"] = _object_list(objects)
            elif title.startswith("Color camera intrinsic"):
                info["intrinsics"] = check_intrinsics(_matrix(lines, (3, 3), title), title)
            elif title.startswith("Bin-to-world"):
                info["bin_pose"] = check_pose(_matrix(lines, (4, 4), title), title)
            elif title.startswith("Camera-to-world"):
                frame = re.search(r"(frame-[0-9]+)", title)
                if frame is None:
                    raise ValueError(f"no frame name in {shown(title, 60, quote=True)}")
                pose = check_pose(_matrix(lines, (4, 4), title), title)
                info["poses"][frame.group(1)] = pose
    except ValueError as error:
        raise DataError(f"{source}: {error}") from None
    missing = {"bin", "objects", "intrinsics", "bin_pose"} - info.keys()
    if missing:
        raise DataError(f"{source}: missing blocks {sorted(missing)}")
    return info


def _matrix(lines: list[str], shape: tuple[int, int], title: str) -> np.ndarray:
    """A block's matrix: finite numbers (``finite_float``), as many as ``shape`` holds."""
    words = [word for line in lines for word in line.split()]
    rows, columns = shape
    if len(words) != rows * columns:
        raise ValueError(f"{title}: expected a {rows}x{columns} matrix, got {len(words)} numbers")
    return np.array(
        [
            finite_float(
                word, f"{title}: row {i // columns + 1}, column {i % columns + 1}", text=True
            )
            for i, word in enumerate(words)
        ]
    ).reshape(shape)


def _object_list(objects) -> tuple[str, ...]:
    """The ``# Objects:`` list: a JSON list of object names (``check_name``)."""
    if not isinstance(objects, list):
        raise ValueError(f"Objects: must be a JSON list of object names, not {json_kind(objects)}")
    for name in objects:
        if not isinstance(name, str):
            raise ValueError(f"Objects: must list object names (text), not {json_kind(name)}")
    return tuple(check_name(name, "object") for name in objects)


def read_object_names(path: Path) -> list[str]:
    """The names of ``path`` (one a line, UTF-8)."""
    names = [
        line.strip()
        for line in read_text(path, NAMES, within=path.parent).splitlines()
        if line.strip()
    ]
    if not names:
        raise DataError(f"{path} lists no object names")
    return names


def label_values(labels: np.ndarray) -> list[int]:
    """The values a label image holds, in order (counted, for 8- and 16-bit images).

    >>> label_values(np.array([[6, 0], [6, 12]], np.uint8))
    [0, 6, 12]
    """
    if labels.dtype in (np.uint8, np.uint16):
        return np.flatnonzero(np.bincount(labels.ravel(), minlength=1)).tolist()
    return np.unique(labels).tolist()


class MitScene:
    """A MIT-Princeton scene folder: frames load on demand, in frame-number order.

    The format gives the bin pose (``bin_pose``, world_from_bin) but not the bin's box, nor
    whether the pose is an estimate (``pose_is_estimate`` is None): the shelf stage
    (``jaxseg.shelf``) fits the box to the bin model (``bin_model_path``: ``<shelf_models>/
    bin<ID>.ply``, default ``apc2016-mit-bins`` next to the scene) and to the depth points of
    all frames (``depth_views``), and reads the frames with it (``read_frame``).
    """

    format = "mit"
    notes: tuple[str, ...] = ()
    pose_is_estimate = None  # the format does not say

    def __init__(
        self,
        path: str | Path,
        *,
        shelf_models: str | Path | None = None,
    ):
        self.path = Path(path)
        self.name = self.path.name
        info_path = self.path / "cam.info.txt"
        self.info = parse_cam_info(
            read_text(info_path, CAM_INFO, within=self.path, errors="replace"), str(info_path)
        )
        if self.info["environment"] != "shelf":
            raise DataError(
                f"{self.path}: only shelf scenes are supported, not {self.info['environment']!r}"
            )
        self.frame_names = tuple(
            sorted(p.name.split(".")[0] for p in self.path.glob("frame-*.color.png"))
        )
        if not self.frame_names:
            raise DataError(f"{self.path}: no frame-*.color.png files")
        missing = [name for name in self.frame_names if name not in self.info["poses"]]
        if missing:
            raise DataError(f"{info_path}: no camera pose for {missing[0]}")
        gaps = sorted(set(self.info["poses"]) - set(self.frame_names))
        gaps = [name for name in gaps if name < self.frame_names[-1]]  # trailing ones are fine
        if gaps:
            raise DataError(
                f"{info_path} has a camera pose for {gaps[0]}, but {self.path} has no "
                f"{gaps[0]}.color.png (the frames after it would be renumbered)"
            )
        models = Path(shelf_models) if shelf_models else self.path.parent / SHELF_MODELS_DIR
        self.bin_model_path = models / f"bin{self.info['bin']}.ply"
        if not self.bin_model_path.is_file():
            raise DataError(
                f"no shelf model {self.bin_model_path} for bin {self.info['bin']} "
                "(pass --shelf-models DIR)"
            )
        self.candidates = self.info["objects"]

    def __len__(self) -> int:
        return len(self.frame_names)

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        """Every frame of a scene has the scene's objects."""
        return tuple(self.candidates)

    @cached_property
    def object_names(self) -> list[str]:
        for folder in (self.path, self.path.parent):
            if (folder / OBJECT_NAMES_FILE).is_file():
                return read_object_names(folder / OBJECT_NAMES_FILE)
        raise DataError(
            f"cannot decode labels: no {OBJECT_NAMES_FILE} in {self.path} or its parent"
        )

    def _depth(self, name: str) -> np.ndarray:
        path = self.path / f"{name}.depth.png"
        raw = read_image(path, cv2.IMREAD_UNCHANGED, within=self.path)
        if raw.dtype != np.uint16 or raw.ndim != 2:
            channels = 1 if raw.ndim == 2 else raw.shape[2]
            raise DataError(
                f"{path}: a MIT depth PNG must be single-channel 16-bit, not {channels}-channel "
                f"{raw.dtype}"
            )
        return decode_depth(raw)

    @property
    def bin_pose(self) -> np.ndarray:
        """The bin pose (world_from_bin) as the scene gives it."""
        return self.info["bin_pose"]

    def bin_model_points(self) -> np.ndarray:
        """The (N, 3) points of the bin model, in the bin frame."""
        return read_ply_points(self.bin_model_path)

    def depth_views(self) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """(depth, intrinsics, world_from_camera) of every frame, in order, without colour."""
        for name in self.frame_names:
            yield self._depth(name), self.info["intrinsics"], self.info["poses"][name]

    def frame_labelled(self, index: int) -> bool:
        """Whether the frame has a label image (segm/), read without images."""
        return (self.path / "segm" / f"{self.frame_names[index]}.segm.png").exists()

    def _masks(self, name: str) -> dict[str, np.ndarray] | None:
        path = self.path / "segm" / f"{name}.segm.png"
        if not path.exists():
            return None
        labels = read_image(path, cv2.IMREAD_UNCHANGED, within=self.path)
        if labels.ndim == 3:
            labels = labels[..., 0]
        values = {}
        for obj in self.candidates:
            if obj not in self.object_names:
                raise DataError(f"{self.path}: object {obj!r} is not in {OBJECT_NAMES_FILE}")
            values[obj] = LABEL_STEP * (self.object_names.index(obj) + 1)
        unknown = sorted(set(label_values(labels)) - {BACKGROUND_LABEL, *values.values()})
        if unknown:
            listed = ", ".join(f"{value} {obj}" for obj, value in values.items())
            raise DataError(
                f"{path}: label value {unknown[0]} ({self._label_name(unknown[0])}) is neither "
                f"{BACKGROUND_LABEL} (background) nor one of the scene's # Objects: {listed}"
            )
        return {obj: labels == value for obj, value in values.items()}

    def _label_name(self, value: int) -> str:
        """What a label value stands for in the object list, for error messages."""
        index, step = divmod(value, LABEL_STEP)
        if step == 0 and 1 <= index <= len(self.object_names):
            return self.object_names[index - 1]
        return f"no object: labels are {LABEL_STEP} x an index in {OBJECT_NAMES_FILE}"

    def __getitem__(self, index: int) -> Frame:
        raise DataError(
            f"{self.path}: a MIT-Princeton scene gives no bin box: fit it with "
            "jaxseg.shelf.fit_shelf (or open the scene with jaxseg.open_dataset)"
        )

    def read_frame(self, index: int, *, bin_pose: np.ndarray, bin_box: BinBox) -> Frame:
        """Frame ``index`` with the bin pose and box the shelf stage fitted."""
        name = self.frame_names[index]
        return Frame(
            name=name,
            color=read_rgb(self.path / f"{name}.color.png", within=self.path),
            color_file=f"{name}.color.png",
            candidates=self.candidates,
            depth=self._depth(name),
            intrinsics=self.info["intrinsics"],
            camera_pose=self.info["poses"][name],
            bin_pose=bin_pose,
            bin_box=bin_box,
            masks=self._masks(name),
        )
