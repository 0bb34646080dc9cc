"""The frame type: one RGB-D view of a shelf bin with its geometry and (optionally) its labels."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from .checks import check_bin_box, check_name, check_pose, clash, finite_float
from .errors import DataError
from .geometry import BinBox

SHELF = "shelf"
PRECOMPUTED_KEYS = ("dist2shelf", "height3d", "height2d")


@dataclass(frozen=True)
class Frame:
    """One RGB-D frame of a shelf bin.

    Attributes:
      name: an identifier, unique within its data set.
      color: (H, W, 3) uint8, RGB.
      candidates: the objects said to be in the bin (the shelf is implicit, never listed).
      depth: (H, W) float32 metres, NaN where the sensor returned nothing; None if unknown.
      intrinsics: 3x3 camera matrix of the colour image (depth is registered to it).
      camera_pose: 4x4 world_from_camera.
      bin_pose: 4x4 world_from_bin.
      bin_box: the bin's box model in the bin frame.
      masks: ground truth, object name -> (H, W) bool; None for unlabelled frames.
      fully_labelled: every object in the bin has a mask, so "bin minus objects" is the shelf.
      bin_mask: (H, W) bool pixels of the bin's opening, when the data set gives it; otherwise
        it is derived from the geometry.
      precomputed: 3D feature images a data set ships instead of geometry ("dist2shelf" in mm,
        "height3d" and "height2d" in metres above the floor, NaN where undefined).
      shelf_mask: (H, W) bool, the shelf's pixels when a data set labels them explicitly (RBO
        2015); training then uses it instead of "bin minus objects".
      pose_is_estimate: the bin pose is only an initial estimate (from kinematics, say), to be
        refined against the shelf model before computing shelf features.
      color_file: the colour image's file, relative to its data set's folder (e.g.
        "frame-000000.color.png"), as COCO's ``file_name``; None for a frame made in memory.

    >>> f = Frame("a", np.zeros((4, 4, 3), np.uint8), ("duck",), bin_mask=np.ones((4, 4), bool))
    >>> f.shape, f.has_geometry
    ((4, 4), False)
    """

    name: str
    color: np.ndarray
    candidates: tuple[str, ...]
    depth: np.ndarray | None = None
    intrinsics: np.ndarray | None = None
    camera_pose: np.ndarray | None = None
    bin_pose: np.ndarray | None = None
    bin_box: BinBox | None = None
    masks: Mapping[str, np.ndarray] | None = None
    fully_labelled: bool = True
    bin_mask: np.ndarray | None = None
    precomputed: Mapping[str, np.ndarray] = field(default_factory=dict)
    shelf_mask: np.ndarray | None = None
    pose_is_estimate: bool = False
    color_file: str | None = None

    def __post_init__(self):
        where = f"frame {self.name!r}"
        color = np.asarray(self.color)
        if color.ndim != 3 or color.shape[2] != 3 or color.dtype != np.uint8:
            raise DataError(
                f"{where}: colour must be (H, W, 3) uint8, got {color.shape} {color.dtype}"
            )
        shape = color.shape[:2]
        if 0 in shape:
            raise DataError(f"{where}: the colour image is empty ({shape[0]} x {shape[1]})")
        if isinstance(self.candidates, str):
            raise DataError(f"{where}: candidates must be a list of names, not {self.candidates!r}")
        try:
            candidates = tuple(check_name(name, "object") for name in self.candidates)
        except DataError as error:
            raise DataError(f"{where}: {error}") from None
        if not candidates:
            raise DataError(f"{where}: no candidate objects")
        if clash((SHELF, *candidates)):
            raise DataError(
                f"{where}: candidates must be distinct objects without 'shelf', ignoring case "
                f"(their masks are files): {' and '.join(map(repr, clash((SHELF, *candidates))))}"
            )
        object.__setattr__(self, "candidates", candidates)
        if self.depth is not None:
            try:
                depth = np.asarray(self.depth, dtype=np.float32)
            except (TypeError, ValueError):
                raise DataError(f"{where}: depth must be an array of metres") from None
            _check_image(depth, shape, f"{where}: depth")
            if np.any(depth[np.isfinite(depth)] <= 0) or np.any(np.isinf(depth)):
                raise DataError(f"{where}: depth must be positive metres with NaN for no depth")
            object.__setattr__(self, "depth", depth)
        if self.intrinsics is not None:
            object.__setattr__(self, "intrinsics", check_intrinsics(self.intrinsics, where))
        if self.bin_box is not None:
            for name, number in getattr(self.bin_box, "_asdict", dict)().items():
                finite_float(number, f"{where}: bin_box {name}")  # before NumPy sees 10**400
            check_bin_box(self.bin_box, where)
        for name in ("camera_pose", "bin_pose"):
            if getattr(self, name) is not None:
                pose = _float_array(getattr(self, name), f"{where}: {name}")
                object.__setattr__(self, name, check_pose(pose, f"{where}: {name}"))
        if self.masks is not None:
            if not isinstance(self.masks, Mapping):
                raise DataError(f"{where}: masks must map object names to masks")
            masks = {}
            for obj, mask in self.masks.items():
                if obj not in candidates:
                    raise DataError(f"{where}: mask for {obj!r}, which is not a candidate")
                mask = np.asarray(mask)
                _check_image(mask, shape, f"{where}: mask of {obj!r}")
                masks[obj] = mask.astype(bool)
            object.__setattr__(self, "masks", masks)
        for name in ("bin_mask", "shelf_mask"):
            if getattr(self, name) is not None:
                image = np.asarray(getattr(self, name))
                _check_image(image, shape, f"{where}: {name.replace('_', ' ')}")
                object.__setattr__(self, name, image.astype(bool))
        for key, image in self.precomputed.items():
            if key not in PRECOMPUTED_KEYS:
                raise DataError(f"{where}: unknown precomputed feature {key!r}")
            _check_image(np.asarray(image), shape, f"{where}: precomputed {key}")
        if self.bin_mask is None and not self.has_geometry:
            raise DataError(f"{where}: needs either a bin mask or intrinsics, poses and a bin box")

    @property
    def shape(self) -> tuple[int, int]:
        return self.color.shape[:2]

    @property
    def has_geometry(self) -> bool:
        """Whether intrinsics, both poses and the bin box are known."""
        parts = (self.intrinsics, self.camera_pose, self.bin_pose, self.bin_box)
        return all(part is not None for part in parts)

    @property
    def bin_from_camera(self) -> np.ndarray:
        """4x4 transform from camera to bin coordinates."""
        if not self.has_geometry:
            raise DataError(f"frame {self.name!r} has no camera/bin geometry")
        return np.linalg.inv(self.bin_pose) @ self.camera_pose


def frame_warnings(frame: Frame) -> tuple[str, ...]:
    """What a frame lacks that the method needs, without being wrong: its depth has no valid
    pixel, it has no 3D information at all (neither geometry nor precomputed 3D features), or
    its colour is grey (every pixel R = G = B). Each is what the frame has, to follow "has" or
    "have".

    >>> grey = Frame("g", np.full((2, 2, 3), 90, np.uint8), ("duck",), bin_mask=np.ones((2, 2)))
    >>> [warning.split(" (")[0] for warning in frame_warnings(grey)]
    ['no 3D information', 'a grey colour image']
    """
    found = []
    if frame.depth is not None and not np.isfinite(frame.depth).any():
        found.append(
            "no valid depth (no pixel has a depth value): the 3D features are missing there"
        )
    if not frame.has_geometry and not frame.precomputed:
        found.append(
            "no 3D information (no intrinsics, poses and bin box, nor precomputed 3D "
            "features): dist2shelf, height3d and height2d are missing there"
        )
    pixels = frame.color.reshape(-1, 3)
    if np.all(pixels == pixels[:, :1]):
        found.append(
            "a grey colour image (R = G = B everywhere): hue is undefined, colour sees "
            "only white, gray and black"
        )
    return tuple(found)


def _float_array(value, what: str) -> np.ndarray:
    """``value`` as a float64 array, DataError where it is none (text, an int beyond float64)."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError, OverflowError):
        raise DataError(f"{what} must be an array of finite numbers") from None


def check_intrinsics(intrinsics, where: str) -> np.ndarray:
    """``intrinsics`` as a float64 camera matrix: finite, 3x3, last row 0 0 1, positive focal
    lengths (so it is invertible); else DataError, ``where`` first."""
    matrix = _float_array(intrinsics, f"{where}: intrinsics")
    if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
        raise DataError(f"{where}: intrinsics must be a finite 3x3 matrix")
    if not np.array_equal(matrix[2], [0, 0, 1]):
        raise DataError(f"{where}: intrinsics' last row must be 0 0 1")
    if not (matrix[0, 0] > 0 and matrix[1, 1] > 0):
        raise DataError(
            f"{where}: intrinsics' focal lengths (fx {matrix[0, 0]}, fy {matrix[1, 1]}) must "
            "be positive"
        )
    return matrix


def _check_image(image: np.ndarray, shape: tuple[int, int], what: str) -> None:
    if image.shape != shape:
        raise DataError(f"{what} has shape {image.shape}, the colour image {shape}")
