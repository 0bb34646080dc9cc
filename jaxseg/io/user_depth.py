"""A user's depth images, read and checked (``read_depth_file``: 8-bit depth and depth that a
wrong scale or pose makes are refused), and the bin box estimated from them
(``estimated_bin``, for ``--bin-box auto``)."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..checks import ACCEPT_FLAG, check_depth_plausible, counted
from ..errors import DataError
from ..files import read_image, read_npy, read_rgb
from .bin_estimate import bin_points, describe_box, estimate_box
from .rig import BinPlacement


def read_depth_file(
    path: Path, scale: float, shape: tuple[int, int], geometry=None, accept: bool = False
) -> np.ndarray:
    """Depth in metres (NaN = none) from a 16-bit PNG or a .npy of ``scale`` metres per
    unit; 0 or less = none. 8-bit depth is refused; so is depth that a wrong scale or pose
    makes (``check_depth_plausible``, with ``geometry``: intrinsics, bin_from_camera, box and
    the alternative poses to try),
    unless ``accept``."""
    if path.suffix.lower() == ".npy":
        raw = read_npy(path)
    else:
        raw = read_image(path, cv2.IMREAD_UNCHANGED)
    if raw.ndim != 2 or raw.dtype.kind not in "uif":
        raise DataError(
            f"{path}: depth must be one channel of numbers, not {raw.dtype} {raw.shape}"
        )
    if raw.dtype.itemsize == 1:
        raise DataError(
            f"{path}: 8-bit depth ({raw.dtype}: 256 levels) is a picture of depth, not depth; "
            "give the camera's 16-bit PNGs or float .npy files"
        )
    if raw.shape != shape:
        raise DataError(
            f"{path}: depth is {raw.shape[1]} x {raw.shape[0]}, its colour image "
            f"{shape[1]} x {shape[0]} (depth must be registered to colour)"
        )
    with np.errstate(invalid="ignore"):
        depth = np.where(raw > 0, raw.astype(np.float64) * scale, np.nan).astype(np.float32)
    if not accept:
        fix = f"{ACCEPT_FLAG} imports it as it is"
        rotated = _bit_rotated(raw)
        if rotated:
            fix = (
                "its values are multiples of 8, as MIT-Princeton's bit-rotated depth PNGs: "
                "read the scene itself (jaxseg fit SCENE) or decode with "
                f"jaxseg.io.mit.decode_depth; {fix}"
            )
        intrinsics, pose, box, alternatives = geometry or (None, None, None, None)
        check_depth_plausible(
            depth,
            str(path),
            scale=None if rotated else scale,  # no other scale mends a bit rotation
            intrinsics=intrinsics,
            bin_from_camera=pose,
            box=box,
            fix=fix,
            alternatives=alternatives,
        )
    return depth


def _bit_rotated(raw: np.ndarray) -> bool:
    """Whether integer depth looks like MIT-Princeton's bit rotation read as plain numbers
    (depth below 0.82 m becomes 8 x its value: nearly every value a multiple of 8)."""
    if raw.dtype.kind not in "ui":
        return False
    values = raw[raw > 0]
    return values.size > 100 and np.mean(values % 8 == 0) > 0.95


BOX_FRAMES = 8  # frames, spread over the data set, that ``--bin-box auto`` looks at


def estimated_bin(
    bin: BinPlacement, pairs, scale, intrinsics, accept: bool = False
) -> BinPlacement:
    """``bin`` with its box estimated from the depth of up to ``BOX_FRAMES`` frames
    (``estimate_box``) and a note saying so, for the data set and the user."""
    with_depth = [(key, c, d) for key, c, d in pairs if d is not None]
    if not with_depth or intrinsics is None:
        raise DataError(
            "--bin-box auto estimates the box from depth: give --depth and --intrinsics"
        )
    chosen = with_depth[:: max(1, len(with_depth) // BOX_FRAMES)][:BOX_FRAMES]
    clouds = []
    for key, color_path, depth_path in chosen:
        shape = read_image_size(color_path)
        depth = read_depth_file(depth_path, scale, shape, None, accept)  # no box yet
        matrix = intrinsics.for_frame(int(key) if key.isdigit() else None, str(color_path))
        clouds.append(bin_points(depth, matrix, bin.bin_from_camera(key)))
    box = estimate_box(np.concatenate(clouds))
    note = (
        f"bin box estimated from the depth of {counted(len(chosen), 'frame')} at import "
        f"({describe_box(box)}): an estimate, not a measurement; give --bin-box W,H,D "
        "where the bin can be measured"
    )
    return bin._replace(box=box, notes=(*bin.notes, note))


def read_image_size(path: Path) -> tuple[int, int]:
    """An image's (rows, columns), decoded (colour images are small beside their depth)."""
    return read_rgb(path).shape[:2]
