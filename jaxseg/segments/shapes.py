"""From smoothed posteriors to segments, on the host with OpenCV: labelling, selection, convex
hull, shrinking and greedy relabelling, every loop bounded (docs/method.md).

All arrays are crop-sized; slot 0 of the candidate axis is the shelf.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import NamedTuple

import cv2
import numpy as np

from ..constants import GRAPH_CUTS, LABELLINGS, SELECTIONS
from ..errors import JaxsegError
from .sizes import SizeStats

SHRINK_STEP = 0.05
MAX_SHRINK_STEPS = math.ceil(1.0 / SHRINK_STEP) + 1
GREEDY_FACTOR = 0.2
DENSE_PATHS = ("fast", "exact")  # docs/performance.md: the fast path's tolerance


class SegmentConfig(NamedTuple):
    """The post-processing variant; the defaults are the paper's configuration.

    >>> SegmentConfig().labelling, SegmentConfig(greedy=False).check().greedy
    ('max_smooth', False)
    """

    labelling: str = "max_smooth"
    selection: str = "max_smooth"
    convex: bool = True
    shrink: bool = True
    greedy: bool = True
    dense: str = "fast"  # the dense stage: "fast" (a stated tolerance) or "exact"

    def check(self) -> SegmentConfig:
        if self.dense not in DENSE_PATHS:
            raise JaxsegError(f"unknown dense path {self.dense!r}; choose from {DENSE_PATHS}")
        if self.labelling not in LABELLINGS:
            raise JaxsegError(f"unknown labelling {self.labelling!r}; choose from {LABELLINGS}")
        if self.selection not in SELECTIONS:
            raise JaxsegError(f"unknown selection {self.selection!r}; choose from {SELECTIONS}")
        return self


def label_pixels(scores: Sequence[np.ndarray], bin_mask: np.ndarray) -> np.ndarray:
    """Candidate slot with the highest score per pixel (O, h, w) -> (h, w); shelf outside the bin.

    Equals ``np.argmax(scores, axis=0)`` (first slot wins ties) but runs slot by slot, which is
    several times faster for a few large slots.

    >>> label_pixels(np.array([[[0.5, 0.2]], [[0.5, 0.7]]]), np.ones((1, 2), bool)).tolist()
    [[0, 1]]
    """
    labels = np.zeros(bin_mask.shape, np.int32)
    best = np.array(scores[0])
    wins = np.empty(bin_mask.shape, bool)
    for slot in range(1, len(scores)):
        np.greater(scores[slot], best, out=wins)
        np.copyto(labels, np.int32(slot), where=wins)
        np.maximum(best, scores[slot], out=best)
    np.copyto(labels, np.int32(0), where=~np.asarray(bin_mask, bool))
    return labels


def beats_others(scores: Sequence[np.ndarray], slot: int) -> tuple[np.ndarray, np.ndarray]:
    """The bars slot ``slot`` (>= 1) must clear to win a pixel, as np.argmax decides ties:
    strictly above every lower slot, at least equal to every higher one."""
    lower = _maximum(scores[:slot])
    higher = scores[slot + 1 :]
    return lower, _maximum(higher) if higher else np.full_like(lower, -np.inf)


def _maximum(arrays: Sequence[np.ndarray]) -> np.ndarray:
    """The elementwise maximum of equally shaped arrays, into one new array."""
    best = np.array(arrays[0])
    for array in arrays[1:]:
        np.maximum(best, array, out=best)
    return best


def _as_uint8(mask: np.ndarray) -> np.ndarray:
    return mask.view(np.uint8) if mask.dtype == bool else mask.astype(np.uint8)


def _outer_contours(region: np.ndarray):
    mode, method = cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
    return cv2.findContours(_as_uint8(region), mode, method)[0]


def fill_holes(region: np.ndarray) -> np.ndarray:
    filled = np.zeros(region.shape, np.uint8)
    cv2.drawContours(filled, _outer_contours(region), -1, 1, thickness=cv2.FILLED)
    return filled.view(bool)


def convex_hull(region: np.ndarray) -> np.ndarray:
    """The filled convex hull of a boolean region (the hull of its outer contours)."""
    hull = np.zeros(region.shape, np.uint8)
    contours = _outer_contours(region)
    if contours:
        cv2.fillConvexPoly(hull, cv2.convexHull(np.concatenate(contours)), 1)
    return hull.view(bool)


def region_at(region: np.ndarray, seed: tuple[int, int]) -> np.ndarray:
    """The 8-connected part of a boolean region that contains pixel ``seed`` (row, column)."""
    frame = np.zeros((region.shape[0] + 2, region.shape[1] + 2), np.uint8)
    flags = 8 | cv2.FLOODFILL_MASK_ONLY | (1 << 8)
    cv2.floodFill(_as_uint8(region), frame, (int(seed[1]), int(seed[0])), 1, 0, 0, flags)
    return frame[1:-1, 1:-1].view(bool)


def select_region(
    labelled: np.ndarray, score: np.ndarray, selection: str, *, fill: bool = True
) -> np.ndarray:
    """Pick the segment among an object's labelled pixels (h, w) bool.

    "all" keeps every pixel, "largest" the largest connected region, "max_smooth" the region
    holding the maximum of ``score`` over the labelled pixels; holes are filled unless
    ``fill`` is False (a convex hull taken next covers them anyway).
    """
    if selection == "all" or not labelled.any():
        return labelled
    if selection == "largest":
        _, regions, stats, _ = cv2.connectedComponentsWithStats(_as_uint8(labelled), 8)
        region = regions == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    else:
        peak = cv2.minMaxLoc(score, mask=_as_uint8(labelled))[3]  # (x, y), first in row order
        region = region_at(labelled, (peak[1], peak[0]))
    return fill_holes(region) if fill else region


class _Posteriors:
    """The working copy of one frame's posteriors and smoothed images, one array per slot.

    Slots are replaced, never written into, so the caller's arrays stay untouched and only
    the slots that change are copied.
    """

    def __init__(self, posterior, smoothed, smooth):
        self.raw = list(posterior)
        self.smoothed = list(smoothed)
        self.smooth = smooth

    def lower(self, slot: int, amount: float) -> None:
        self.raw[slot] = self.raw[slot] - np.float32(amount)
        self.smoothed[slot] = self.smoothed[slot] - np.float32(amount)

    def keep_inside(self, slot: int, segment: np.ndarray, factor: float) -> None:
        """Multiply the slot's posterior by ``factor`` outside ``segment``."""
        raw, mask = np.ascontiguousarray(self.raw[slot]), _as_uint8(segment)
        inside = cv2.copyTo(raw, mask, np.zeros_like(raw))  # raw in the segment, 0 elsewhere
        blurred = self.smooth(inside)
        self.smoothed[slot] = cv2.addWeighted(self.smoothed[slot], factor, blurred, 1 - factor, 0)
        self.raw[slot] = cv2.copyTo(raw, mask, np.float32(factor) * raw)

    def scores(self, labelling: str) -> list[np.ndarray]:
        return self.smoothed if labelling == "max_smooth" else self.raw


class _ArgmaxLabels:
    """Labelling by the best (smoothed) posterior: "max" (raw) or "max_smooth"."""

    def __init__(self, state: _Posteriors, bin_mask: np.ndarray, labelling: str):
        self.state, self.bin_mask, self.labelling = state, bin_mask, labelling

    def initial(self) -> np.ndarray:
        return label_pixels(self.state.scores(self.labelling), self.bin_mask)

    def for_object(self, slot: int) -> Callable[[], np.ndarray]:
        """The object's labelled pixels under the current state; the bar the others set is
        fixed while it shrinks (only its own score changes)."""
        lower, higher = beats_others(self.state.scores(self.labelling), slot)

        def labelled():
            score = self.state.scores(self.labelling)[slot]
            wins = np.greater(score, lower)
            wins &= score >= higher
            wins &= self.bin_mask
            return wins

        return labelled

    def commit(self, slot: int) -> None:
        """Nothing to do: the labels follow the posteriors."""

    def shelf(self) -> np.ndarray:
        scores = self.state.scores(self.labelling)
        return ~self.bin_mask | (scores[0] >= functools.reduce(np.maximum, scores[1:]))


class _CutLabels:
    """Graph-cut labelling: one alpha-expansion, then expansion moves as posteriors change.

    An object's labelled pixels are the frame's current labels while no posterior has changed
    since they were cut; otherwise the best expansion move of the object over the others'
    labels (its own pixels relabelled among the others first, see ``_without``). While the
    object shrinks or is scaled by the greedy step, its posterior only falls, so each further
    move is restricted to the pixels it held after the previous one: a small max-flow.
    """

    def __init__(self, state: _Posteriors, bin_mask: np.ndarray, grid):
        from . import graphcut

        self.graphcut, self.state, self.bin_mask, self.grid = graphcut, state, bin_mask, grid
        self.labels = graphcut.alpha_expansion(graphcut.unary_costs(state.raw), grid)
        self.basis = list(state.raw)  # the posteriors ``labels`` were cut from
        self.fallback = self.held = self.last = None

    def initial(self) -> np.ndarray:
        return np.where(self.bin_mask, self.labels, np.int32(0))

    def _unchanged(self, basis=None) -> bool:
        basis = self.basis if basis is None else basis
        return all(now is then for now, then in zip(self.state.raw, basis))

    def _without(self, slot: int) -> np.ndarray:
        """The frame's labels with the object's pixels relabelled among the other slots (the
        cheapest other label, then alpha-expansion over those pixels), so that the pairwise
        terms around them are those of a coherent labelling."""
        unary = self.graphcut.unary_costs(self.state.raw)
        own = self.labels == slot
        others = [other for other in range(len(unary)) if other != slot]
        cheapest = np.asarray(others, np.int32)[np.argmin(unary[others], axis=0)]
        start = np.where(own, cheapest, self.labels)
        return self.graphcut.alpha_expansion(
            unary, self.grid, labels=start, alphas=others, active=own
        )

    def _move(self, slot: int) -> np.ndarray:
        if self.last is not None and self._unchanged(self.last[0]):
            return self.last[1]
        if self.fallback is None:
            self.fallback = self._without(slot)
        unary = self.graphcut.unary_costs(self.state.raw)
        moved = self.graphcut.expansion_move(
            unary, self.fallback, slot, self.grid, active=self.held
        )
        self.held, self.last = moved == slot, (list(self.state.raw), moved)
        return moved

    def for_object(self, slot: int) -> Callable[[], np.ndarray]:
        self.fallback = None  # the labels without this object, made at its first move
        self.held = self.labels == slot if self._unchanged() else None
        self.last = None  # (posteriors, labels) of the object's latest move

        def labelled():
            if self._unchanged():
                return (self.labels == slot) & self.bin_mask
            return (self._move(slot) == slot) & self.bin_mask

        return labelled

    def commit(self, slot: int) -> None:
        """Make the object's labels under its final (shrunk, greedy-scaled) posterior the
        frame's labels, which the next objects start from."""
        if not self._unchanged():
            self.labels = self._move(slot)
            self.basis = list(self.state.raw)

    def shelf(self) -> np.ndarray:
        return ~self.bin_mask | (self.labels == 0)


def _labeller(state, bin_mask, config, grid):
    if config.labelling not in GRAPH_CUTS:
        return _ArgmaxLabels(state, bin_mask, config.labelling)
    if grid is None:
        raise JaxsegError(f"labelling {config.labelling!r} needs the grid of Potts weights")
    if grid.shape != bin_mask.shape:
        raise JaxsegError(f"the Potts grid {grid.shape} does not fit the crop {bin_mask.shape}")
    return _CutLabels(state, bin_mask, grid)


def _object_segment(slot, state, labeller, bin_mask, sizes, config) -> np.ndarray:
    """Steps 3-6 for one object: labelling, selection, convexity, shrinking."""
    steps = MAX_SHRINK_STEPS if config.shrink and sizes is not None else 0
    labelled_now = labeller.for_object(slot)
    for step in range(steps + 1):
        labelled = labelled_now()
        segment = select_region(
            labelled, state.smoothed[slot], config.selection, fill=not config.convex
        )
        if config.convex:
            segment = convex_hull(segment) & bin_mask
        if step == steps or not sizes.too_large(int(np.count_nonzero(segment))):
            return segment
        state.lower(slot, SHRINK_STEP)


def segment_frame(
    posterior: np.ndarray,
    smoothed: np.ndarray,
    bin_mask: np.ndarray,
    sizes: Sequence[SizeStats | None],
    smooth: Callable[[np.ndarray], np.ndarray],
    config: SegmentConfig = SegmentConfig(),
    *,
    grid=None,
) -> list[np.ndarray]:
    """One segment per candidate slot (the shelf's is what stays labelled shelf at the end).

    Args:
      posterior: (O, h, w) per-pixel posteriors, slot 0 the shelf (not modified).
      smoothed: (O, h, w) their smoothed images (not modified).
      bin_mask: (h, w) bool.
      sizes: per slot, the training size statistics (None: unknown; no shrinking, always
        plausible).
      smooth: the posterior smoothing of one (h, w) image (REFLECT_101 border).
      config: the variant.
      grid: for the graph-cut labellings, the ``jaxseg.segments.graphcut.PottsGrid`` of the crop.
    """
    state = _Posteriors(posterior, smoothed, smooth)
    labeller = _labeller(state, bin_mask, config, grid)
    initial = labeller.initial()
    counts = np.bincount(initial.ravel(), minlength=len(sizes))
    pixels = {slot: int(counts[slot]) for slot in range(1, len(sizes))}
    order = sorted(pixels, key=lambda slot: -pixels[slot])
    segments: list[np.ndarray | None] = [None] * len(sizes)
    for slot in order:
        saved = (state.raw[slot], state.smoothed[slot])
        segment = _object_segment(slot, state, labeller, bin_mask, sizes[slot], config)
        segments[slot] = segment
        if not config.greedy:
            state.raw[slot], state.smoothed[slot] = saved
            continue
        if sizes[slot] is None or sizes[slot].plausible(int(np.count_nonzero(segment))):
            state.keep_inside(slot, segment, GREEDY_FACTOR)
        labeller.commit(slot)
    segments[0] = labeller.shelf()
    return segments
