"""Reading the jaxseg generic data set format (version 1): ``GenericDataset`` and ``read_frame``.

A folder holds ``dataset.json`` (format, version, name, frames in order, splits, notes) and
``frames/<name>/frame.json`` with the files it names; docs/formats.md describes it.
"""

from __future__ import annotations

import functools
from pathlib import Path

import cv2
import numpy as np

from ...checks import (
    ACCEPT_FLAG,
    check_bin_box,
    check_depth_plausible,
    check_name,
    clash,
    finite_float,
    json_kind,
)
from ...errors import DataError
from ...files import check_inside, read_image, read_json, read_mask, read_npy, read_rgb
from ...frame import PRECOMPUTED_KEYS, Frame
from ...geometry import BinBox

FORMAT = "jaxseg-generic"
VERSION = 1
DATASET_FILE = "dataset.json"
FRAME_FILE = "frame.json"
FRAMES_DIR = "frames"
IMPLAUSIBLE_DEPTH_NOTE = (
    "depth kept as imported although implausible (--accept-implausible-depth): its frames' "
    "depth is not checked against the bin"
)


def is_generic_dataset(path: Path) -> bool:
    """Whether ``path`` holds a dataset.json of this format (any version)."""
    try:
        return read_json(path / DATASET_FILE, within=path).get("format") == FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def _read_json(path: Path) -> dict:
    data = read_json(path, within=path.parent)
    if not isinstance(data, dict):
        raise DataError(f"{path} must hold a JSON object")
    return data


def _file(folder: Path, relative: object, source: Path) -> Path:
    """A file named in a frame.json, which must stay inside the frame's folder."""
    if (
        not isinstance(relative, str)
        or Path(relative).is_absolute()
        or ".." in Path(relative).parts
    ):
        raise DataError(f"{source}: file {relative!r} must be a relative path inside the frame")
    return check_inside(folder / relative, folder)


def read_depth(path: Path) -> np.ndarray:
    """Metres, NaN = none, from depth.npy (float metres, NaN = none) or depth.png (uint16 mm,
    0 = none)."""
    if path.suffix == ".png":
        raw = read_image(path, cv2.IMREAD_UNCHANGED)
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise DataError(f"{path}: a depth PNG must be single-channel 16-bit millimetres")
        return np.take(_millimetre_table(), raw)
    depth = read_array(path)
    if depth.dtype.kind != "f":
        raise DataError(
            f"{path} holds {depth.dtype}: depth.npy must be float metres (NaN = no depth); "
            "convert millimetres with depth.astype(np.float32) / 1000"
        )
    return np.where(depth > 0, depth, np.nan).astype(np.float32)


def millimetres_to_metres(raw: np.ndarray) -> np.ndarray:
    """Metres in float32 (NaN = none) of a uint16 image of millimetres (0 = none).

    >>> millimetres_to_metres(np.array([0, 1500], np.uint16)).tolist()
    [nan, 1.5]
    """
    return np.where(raw > 0, raw / 1000.0, np.nan).astype(np.float32)


@functools.cache
def _millimetre_table() -> np.ndarray:
    """``millimetres_to_metres`` of every uint16 value (a depth PNG is looked up in it)."""
    return millimetres_to_metres(np.arange(2**16, dtype=np.uint16))


def read_array(path: Path) -> np.ndarray:
    """A numeric .npy array (never pickled objects)."""
    return read_npy(path)


def _matrix(value, shape, what: str, source: Path) -> np.ndarray | None:
    """A matrix field: null, or a list of ``shape[0]`` rows of ``shape[1]`` JSON numbers, each
    finite (``finite_float``)."""
    if value is None:
        return None
    rows, columns = shape
    if (
        not isinstance(value, list)
        or len(value) != rows
        or not all(isinstance(row, list) and len(row) == columns for row in value)
    ):
        raise DataError(f"{source}: {what} must be a {rows}x{columns} list of numbers")
    return np.array(
        [
            [
                finite_float(number, f"{source}: {what} row {i + 1}, column {j + 1}")
                for j, number in enumerate(row)
            ]
            for i, row in enumerate(value)
        ]
    )


def _bin_box(value, source: Path) -> BinBox | None:
    """The box: null, or an object of finite JSON numbers (``finite_float``), checked
    (``check_bin_box``)."""
    if value is None:
        return None
    if not isinstance(value, dict) or not set(BinBox._fields) <= value.keys():
        raise DataError(f"{source}: bin_box needs numbers {', '.join(BinBox._fields)}")
    box = BinBox(
        **{
            field: finite_float(value[field], f"{source}: bin_box {field}")
            for field in BinBox._fields
        }
    )
    return check_bin_box(box, str(source))


def _flag(info: dict, key: str, default: bool, source: Path) -> bool:
    """A JSON true/false entry (absent: ``default``); anything else, "false" included, is an
    error."""
    value = info.get(key, default)
    if not isinstance(value, bool):
        raise DataError(f"{source}: {key} must be true or false (JSON), not {json_kind(value)}")
    return value


def _candidates(info: dict, source: Path) -> tuple[str, ...]:
    candidates = info.get("candidates")
    if not isinstance(candidates, list) or not all(isinstance(c, str) for c in candidates):
        raise DataError(f"{source}: 'candidates' must list object names")
    try:
        return tuple(check_name(name, "object") for name in candidates)
    except DataError as error:
        raise DataError(f"{source}: {error}") from None


def read_candidates(folder: Path) -> tuple[str, ...]:
    """A frame folder's candidate objects (frame.json only)."""
    return _candidates(_read_json(folder / FRAME_FILE), folder / FRAME_FILE)


def read_frame(folder: Path, name: str) -> Frame:
    """One frame folder (frame.json and the files it names)."""
    source = folder / FRAME_FILE
    info = _read_json(source)
    candidates = _candidates(info, source)
    if "color" not in info:
        raise DataError(f"{source}: needs 'color', the colour image's file")
    color = read_rgb(_file(folder, info["color"], source))
    masks = info.get("masks")
    if masks is not None and not isinstance(masks, dict):
        raise DataError(f"{source}: masks must map object names to files")
    precomputed = info.get("precomputed") or {}
    if not isinstance(precomputed, dict):
        raise DataError(f"{source}: precomputed must map {', '.join(PRECOMPUTED_KEYS)} to files")

    def optional(key, read):
        return read(_file(folder, info[key], source)) if info.get(key) is not None else None

    return Frame(
        name=name,
        color=color,
        candidates=candidates,
        depth=optional("depth", read_depth),
        intrinsics=_matrix(info.get("intrinsics"), (3, 3), "intrinsics", source),
        camera_pose=_matrix(info.get("world_from_camera"), (4, 4), "world_from_camera", source),
        bin_pose=_matrix(info.get("world_from_bin"), (4, 4), "world_from_bin", source),
        bin_box=_bin_box(info.get("bin_box"), source),
        masks=None
        if masks is None
        else {obj: read_mask(_file(folder, file, source)) for obj, file in masks.items()},
        fully_labelled=_flag(info, "fully_labelled", True, source),
        bin_mask=optional("bin_mask", read_mask),
        precomputed={
            key: read_array(_file(folder, file, source)) for key, file in precomputed.items()
        },
        shelf_mask=optional("shelf_mask", read_mask),
        pose_is_estimate=_flag(info, "pose_is_estimate", False, source),
        color_file=f"{FRAMES_DIR}/{name}/{info['color']}",
    )


class GenericDataset:
    """A generic-format data set: frames in dataset.json's order, loaded on demand.

    Attributes:
      splits: split name -> frame names (e.g. "train", "test"), as the writer was given.
      notes: warnings its source carried (the CLI prints them once).
    """

    format = "generic"

    def __init__(self, path: str | Path):
        self.path = Path(path)
        source = self.path / DATASET_FILE
        info = _read_json(source)
        if info.get("format") != FORMAT:
            raise DataError(f"{source} is not a {FORMAT} data set description")
        version = info.get("version")
        if type(version) is not int or version != VERSION:
            raise DataError(f"{source} is version {version!r}; this jaxseg reads version {VERSION}")
        frames = info.get("frames")
        if not isinstance(frames, list) or not frames:
            raise DataError(f"{source}: 'frames' must list at least one frame name")
        self.frame_names = tuple(check_name(name, "frame") for name in frames)
        if clash(self.frame_names):
            twice = " and ".join(map(repr, clash(self.frame_names)))
            raise DataError(
                f"{source} lists a frame twice (frames name folders; case aside): {twice}"
            )
        splits, notes = info.get("splits") or {}, info.get("notes") or []
        if not isinstance(splits, dict) or not all(
            isinstance(members, list) and all(isinstance(member, str) for member in members)
            for members in splits.values()
        ):
            raise DataError(f"{source}: 'splits' must map split names to lists of frame names")
        if not isinstance(notes, list) or not all(isinstance(note, str) for note in notes):
            raise DataError(f"{source}: 'notes' must be a list of strings")
        if not isinstance(info.get("name", ""), str | None):
            raise DataError(f"{source}: 'name' must be text, not {json_kind(info['name'])}")
        self.name = str(info.get("name") or self.path.name)
        self.splits = {str(key): tuple(value) for key, value in splits.items()}
        for split, members in self.splits.items():
            unknown = set(members) - set(self.frame_names)
            if unknown:
                raise DataError(f"{source}: split {split!r} names unknown frame {min(unknown)!r}")
        self.notes = tuple(str(note) for note in notes)

    def __len__(self) -> int:
        return len(self.frame_names)

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        folder = check_inside(self.path / FRAMES_DIR / self.frame_names[index], self.path)
        return read_candidates(folder)

    def frame_labelled(self, index: int) -> bool:
        """Whether the frame has labels (its frame.json names masks), read without images."""
        folder = check_inside(self.path / FRAMES_DIR / self.frame_names[index], self.path)
        return _read_json(folder / FRAME_FILE).get("masks") is not None

    def __getitem__(self, index: int) -> Frame:
        """The frame, its bin pose as the files give it (``pose_is_estimate`` says whether it
        is only an estimate; the shelf stage refines it). Depth that a wrong scale or pose
        made is refused (``check_depth_plausible``), unless the data set's notes say it was
        kept on purpose (``IMPLAUSIBLE_DEPTH_NOTE``)."""
        name = self.frame_names[index]
        frame = read_frame(check_inside(self.path / FRAMES_DIR / name, self.path), name)
        if frame.depth is not None and IMPLAUSIBLE_DEPTH_NOTE not in self.notes:
            geometry = {}
            if frame.has_geometry and frame.intrinsics is not None:
                geometry = {
                    "intrinsics": frame.intrinsics,
                    "bin_from_camera": frame.bin_from_camera,
                    "box": frame.bin_box,
                }
            fix = f"re-import it with {ACCEPT_FLAG} to keep it"
            check_depth_plausible(frame.depth, f"{self.path}: frame {name}", fix=fix, **geometry)
        return frame
