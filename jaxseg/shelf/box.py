"""Fitting the bin's box: a first box from the bin model, each face then pulled onto the scene's
depth points (in the bin frame)."""

from __future__ import annotations

import numpy as np

from ..errors import DataError
from ..geometry import BinBox


def _histogram_mode(values: np.ndarray, bin_width: float = 0.002) -> float:
    if values.size == 0:
        raise DataError("the bin model has no points on one of its side walls")
    edges = np.arange(values.min(), values.max() + 2 * bin_width, bin_width)
    counts, edges = np.histogram(values, bins=edges)
    peak = int(np.argmax(counts))
    return float((edges[peak] + edges[peak + 1]) / 2)


def box_from_model(model_points: np.ndarray) -> BinBox:
    """A first box from a bin model point cloud (side walls and lips only, as the MIT models):
    side walls at the densest y on each side, floor/ceiling/back at robust extremes."""
    points = np.asarray(model_points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 100:
        raise DataError(f"a bin model needs at least 100 points of (x, y, z), got {points.shape}")
    points = points[np.all(np.isfinite(points), axis=1)]
    y = points[:, 1]
    middle = float(np.median(y))
    lo_x, hi_x = np.percentile(points[:, 0], [1, 99])
    lo_z, hi_z = np.percentile(points[:, 2], [1, 99])
    return BinBox(
        depth=float(hi_x),
        right=_histogram_mode(y[y < middle]),
        left=_histogram_mode(y[y >= middle]),
        floor=float(lo_z),
        ceiling=float(hi_z),
    )


def _refine_faces(box: BinBox, points: np.ndarray, search: float, band: float) -> BinBox:
    """Move each face to the densest plane of scene points within ``search`` of it (a histogram
    mode, so clutter and the mirror images below a shiny floor do not drag it), then to the
    median of the points within ``band`` of that plane."""
    margin = 0.01
    x, y, z = points[:, 0], points[:, 1], points[:, 2]
    in_x = (x > margin) & (x < box.depth - margin)
    in_y = (y > box.right + margin) & (y < box.left - margin)
    in_z = (z > box.floor + margin) & (z < box.ceiling - margin)
    candidates = {
        "floor": (z, in_x & in_y),
        "ceiling": (z, in_x & in_y),
        "right": (y, in_x & in_z),
        "left": (y, in_x & in_z),
        "depth": (x, in_y & in_z),
    }
    updated = {}
    for face, (coordinate, within) in candidates.items():
        level = getattr(box, face)
        near = coordinate[within & (np.abs(coordinate - level) < search)]
        if near.size >= 50:
            counts, edges = np.histogram(
                near, bins=np.arange(level - search, level + search, 0.002)
            )
            counts = np.convolve(counts, np.ones(3), mode="same")
            level = float(edges[np.argmax(counts)] + 0.001)
            plane = near[np.abs(near - level) < band]
            level = float(np.median(plane)) if plane.size >= 20 else level
        updated[face] = level
    return box._replace(**updated)


def fit_bin_box(
    model_points: np.ndarray,
    scene_points: np.ndarray | None = None,
    *,
    search: float = 0.03,
    band: float = 0.008,
) -> BinBox:
    """Fit a box to a bin model point cloud, then pull each face onto the observed scene.

    ``scene_points`` are depth points in the bin frame (any frames of the bin). Each face moves
    to the densest plane within ``search`` metres of its model position: the model bounds how
    far a face may go, so the top of an object cannot pass for the floor or the ceiling.
    """
    box = box_from_model(model_points)
    if scene_points is None:
        return box
    points = np.asarray(scene_points, dtype=np.float64).reshape(-1, 3)
    points = points[np.all(np.isfinite(points), axis=1)]
    return _refine_faces(box, points, search, band)
