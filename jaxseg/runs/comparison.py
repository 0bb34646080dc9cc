"""Two models on the same frames (the paper's protocol): each one's P / R / F0.5, the difference
B - A and its paired 95 % bootstrap interval over frames (over scenes, then frames, where there
are several), over all pairs and per object (``jaxseg.scores.stats``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from ..errors import JaxsegError
from ..frame import SHELF
from ..io import Dataset
from ..model import Model
from ..pipeline import Segmenter
from ..scores.metrics import PairScore, Summary, summarize
from ..scores.stats import RESAMPLES, SEED, Interval, bootstrap_difference, bootstrap_f05
from ..segments.shapes import SegmentConfig
from .data import FrameWarnings
from .evaluation import Prepared, Progress, prepare, score_results, segment_timed
from .plan import SEGMENT_CHUNK, chunk_bounds

ScenePairs = tuple[Sequence[PairScore], Sequence[PairScore]]  # (A's pairs, B's pairs), one scene


class Side(NamedTuple):
    """One model's figures: P, R, F0.5 over the pairs, and its F0.5's own interval."""

    summary: Summary
    f05: Interval


class Compared(NamedTuple):
    """A's and B's figures over some pairs, and B - A with its paired interval."""

    a: Side
    b: Side
    difference: Interval
    n_frames: int

    def to_json(self) -> dict:
        return {
            "f05_a": self.a.summary.f05,
            "f05_b": self.b.summary.f05,
            "difference": self.difference.value,
            "ci95": self.difference.to_json()["ci95"],
            "a": {**self.a.summary._asdict(), "ci95": self.a.f05.to_json()["ci95"]},
            "b": {**self.b.summary._asdict(), "ci95": self.b.f05.to_json()["ci95"]},
            "n_frames": self.n_frames,
        }


class Comparison(NamedTuple):
    """All pairs' figures, each object's, the number of scenes and the bootstrap's settings."""

    total: Compared
    objects: dict[str, Compared]
    n_scenes: int
    resamples: int
    seed: int

    def to_json(self) -> dict:
        return {
            **self.total.to_json(),
            "objects": {name: row.to_json() for name, row in self.objects.items()},
            "n_scenes": self.n_scenes,
            "resamples": self.resamples,
            "seed": self.seed,
        }


def check_comparable(a: Model, b: Model, names: tuple[str, str] = ("model A", "model B")) -> None:
    """Refuse, in one line, two models over different objects or features: their scores would
    not measure the same task."""
    for what, of in (("objects", lambda m: set(m.objects) - {SHELF}), ("features", _features)):
        only_a, only_b = sorted(of(a) - of(b)), sorted(of(b) - of(a))
        if only_a or only_b:
            listed = "; ".join(
                f"only {name} has {', '.join(only)}"
                for name, only in zip(names, (only_a, only_b))
                if only
            )
            raise JaxsegError(
                f"{names[0]} and {names[1]} differ in {what} ({listed}): compare models of the "
                f"same {what}"
            )


def _features(model: Model) -> set[str]:
    return set(model.features)


def compare_pairs(
    scenes: Sequence[ScenePairs], resamples: int = RESAMPLES, seed: int = SEED
) -> Comparison:
    """The ``Comparison`` of two scorings of the same frames, per scene (A's pairs, B's pairs):
    over all pairs and per object (each object over the scenes and frames it is in)."""
    scenes = [(list(a), list(b)) for a, b in scenes]
    targets = sorted({pair.target for a, _ in scenes for pair in a})
    objects = {}
    for target in targets:
        only = [
            ([p for p in a if p.target == target], [p for p in b if p.target == target])
            for a, b in scenes
        ]
        objects[target] = compared([s for s in only if s[0]], resamples, seed)
    return Comparison(compared(scenes, resamples, seed), objects, len(scenes), resamples, seed)


def compared(scenes: Sequence[ScenePairs], resamples: int, seed: int) -> Compared:
    """A's and B's figures over the scenes' pairs, and the paired interval of B - A."""
    if not scenes or not any(a for a, _ in scenes):
        raise JaxsegError("the frames compared have no labelled objects to score")
    sides = []
    for which in (0, 1):
        pairs = [scene[which] for scene in scenes]
        sides.append(Side(summarize(sum(pairs, [])), bootstrap_f05(pairs, resamples, seed)))
    difference = bootstrap_difference(scenes, resamples, seed)
    n_frames = sum(len({pair.frame for pair in a}) for a, _ in scenes)
    return Compared(sides[0], sides[1], difference, n_frames)


def score_both(
    a: Segmenter, b: Segmenter, prepared: Prepared, progress: Progress | None = None
) -> tuple[list[PairScore], list[PairScore]]:
    """Both segmenters on the same prepared frames, scored (the paper's protocol)."""
    results_a, _ = segment_timed(a, prepared, progress)
    results_b, _ = segment_timed(b, prepared)
    return score_results(prepared.frames, results_a), score_results(prepared.frames, results_b)


def compare_models(
    model_a: Model,
    model_b: Model,
    scenes: Sequence[Prepared],
    config: SegmentConfig = SegmentConfig(),
    *,
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> Comparison:
    """Segment every scene's prepared frames with both models (``config``: the paper's by
    default) and compare them: B - A with its paired 95 % bootstrap interval over frames (over
    scenes, then frames, where several are given), over all pairs and per object. Models over
    different objects or features are refused.

    >>> # jaxseg.compare_models(paper, learned, [jaxseg.prepare(test_frames)]).total.difference
    """
    check_comparable(model_a, model_b)
    a, b = Segmenter(model_a, config), Segmenter(model_b, config)
    return compare_pairs([score_both(a, b, prepared) for prepared in scenes], resamples, seed)


def compare_in_chunks(
    dataset: Dataset,
    indices: Sequence[int],
    a: Segmenter,
    b: Segmenter,
    *,
    chunk: int | None = None,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
) -> tuple[ScenePairs, list[str]]:
    """Both segmenters' pairs on the frames ``indices`` of ``dataset``, read ``chunk`` frames
    at a time (``plan.chunk_bounds``) with their features computed once; and the names of the
    frames without labels, not scored."""
    pairs_a, pairs_b, unlabelled = [], [], []
    for start, stop in chunk_bounds(len(indices), chunk or SEGMENT_CHUNK):
        frames = [dataset[index] for index in indices[start:stop]]
        if warnings is not None:
            warnings.add(frames)
        scored_a, scored_b = score_both(a, b, prepare(frames), progress)
        pairs_a.extend(scored_a)
        pairs_b.extend(scored_b)
        unlabelled.extend(frame.name for frame in frames if frame.masks is None)
    return (pairs_a, pairs_b), unlabelled
