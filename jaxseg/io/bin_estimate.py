"""``--bin-box auto``: the bin's box estimated from depth, in the bin frame the camera poses give
(origin in the middle of the opening's bottom edge, x into the bin, y to the left, z up).

Walls are planes: the back wall and the side walls crowd the densest 1 cm slices ahead and to
either side of the bin's middle; the back wall's points end at the ceiling (the bin above shows
only past the ceiling board's gap). An estimate: ``import`` says so and records it in the data
set's notes; docs/own-frames.md gives its error on the sample scenes."""

from __future__ import annotations

import numpy as np

from ..checks import check_bin_box
from ..errors import DataError
from ..geometry import BinBox, sampled_points

SLICE_M = 0.01  # the slices' thickness
FAR_M = 1.5  # points further than this from the origin along an axis are not the bin's
SPARSE = 0.25  # a slice with fewer points than this share of the run's median ends the run
WALL_SLICES = 4  # the last slices of a run where a wall's peak is looked for
WALL_PEAK = 2.0  # times the run's median: a slice this dense is a wall
LEAST_POINTS = 2000  # depth points in the bin that an estimate needs


def bin_points(depth, intrinsics, bin_from_camera, step: int = 2) -> np.ndarray:
    """(n, 3) points of valid depth (every ``step``-th pixel) in the bin frame."""
    return sampled_points(depth, np.asarray(intrinsics, np.float64), bin_from_camera, step)


def run_end(values: np.ndarray, start: float, sign: float) -> float:
    """Where the run of well-filled slices from ``start`` (going ``sign``: +1 or -1) ends:
    the densest slice of its last ``WALL_SLICES`` where one stands out, else its end.

    >>> values = np.concatenate([np.linspace(0, 0.3, 3000), np.full(900, 0.305), [0.6]])
    >>> round(run_end(values, 0.0, +1), 3)
    0.305
    """
    edges = start + sign * np.arange(0, FAR_M + SLICE_M, SLICE_M)
    counts = np.histogram(sign * values, bins=np.sort(sign * edges))[0]  # outward from start
    end = 0
    while end < len(counts) - 1 and (end < 3 or not _gap(counts, end)):
        end += 1
    if end == 0:
        return float(start)
    median = np.median(counts[:end])
    last = range(max(0, end - WALL_SLICES), end)
    peak = max(last, key=lambda i: counts[i])
    at = peak if counts[peak] >= WALL_PEAK * median else end - 0.5
    return float(start + sign * (at + 0.5) * SLICE_M)


def _gap(counts: np.ndarray, at: int) -> bool:
    """Whether slices ``at`` and the next are both sparse against the run before them."""
    least = SPARSE * np.median(counts[:at])
    return counts[at] < least and counts[at + 1] < least


def densest(values: np.ndarray, low: float, high: float) -> float:
    """The middle of the densest ``SLICE_M`` slice of ``values`` from ``low`` to ``high``: a
    wall, a plane that the camera sees at a slant, crowds its slice.

    >>> round(densest(np.concatenate([np.linspace(0, 0.3, 300), np.full(90, 0.255)]), 0, 1), 3)
    0.255
    """
    return densest_slice(values, low, high)[0]


def densest_slice(values: np.ndarray, low: float, high: float) -> tuple[float, int]:
    """``densest``'s middle and the count of points in its slice."""
    edges = np.arange(low, high + SLICE_M / 2, SLICE_M)
    counts = np.histogram(values, bins=edges)[0]
    return float(edges[np.argmax(counts)] + SLICE_M / 2), int(counts.max(initial=0))


def estimate_box(points: np.ndarray, where: str = "--bin-box auto") -> BinBox:
    """The box of points in the bin frame: the back wall at the densest slice ahead, the side
    walls at the denser of the densest slices to either side (mirrored: the bin frame's origin
    is the opening's middle), the ceiling where the back wall's points end (``run_end``: the
    bin above shows past the ceiling board), the floor at z = 0 (the origin is on it)."""
    x, y, z = points.T
    ahead = (x > 0.05) & (x < FAR_M) & (np.abs(y) < 0.6) & (z > 0.02) & (z < 0.6)
    if ahead.sum() < LEAST_POINTS:
        raise DataError(
            f"{where}: only {ahead.sum()} depth points lie ahead of the bin's opening (an "
            f"estimate needs {LEAST_POINTS}): give the box (--bin-box W,H,D) or check the "
            "camera poses"
        )
    back = densest(x[ahead], 0.1, FAR_M)
    inner = ahead & (x < back - SLICE_M)
    right, left = densest_slice(y[inner], -0.6, -SLICE_M), densest_slice(y[inner], SLICE_M, 0.6)
    half = max(-right[0], left[0]) if right[1] == left[1] else max(right, left, key=_count)[0]
    half = abs(half)  # the opening's middle is the origin: the walls at -W/2 and W/2
    on_back = (np.abs(x - back) < SLICE_M) & (np.abs(y) < half) & (z > 0.02) & (z < 0.6)
    if on_back.sum() < LEAST_POINTS // 10:
        raise DataError(
            f"{where}: the back wall is hardly seen ({on_back.sum()} depth points on it): give "
            "the box (--bin-box W,H,D)"
        )
    ceiling = run_end(z[on_back], float(np.median(z[on_back])), +1)  # a gap: the ceiling
    return check_bin_box(BinBox(back, -half, half, 0.0, ceiling), where)


def _count(found: tuple[float, int]) -> int:
    return found[1]


def describe_box(box: BinBox) -> str:
    """The box's sizes for a message.

    >>> describe_box(BinBox(0.4, -0.15, 0.15, 0.0, 0.25))
    'width 0.300 m, height 0.250 m, depth 0.400 m'
    """
    width, height = box.left - box.right, box.ceiling - box.floor
    return f"width {width:.3f} m, height {height:.3f} m, depth {box.depth:.3f} m"
