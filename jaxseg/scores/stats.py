"""How sure a score is: paired bootstrap intervals over frames (and over scenes, then frames).

A resample draws frames with replacement and recomputes the protocol's F0.5 (F0.5 of the mean
precision and mean recall over the resampled frames' pairs, ``metrics.summarize``). A paired
interval of a difference draws the same frames for both models, so that frame-to-frame spread
common to both cancels. With several scenes, scenes are drawn first, then frames within each.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..errors import JaxsegError
from .metrics import PairScore, f_beta

RESAMPLES = 2000
SEED = 0


class Interval(NamedTuple):
    """A point value and its 95 % bootstrap interval (None where fewer than 2 frames)."""

    value: float
    low: float | None
    high: float | None

    def to_json(self) -> dict:
        ci = None if self.low is None else [self.low, self.high]
        return {"value": self.value, "ci95": ci}


def frame_sums(pairs: Sequence[PairScore]) -> tuple[list[str], np.ndarray]:
    """The frames in first-seen order, and per frame (sum of precisions, sum of recalls, pairs),
    summed in target order: the same scoring in another order gives the same sums, bit for bit."""
    frames: dict[str, int] = {}
    for pair in pairs:
        frames.setdefault(pair.frame, len(frames))
    sums = np.zeros((len(frames), 3))
    for pair in sorted(pairs, key=lambda p: (p.frame, p.target)):
        sums[frames[pair.frame]] += (pair.precision, pair.recall, 1.0)
    return list(frames), sums


def f05_of_sums(sums: np.ndarray) -> np.ndarray:
    """The protocol's F0.5 of (..., frames, 3) per-frame sums, summed over the frames axis."""
    total = sums.sum(axis=-2)
    pairs = np.maximum(total[..., 2], 1.0)
    precision, recall = total[..., 0] / pairs, total[..., 1] / pairs
    denominator = 0.25 * precision + recall
    safe = np.where(denominator > 0, denominator, 1.0)
    return np.where(denominator > 0, 1.25 * precision * recall / safe, 0.0)


def resample_indices(
    scene_sizes: Sequence[int], resamples: int, rng: np.random.Generator
) -> np.ndarray:
    """(resamples, total frames) indices into the concatenated scenes: scenes drawn with
    replacement (when more than one), then each drawn scene's frames with replacement."""
    offsets = np.concatenate([[0], np.cumsum(scene_sizes)])
    n_scenes = len(scene_sizes)
    rows = []
    for _ in range(resamples):
        scenes = rng.integers(0, n_scenes, n_scenes) if n_scenes > 1 else np.zeros(1, int)
        row = [offsets[s] + rng.integers(0, scene_sizes[s], scene_sizes[s]) for s in scenes]
        rows.append(np.concatenate(row))
    # Rows differ in length when scenes differ in size: pad with -1 (a frame of zero sums).
    width = max(len(row) for row in rows)
    out = np.full((resamples, width), -1)
    for i, row in enumerate(rows):
        out[i, : len(row)] = row
    return out


def paired_frames(a: Sequence[PairScore], b: Sequence[PairScore]) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame sums of two scorings of the same frames, aligned by frame name; refused in one
    line when they score different frames."""
    frames_a, sums_a = frame_sums(a)
    frames_b, sums_b = frame_sums(b)
    if sorted(frames_a) != sorted(frames_b):
        raise JaxsegError("the two scorings are of different frames; pairing needs the same")
    order = {name: i for i, name in enumerate(frames_b)}
    return sums_a, sums_b[[order[name] for name in frames_a]]


def _percentiles(values: np.ndarray) -> tuple[float, float]:
    low, high = np.percentile(values, [2.5, 97.5])
    return float(low), float(high)


def bootstrap_f05(
    scenes: Sequence[Sequence[PairScore]], resamples: int = RESAMPLES, seed: int = SEED
) -> Interval:
    """F0.5 over all the scenes' pairs and its 95 % interval (scenes, then frames, resampled)."""
    sums = [frame_sums(pairs)[1] for pairs in scenes]
    return _bootstrap([(s, s) for s in sums], lambda x, y: x, resamples, seed)


def bootstrap_difference(
    scenes: Sequence[tuple[Sequence[PairScore], Sequence[PairScore]]],
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> Interval:
    """F0.5 of B minus F0.5 of A over the scenes' pairs, and its paired 95 % interval: each
    resample draws the same scenes and frames for A and B. ``scenes``: (A's pairs, B's pairs)
    per scene, each scoring the same frames."""
    return _bootstrap([paired_frames(a, b) for a, b in scenes], lambda x, y: y - x, resamples, seed)


def _bootstrap(paired: list[tuple[np.ndarray, np.ndarray]], statistic, resamples, seed) -> Interval:
    sums_a = np.concatenate([a for a, _ in paired])
    sums_b = np.concatenate([b for _, b in paired])
    value = float(statistic(f05_of_sums(sums_a), f05_of_sums(sums_b)))
    if len(sums_a) < 2:
        return Interval(value, None, None)
    rng = np.random.default_rng(seed)
    index = resample_indices([len(a) for a, _ in paired], resamples, rng)
    padded_a = np.concatenate([sums_a, np.zeros((1, 3))])  # index -1: a frame of zero sums
    padded_b = np.concatenate([sums_b, np.zeros((1, 3))])
    values = statistic(f05_of_sums(padded_a[index]), f05_of_sums(padded_b[index]))
    return Interval(value, *_percentiles(values))


def f05(pairs: Sequence[PairScore]) -> float:
    """The protocol's F0.5 of ``pairs`` (``metrics.summarize``'s, for checking).

    >>> from jaxseg.scores.metrics import PairScore
    >>> round(f05([PairScore("f", "o", 0.91, 0.73, 1, 1, 1)]), 3)
    0.867
    """
    if not pairs:
        return 0.0
    return float(f_beta(np.mean([p.precision for p in pairs]), np.mean([p.recall for p in pairs])))
