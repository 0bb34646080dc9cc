"""The six per-pixel features of the paper, computed on the host.

Every feature is an integer code per pixel of the frame's crop (the bounding box of its bin mask);
``NO_VALUE`` marks pixels where a feature does not apply (3D features without depth, height2D with
depth, anything the data set cannot provide).
"""

from __future__ import annotations

from typing import NamedTuple

import cv2
import numpy as np

from .constants import FEATURES
from .errors import DataError
from .frame import Frame
from .geometry import (
    backproject_where,
    distance_to_shelf,
    front_plane_hits,
    opening_window,
    ray_steps,
    transform_coordinates,
    transform_points,
)

N_BINS = {"color": 183, "edge": 2, "miss3d": 2, "dist2shelf": 101, "height3d": 256, "height2d": 256}
NO_VALUE = -1

WHITE, GRAY, BLACK = 180, 181, 182
CANNY_THRESHOLDS = (80, 240)
EDGE_DILATION = 11
MAX_DIST2SHELF_MM = 100


class FeatureImages(NamedTuple):
    """Feature codes of one frame, cropped to its bin mask's bounding box.

    Attributes:
      codes: (6, h, w) int16 in the order of ``FEATURES``; ``NO_VALUE`` where undefined.
      bin_mask: (h, w) bool, the pixels of the bin's opening.
      crop: (top, left, bottom, right) of the crop in the full frame (bottom/right exclusive).
      frame_shape: (H, W) of the full frame.
    """

    codes: np.ndarray
    bin_mask: np.ndarray
    crop: tuple[int, int, int, int]
    frame_shape: tuple[int, int]

    def feature(self, name: str) -> np.ndarray:
        return self.codes[FEATURES.index(name)]

    def crop_image(self, image: np.ndarray) -> np.ndarray:
        top, left, bottom, right = self.crop
        return image[top:bottom, left:right]

    def uncrop(self, mask: np.ndarray) -> np.ndarray:
        """Place a crop-sized mask back into the full frame (False elsewhere)."""
        full = np.zeros(self.frame_shape, dtype=bool)
        top, left, bottom, right = self.crop
        full[top:bottom, left:right] = mask
        return full


def color_code(rgb: np.ndarray) -> np.ndarray:
    """Hue 0..179 for saturated pixels, 180/181/182 for white/gray/black unsaturated ones.

    >>> color_code(np.array([[[255, 0, 0], [255, 255, 255], [30, 30, 30]]], np.uint8)).tolist()
    [[0, 180, 182]]
    """
    return _color_from_hsv(cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV))


_GRAY_CODES = np.where(np.arange(256) > 200, WHITE, np.where(np.arange(256) >= 50, GRAY, BLACK))
_GRAY_CODES = _GRAY_CODES.astype(np.int16)  # an unsaturated pixel's code, by its value


def _color_from_hsv(hsv: np.ndarray) -> np.ndarray:
    hue, saturation, value = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    unsaturated = (saturation < 90) | (value < 20)
    return np.where(unsaturated, _GRAY_CODES[value], hue.astype(np.int16))


def edge_code(rgb: np.ndarray) -> np.ndarray:
    """1 near edges of the HSV value channel (Canny 80/240, dilated by an 11x11 ellipse)."""
    value = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)[..., 2]
    return _edges_in(value, (0, 0, *value.shape))


def _edges_in(value: np.ndarray, crop) -> np.ndarray:
    """``edge_code`` of the crop (top, left, bottom, right) of a whole frame's HSV value: Canny
    on the whole frame, the dilation on the crop and the margin it reaches."""
    edges = cv2.Canny(np.ascontiguousarray(value), *CANNY_THRESHOLDS)
    top, left, bottom, right = crop
    reach = EDGE_DILATION // 2
    low, high = max(top - reach, 0), min(bottom + reach, value.shape[0])
    first, last = max(left - reach, 0), min(right + reach, value.shape[1])
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (EDGE_DILATION, EDGE_DILATION))
    dilated = cv2.dilate(edges[low:high, first:last], kernel)
    inner = dilated[top - low : bottom - low, left - first : right - first]
    return (inner > 0).astype(np.int16)


def height_code(height_m: np.ndarray) -> np.ndarray:
    """256 bins of 2 mm from -0.10 m; NaN -> NO_VALUE.

    >>> height_code(np.array([-1.0, 0.0, 0.1, 9.0, np.nan])).tolist()
    [0, 50, 100, 255, -1]
    """
    with np.errstate(invalid="ignore"):
        bins = np.floor(np.clip((height_m + 0.1) * 500, 0, 255))
    return np.where(np.isfinite(height_m), bins, NO_VALUE).astype(np.int16)


def dist2shelf_code(distance_mm: np.ndarray) -> np.ndarray:
    """Millimetres clipped to 0..100 (clipped before the integer cast); NaN -> NO_VALUE.

    >>> dist2shelf_code(np.array([3.4, 250.0, 70000.0, np.nan])).tolist()
    [3, 100, 100, -1]
    """
    with np.errstate(invalid="ignore"):
        clipped = np.round(np.clip(distance_mm, 0, MAX_DIST2SHELF_MM))
    return np.where(np.isfinite(distance_mm), clipped, NO_VALUE).astype(np.int16)


def geometry_images(frame: Frame) -> dict[str, np.ndarray]:
    """Full-frame 3D quantities: "bin_mask", "dist2shelf" (mm), "height3d", "height2d" (m).

    Each is NaN where undefined: the 3D ones where there is no depth, height2d where there is.
    """
    bin_from_camera = frame.bin_from_camera
    box = frame.bin_box
    inside, front_height = front_plane_hits(box, frame.intrinsics, bin_from_camera, frame.shape)
    result = {"bin_mask": inside}
    if frame.depth is None:
        nothing = np.full(frame.shape, np.nan)
        return result | {"dist2shelf": nothing, "height3d": nothing, "height2d": nothing}
    has_depth = np.isfinite(frame.depth)
    points = transform_points(
        bin_from_camera, backproject_where(frame.depth, frame.intrinsics, has_depth)
    )
    dist2shelf = np.full(frame.shape, np.nan)
    dist2shelf[has_depth] = 1000.0 * distance_to_shelf(box, points)
    height3d = np.full(frame.shape, np.nan)
    height3d[has_depth] = points[:, 2] - box.floor
    result["dist2shelf"] = dist2shelf
    result["height3d"] = height3d
    result["height2d"] = np.where(has_depth, np.nan, front_height)
    return result


def bin_mask_crop(bin_mask: np.ndarray) -> tuple[int, int, int, int]:
    """Bounding box (top, left, bottom, right) of the largest connected region of a bin mask
    (its regions found within the bounding box of all its pixels)."""
    rows, columns = np.flatnonzero(bin_mask.any(axis=1)), np.flatnonzero(bin_mask.any(axis=0))
    if rows.size == 0:
        raise DataError("the bin mask is empty: the bin's opening is not in view")
    low, first = rows[0], columns[0]
    if _one_region(bin_mask[low : rows[-1] + 1]):
        return int(low), int(first), int(rows[-1] + 1), int(columns[-1] + 1)
    inner = bin_mask[low : rows[-1] + 1, first : columns[-1] + 1].astype(np.uint8)
    _, _, stats, _ = cv2.connectedComponentsWithStats(inner, 8)
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    left, top, width, height = stats[largest, :4]
    top, left = int(top + low), int(left + first)
    return top, left, top + int(height), left + int(width)


def _one_region(rows: np.ndarray) -> bool:
    """Whether a mask's rows (every one holding a pixel) form one 8-connected region because
    each row is one run and each run touches the next row's (as the projected opening of a
    bin): then the largest region is the whole mask, with no labelling needed.

    >>> _one_region(np.array([[0, 1, 1, 0], [1, 1, 0, 0]], bool)), _one_region(np.eye(3) < 1)
    (True, False)
    """
    if not rows.any(axis=1).all():
        return False
    width = rows.shape[1]
    start = np.argmax(rows, axis=1)
    end = width - np.argmax(rows[:, ::-1], axis=1)  # exclusive
    if not np.array_equal(np.count_nonzero(rows, axis=1), end - start):
        return False
    return bool(np.all(start[1:] <= end[:-1]) and np.all(start[:-1] <= end[1:]))


def compute_features(frame: Frame) -> FeatureImages:
    """The six feature codes of a frame, cropped to its bin mask.

    Geometry comes from the frame's poses and bin box when it has them, else from the
    ``precomputed`` images its data set ships; features neither can give are ``NO_VALUE``.
    miss3D comes from the depth image, or, for a frame without one, from where its precomputed
    height3D is defined. Only the bin mask and the edges' Canny pass (its hysteresis is not
    local) look at the whole frame; every other step works on the crop's pixels.
    """
    bin_mask, crop, front_height = _mask_crop_and_front_height(frame)
    top, left, bottom, right = crop
    window = (slice(top, bottom), slice(left, right))
    hsv = cv2.cvtColor(frame.color, cv2.COLOR_RGB2HSV)
    shape = (bottom - top, right - left)
    precomputed = {k: np.asarray(v)[window] for k, v in frame.precomputed.items()}
    if frame.depth is not None:
        miss3d = (~np.isfinite(frame.depth[window])).astype(np.int16)
    elif "height3d" in precomputed:  # no usable depth: 3D where the data set has 3D
        miss3d = (~np.isfinite(precomputed["height3d"])).astype(np.int16)
    else:
        miss3d = np.full(shape, NO_VALUE, np.int16)
    if frame.has_geometry:
        geometry = _geometry_codes(frame, crop, front_height)
    else:
        nothing = np.full(shape, np.nan)
        geometry = [
            dist2shelf_code(np.asarray(precomputed.get("dist2shelf", nothing), np.float64)),
            height_code(np.asarray(precomputed.get("height3d", nothing), np.float64)),
            height_code(np.asarray(precomputed.get("height2d", nothing), np.float64)),
        ]
    color = _color_from_hsv(hsv[window])
    codes = np.stack([color, _edges_in(hsv[..., 2], crop), miss3d, *geometry])
    return FeatureImages(
        codes=codes,
        bin_mask=np.ascontiguousarray(bin_mask),
        crop=crop,
        frame_shape=frame.shape,
    )


def _mask_crop_and_front_height(frame: Frame):
    """The crop's bin mask, the crop (top, left, bottom, right) and, for a frame with geometry,
    the crop's front-plane heights (else None). The rays are traced only where the opening can
    be seen (``geometry.opening_window``) or, for a data set's own bin mask, in its crop: the
    numbers of ``front_plane_hits`` on the whole frame."""
    given = frame.bin_mask
    if given is None and not frame.has_geometry:
        given = frame.precomputed["bin_mask"]
    if given is not None and not frame.has_geometry:
        top, left, bottom, right = _crop_of(frame, given)
        return np.asarray(given)[top:bottom, left:right], (top, left, bottom, right), None
    hits = (frame.bin_box, frame.intrinsics, frame.bin_from_camera, frame.shape)
    if given is None:
        window = opening_window(*hits)
        inside, front_height = front_plane_hits(*hits, window)
        top, left, bottom, right = _crop_of(frame, inside)
        crop = (top + window[0], left + window[1], bottom + window[0], right + window[1])
        return inside[top:bottom, left:right], crop, front_height[top:bottom, left:right]
    crop = _crop_of(frame, given)
    top, left, bottom, right = crop
    front_height = front_plane_hits(*hits, crop)[1]
    return np.asarray(given)[top:bottom, left:right], crop, front_height


def _crop_of(frame: Frame, bin_mask: np.ndarray) -> tuple[int, int, int, int]:
    try:
        return bin_mask_crop(bin_mask)
    except DataError as error:
        raise DataError(f"frame {frame.name!r}: {error}") from None


def _geometry_codes(frame: Frame, crop, front_height: np.ndarray) -> list[np.ndarray]:
    """The dist2shelf, height3d and height2d codes of the crop (top, left, bottom, right), the
    numbers of ``geometry_images`` computed for the crop's pixels only (3D ones where there is
    depth, height2d where there is none)."""
    top, left, bottom, right = crop
    shape = (bottom - top, right - left)
    if frame.depth is None:
        return [np.full(shape, NO_VALUE, np.int16)] * 2 + [height_code(front_height)]
    depth = frame.depth[top:bottom, left:right]
    has_depth = np.isfinite(depth)
    rows, columns = np.nonzero(has_depth)
    across, down = ray_steps(frame.intrinsics, frame.shape)
    z = depth[rows, columns]
    camera = (across[left:right][columns] * z, down[top:bottom][rows] * z, z.astype(np.float64))
    box = frame.bin_box
    points = transform_coordinates(frame.bin_from_camera, camera)
    dist2shelf = np.full(shape, NO_VALUE, np.int16)
    dist2shelf[rows, columns] = dist2shelf_code(1000.0 * distance_to_shelf(box, points))
    height3d = np.full(shape, NO_VALUE, np.int16)
    height3d[rows, columns] = height_code(points[2] - box.floor)
    height2d = np.full(shape, NO_VALUE, np.int16)
    height2d[~has_depth] = height_code(front_height[~has_depth])
    return [dist2shelf, height3d, height2d]


def check_features(features: FeatureImages) -> None:
    """Raise DataError unless every code lies in its feature's range (or is NO_VALUE)."""
    for index, name in enumerate(FEATURES):
        codes = features.codes[index]
        if codes.min() < NO_VALUE or codes.max() >= N_BINS[name]:
            raise DataError(f"feature {name} has codes outside 0..{N_BINS[name] - 1}")
