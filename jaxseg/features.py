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
from .geometry import backproject_where, distance_to_shelf, front_plane_hits, transform_points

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
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    hue, saturation, value = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    unsaturated = (saturation < 90) | (value < 20)
    gray_code = np.where(value > 200, WHITE, np.where(value >= 50, GRAY, BLACK))
    return np.where(unsaturated, gray_code, hue).astype(np.int16)


def edge_code(rgb: np.ndarray) -> np.ndarray:
    """1 near edges of the HSV value channel (Canny 80/240, dilated by an 11x11 ellipse)."""
    value = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)[..., 2]
    edges = cv2.Canny(value, *CANNY_THRESHOLDS)
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (EDGE_DILATION, EDGE_DILATION))
    return (cv2.dilate(edges, kernel) > 0).astype(np.int16)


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
    """Bounding box (top, left, bottom, right) of the largest connected region of a bin mask."""
    count, labels, stats, _ = cv2.connectedComponentsWithStats(bin_mask.astype(np.uint8), 8)
    if count < 2:
        raise DataError("the bin mask is empty: the bin's opening is not in view")
    largest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    left, top, width, height = stats[largest, :4]
    return int(top), int(left), int(top + height), int(left + width)


def compute_features(frame: Frame) -> FeatureImages:
    """The six feature codes of a frame, cropped to its bin mask.

    Geometry comes from the frame's poses and bin box when it has them, else from the
    ``precomputed`` images its data set ships; features neither can give are ``NO_VALUE``.
    miss3D comes from the depth image, or, for a frame without one, from where its precomputed
    height3D is defined.
    """
    geometry = geometry_images(frame) if frame.has_geometry else dict(frame.precomputed)
    bin_mask = frame.bin_mask if frame.bin_mask is not None else geometry["bin_mask"]
    try:
        crop = bin_mask_crop(bin_mask)
    except DataError as error:
        raise DataError(f"frame {frame.name!r}: {error}") from None
    nothing = np.full(frame.shape, np.nan)
    if frame.depth is not None:
        miss3d = (~np.isfinite(frame.depth)).astype(np.int16)
    elif "height3d" in frame.precomputed:  # no usable depth: 3D where the data set has 3D
        miss3d = (~np.isfinite(np.asarray(frame.precomputed["height3d"]))).astype(np.int16)
    else:
        miss3d = np.full(frame.shape, NO_VALUE, np.int16)
    codes = np.stack(
        [
            color_code(frame.color),
            edge_code(frame.color),
            miss3d,
            dist2shelf_code(np.asarray(geometry.get("dist2shelf", nothing), np.float64)),
            height_code(np.asarray(geometry.get("height3d", nothing), np.float64)),
            height_code(np.asarray(geometry.get("height2d", nothing), np.float64)),
        ]
    )
    top, left, bottom, right = crop
    return FeatureImages(
        codes=np.ascontiguousarray(codes[:, top:bottom, left:right]),
        bin_mask=np.ascontiguousarray(bin_mask[top:bottom, left:right]),
        crop=crop,
        frame_shape=frame.shape,
    )


def check_features(features: FeatureImages) -> None:
    """Raise DataError unless every code lies in its feature's range (or is NO_VALUE)."""
    for index, name in enumerate(FEATURES):
        codes = features.codes[index]
        if codes.min() < NO_VALUE or codes.max() >= N_BINS[name]:
            raise DataError(f"feature {name} has codes outside 0..{N_BINS[name] - 1}")
