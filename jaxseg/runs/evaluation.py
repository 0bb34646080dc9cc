"""Features, timed segmentation and scores of prepared frames: what ``evaluate`` reports."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

from ..checks import counted
from ..errors import DataError
from ..features import FeatureImages, compute_features
from ..frame import SHELF, Frame
from ..io import Dataset, frames_without_labels
from ..io.coco import CocoCollector, CocoScores
from ..model import Model
from ..pipeline import Segmented, Segmenter
from ..scores.metrics import PairScore, Summary, score_pair, summarize, summarize_by
from ..scores.stats import Interval, bootstrap_f05
from ..segments.shapes import SegmentConfig

Progress = Callable[[int], None]


class Prepared(NamedTuple):
    """Frames with their features, and the feature extraction time per frame."""

    frames: list[Frame]
    features: list[FeatureImages]
    feature_seconds_per_frame: float


def prepare(frames: Sequence[Frame], progress: Progress | None = None) -> Prepared:
    """Compute the features of every frame (timed, excluding file reading)."""
    features, seconds = [], 0.0
    for frame in frames:
        start = time.perf_counter()
        features.append(compute_features(frame))
        seconds += time.perf_counter() - start
        if progress is not None:
            progress(1)
    return Prepared(list(frames), features, seconds / max(len(frames), 1))


class Evaluation(NamedTuple):
    """Scores of a model on labelled frames: precision, recall and F0.5, over all pairs, per object
    and per frame, and the seconds per frame."""

    summary: Summary
    pairs: list[PairScore]
    per_object: dict[str, Summary]
    per_frame: dict[str, Summary]
    seconds_per_frame: float
    feature_seconds_per_frame: float
    results: list[Segmented]  # empty where a run did not keep them (``jaxseg evaluate``)
    coco: CocoScores | None = None  # COCO mask AP of the segments (jaxseg.io.coco)

    def f05_interval(self) -> Interval:
        """The F0.5 over all pairs and its 95 % bootstrap interval over frames
        (``jaxseg.scores.stats``; no interval where fewer than 2 frames)."""
        return bootstrap_f05([self.pairs])

    def to_json(self) -> dict:
        def table(summaries):
            return {name: summary._asdict() for name, summary in summaries.items()}

        return {
            **self.summary._asdict(),
            "bootstrap_f05": self.f05_interval().to_json(),
            "seconds_per_frame": self.seconds_per_frame,
            "feature_seconds_per_frame": self.feature_seconds_per_frame,
            "objects": table(self.per_object),
            "frames": table(self.per_frame),
            "pairs": [pair._asdict() for pair in self.pairs],
            **({"coco": self.coco._asdict()} if self.coco is not None else {}),
        }


def segment_timed(
    segmenter: Segmenter, prepared: Prepared, progress: Progress | None = None
) -> tuple[list[Segmented], float]:
    """Segment all candidates of all frames; returns results and wall seconds per frame, measured
    after compiling every canvas shape the frames need."""
    candidates = [frame.candidates for frame in prepared.frames]
    segmenter.warm_up(prepared.features, candidates)
    start = time.perf_counter()
    results = segmenter.segment(
        prepared.features, candidates, progress=progress, frames=prepared.frames
    )
    seconds = (time.perf_counter() - start) / max(len(prepared.frames), 1)
    return results, seconds


def score_results(frames: Sequence[Frame], results: Sequence[Segmented]) -> list[PairScore]:
    """One pair per labelled, visible, non-shelf object of every frame (an object whose mask is
    empty is not in view: no segment could be right, so it is not a target)."""
    pairs = []
    for frame, result in zip(frames, results, strict=True):
        if frame.masks is None:
            continue
        predicted = result.full_masks()
        for name, truth in frame.masks.items():
            if name != SHELF and truth.any():
                pairs.append(score_pair(frame.name, name, predicted[name], truth))
    return pairs


def evaluate(
    model: Model,
    prepared: Prepared,
    config: SegmentConfig = SegmentConfig(),
    progress: Progress | None = None,
    *,
    segmenter: Segmenter | None = None,
) -> Evaluation:
    """Segment and score labelled frames (with ``segmenter`` if given, e.g. a
    ``jaxseg.variants.forest.ForestSegmenter``; else ``Segmenter(model, config)``), with COCO mask
    AP (the segments' scores need the posteriors: kept while it runs, not in ``results``)."""
    segmenter = segmenter if segmenter is not None else Segmenter(model, config)
    results, seconds = segment_timed(segmenter.with_posteriors(), prepared, progress)
    coco = CocoCollector.for_frames(prepared.frames)
    coco.add(prepared.frames, results)
    results = [result._replace(smoothed=None) for result in results]
    pairs = score_results(prepared.frames, results)
    evaluation = scored(pairs, seconds, prepared.feature_seconds_per_frame, results)
    return evaluation._replace(coco=coco.scores())


def scored(
    pairs: list[PairScore],
    seconds_per_frame: float,
    feature_seconds_per_frame: float,
    results: Sequence[Segmented] = (),
) -> Evaluation:
    """The ``Evaluation`` of scored pairs (``results``: the segments, where kept)."""
    return Evaluation(
        summary=summarize(pairs),
        pairs=pairs,
        per_object=summarize_by(pairs, "target"),
        per_frame=summarize_by(pairs, "frame"),
        seconds_per_frame=seconds_per_frame,
        feature_seconds_per_frame=feature_seconds_per_frame,
        results=list(results),
    )


def check_labelled(dataset: Dataset, indices: Sequence[int]) -> None:
    """Raise DataError, before any segmenting, listing the frames ``indices`` without labels
    (an evaluation scores labelled frames only)."""
    missing = frames_without_labels(dataset, indices)
    if missing:
        listed = ", ".join(missing[:10]) + (", ..." if len(missing) > 10 else "")
        raise DataError(
            f"{counted(len(missing), 'frame')} of the {len(indices)} to score "
            f"{'has' if len(missing) == 1 else 'have'} no labels: {listed}; select labelled "
            "frames only"
        )
