"""The BOP scene format (the 6D-pose and bin-picking benchmarks): ``scene_camera.json`` (per
image its ``cam_K`` and ``depth_scale``), ``scene_gt.json`` (per image its objects),
``scene_gt_info.json``, ``rgb/``, ``depth/`` and ``mask_visib/`` (per image one mask per object
instance). BOP has no bin: a ``jaxseg-bin.json`` beside the files (or an argument) gives it."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

import numpy as np

from ..checks import check_name, json_kind
from ..errors import DataError
from ..files import read_depth_image, read_json, read_mask, read_rgb
from ..frame import Frame
from .rig import BinPlacement, image_id_of, read_bin_file, read_scene_camera

CAMERA_FILE, GT_FILE, GT_INFO_FILE = "scene_camera.json", "scene_gt.json", "scene_gt_info.json"
BIN_FILE = "jaxseg-bin.json"
NAMES_FILE = "object_names.json"  # obj_id -> name, in the scene folder or up to two above
NO_BIN_NOTE = (
    "BOP gives no bin and {bin_file} is absent: the whole image counts as the bin, and the "
    "features dist2shelf, height3d and height2d are missing (colour, edge and miss3d only)"
)


def is_bop_scene(path: Path) -> bool:
    return (path / CAMERA_FILE).is_file() and (path / GT_FILE).is_file() and (path / "rgb").is_dir()


def frame_name(image_id: int) -> str:
    """BOP's file stem of an image id.

    >>> frame_name(7)
    '000007'
    """
    return f"{image_id:06d}"


def _find_names(path: Path) -> Path | None:
    for folder in (path, path.parent, path.parent.parent):
        if (folder / NAMES_FILE).is_file():
            return folder / NAMES_FILE
    return None


class BopScene:
    """One BOP scene folder, its frames in image id order, loaded on demand.

    Args:
      path: the scene folder.
      names: object id -> name (default: ``object_names.json`` in the scene folder or up to two
        folders above, else ``obj_000001``-style names, as BOP names its model files).
      bin: the bin's placement (default: ``jaxseg-bin.json`` in the scene folder; without
        either, colour features only, and ``notes`` says so).
    """

    format = "BOP scene"

    def __init__(
        self,
        path: str | Path,
        *,
        names: dict[int, str] | None = None,
        bin: BinPlacement | None = None,
    ):
        self.path = Path(path)
        self.name = self.path.name
        self.camera = read_scene_camera(self.path / CAMERA_FILE)
        gt = read_json(self.path / GT_FILE, within=self.path)
        if not isinstance(gt, dict):
            raise DataError(f"{self.path / GT_FILE} must map image ids to object lists")
        self.ids = sorted(self.camera.per_frame)
        self._objects = {image_id: self._gt_objects(gt, image_id) for image_id in self.ids}
        self.names = self._names(names)
        self.frame_names = tuple(frame_name(image_id) for image_id in self.ids)
        bin_file = self.path / BIN_FILE
        if bin is None and bin_file.is_file():
            bin = read_bin_file(bin_file, lambda key: frame_name(image_id_of(key, bin_file)))
        self.bin = bin
        self.notes = () if bin is not None else (NO_BIN_NOTE.format(bin_file=BIN_FILE),)
        self.splits = {}

    def _gt_objects(self, gt: dict, image_id: int) -> list[int]:
        source = self.path / GT_FILE
        entries = gt.get(str(image_id))
        if not isinstance(entries, list):
            raise DataError(
                f"{source}: image {image_id} (in {CAMERA_FILE}) needs a list of objects"
            )
        ids = []
        for k, entry in enumerate(entries):
            obj = entry.get("obj_id") if isinstance(entry, dict) else None
            if isinstance(obj, bool) or not isinstance(obj, int) or obj < 0:
                raise DataError(
                    f"{source}: image {image_id} entry {k}: obj_id must be an id, "
                    f"not {json_kind(obj)}"
                )
            ids.append(obj)
        if not ids:
            raise DataError(f"{source}: image {image_id} lists no objects")
        return ids

    def _names(self, names: dict[int, str] | None) -> dict[int, str]:
        used = sorted({obj for ids in self._objects.values() for obj in ids})
        source = _find_names(self.path) if names is None else None
        if source is not None:
            info = read_json(source)
            if not isinstance(info, dict):
                raise DataError(f"{source} must map object ids to names")
            names = {image_id_of(key, source): value for key, value in info.items()}
        if names is None:
            return {obj: f"obj_{obj:06d}" for obj in used}
        where = source or "the object names"
        missing = [obj for obj in used if obj not in names]
        if missing:
            raise DataError(f"{where}: no name for object id {missing[0]}")
        try:
            return {obj: check_name(names[obj], "object") for obj in used}
        except DataError as error:
            raise DataError(f"{where}: {error}") from None

    def __len__(self) -> int:
        return len(self.ids)

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        return tuple(sorted({self.names[obj] for obj in self._objects[self.ids[index]]}))

    def _file(self, folder: str, stem: str, suffixes=(".png", ".jpg")) -> Path | None:
        for suffix in suffixes:
            path = self.path / folder / f"{stem}{suffix}"
            if path.is_file():
                return path
        return None

    def _mask_files(self, image_id: int) -> list[Path] | None:
        """The image's visible-mask files in ``scene_gt`` order, None where it has none."""
        stem = frame_name(image_id)
        files = [
            self.path / "mask_visib" / f"{stem}_{k:06d}.png"
            for k in range(len(self._objects[image_id]))
        ]
        present = [path.is_file() for path in files]
        if not any(present):
            return None
        if not all(present):
            raise DataError(
                f"{files[present.index(False)]} is missing (the image's other masks are there)"
            )
        return files

    def frame_labelled(self, index: int) -> bool:
        return self._mask_files(self.ids[index]) is not None

    @cached_property
    def depth_scale(self) -> float:
        return self.camera.depth_scale if self.camera.depth_scale is not None else 0.001

    def __getitem__(self, index: int) -> Frame:
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame index {index} out of range")
        image_id = self.ids[index]
        name = frame_name(image_id)
        color_path = self._file("rgb", name)
        if color_path is None:
            raise DataError(f"{self.path / 'rgb'}: no image {name}.png or .jpg")
        color = read_rgb(color_path, within=self.path)
        shape = color.shape[:2]
        depth_path = self._file("depth", name, (".png",))
        depth = None
        if depth_path is not None:
            depth = read_depth_image(depth_path, self.depth_scale, shape=shape, within=self.path)
        files = self._mask_files(image_id)
        candidates = self.frame_candidates(index)
        masks = None
        if files is not None:
            masks = {obj: np.zeros(shape, bool) for obj in candidates}
            for obj, path in zip(self._objects[image_id], files):
                mask = read_mask(path, within=self.path)
                if mask.shape != shape:
                    raise DataError(f"{path}: a mask of {mask.shape}, the image {shape}")
                masks[self.names[obj]] |= mask
        geometry = {}
        if self.bin is not None:
            geometry = {
                "camera_pose": self.bin.bin_from_camera(name),
                "bin_pose": np.eye(4),
                "bin_box": self.bin.box,
                "pose_is_estimate": self.bin.pose_is_estimate,
            }
        return Frame(
            name=name,
            color=color,
            candidates=candidates,
            depth=depth,
            intrinsics=self.camera.per_frame[image_id],
            masks=masks,
            bin_mask=None if self.bin is not None else np.ones(shape, bool),
            color_file=color_path.relative_to(self.path).as_posix(),
            **geometry,
        )
