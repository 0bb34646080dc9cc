"""Segment the frames of a data set a chunk at a time (memory stays flat however many frames),
into an output folder with each frame's record, or scored against the labels."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import NamedTuple

from ..coco import CocoCollector
from ..errors import JaxsegError
from ..frame import Frame
from ..io import Dataset, select_frames
from ..model import Model
from ..overlay import object_colors
from ..pipeline import Segmented, Segmenter
from .data import FrameWarnings
from .evaluation import (
    Evaluation,
    Prepared,
    Progress,
    posteriors_kept,
    prepare,
    score_results,
    scored,
    segment_timed,
)
from .faults import FailedFrame, read_frames
from .records import write_segments
from .variants import with_extra_candidates

SEGMENT_CHUNK = 32  # the most frames read and held in memory at a time


class Timing(NamedTuple):
    """How many frames a run segmented, and its seconds per frame of segmentation (after
    compiling) and of feature extraction."""

    frames: int
    segmentation: float
    features: float


def frames_to_segment(
    dataset: Dataset,
    model: Model,
    frames: str | None = None,
    skip: Callable[[list[str]], set[str]] | None = None,
) -> tuple[list[int], list[int]]:
    """The frames of selection ``frames`` (None: all) to segment, as (indices in the data set,
    places in the selection): less those ``skip`` returns (given the selected frames' names).
    Frames with objects ``model`` does not know are refused before any frame is read."""
    indices = select_frames(dataset, frames)
    names = [dataset.frame_names[index] for index in indices]
    skipped = skip(names) if skip else set()
    positions = [place for place, name in enumerate(names) if name not in skipped]
    model.check_known(
        [dataset.frame_candidates(indices[place]) for place in positions],
        [names[place] for place in positions],
    )
    return [indices[place] for place in positions], positions


def chunk_bounds(count: int, size: int) -> list[tuple[int, int]]:
    """(start, stop) of the chunks of ``count`` frames: 1, 2, 4, ... frames, doubling up to
    ``size``, so that the first frames come out after one frame's work, not a whole chunk's.

    >>> chunk_bounds(12, 4)
    [(0, 1), (1, 3), (3, 7), (7, 11), (11, 12)]
    """
    bounds, start, step = [], 0, 1
    while start < count:
        bounds.append((start, min(start + step, count)))
        start, step = start + step, min(2 * step, max(size, 1))
    return bounds


def segment_chunk(
    segmenter: Segmenter,
    frames: Sequence[Frame],
    *,
    extra_candidates: int = 0,
    seed: int = 0,
    positions: Sequence[int] | None = None,
    progress: Progress | None = None,
) -> tuple[Prepared, list[Segmented], float]:
    """``frames`` prepared (with ``extra_candidates`` of the model's objects drawn by ``seed``
    and ``positions``, their places in the selection), their segments and the seconds per
    frame of segmentation."""
    prepared = with_extra_candidates(
        prepare(frames), segmenter.model.objects, extra_candidates, seed=seed, positions=positions
    )
    results, seconds = segment_timed(segmenter, prepared, progress)
    return prepared, results, seconds


def segment_in_chunks(
    dataset: Dataset,
    indices: Sequence[int],
    segmenter: Segmenter,
    handle: Callable[[Prepared, list[Segmented]], None],
    *,
    positions: Sequence[int] | None = None,
    extra_candidates: int = 0,
    seed: int = 0,
    chunk: int | None = None,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
    failed: list[FailedFrame] | None = None,
) -> Timing:
    """Read, prepare and segment the frames ``indices`` in chunks (``chunk_bounds``: 1, 2, 4,
    ... frames, then ``chunk``, default ``SEGMENT_CHUNK``, at a time) and hand each chunk's
    ``(prepared, results)`` to ``handle``. ``positions``: the
    frames' places in the selection, on which extra candidates are drawn (default 0, 1, ...);
    ``warnings`` collects the frames' warnings; ``failed``: where given, frames that cannot
    be read are added to it and the others go on (``faults.read_frames``)."""
    positions = list(range(len(indices)) if positions is None else positions)
    seconds, feature_seconds, done = 0.0, 0.0, 0
    for start, stop in chunk_bounds(len(indices), chunk or SEGMENT_CHUNK):
        frames, kept = read_frames(dataset, indices[start:stop], positions[start:stop], failed)
        if not frames:
            continue
        if warnings is not None:
            warnings.add(frames)
        prepared, results, per_frame = segment_chunk(
            segmenter,
            frames,
            extra_candidates=extra_candidates,
            seed=seed,
            positions=kept,
            progress=progress,
        )
        handle(prepared, results)
        seconds += per_frame * len(frames)
        feature_seconds += prepared.feature_seconds_per_frame * len(frames)
        done += len(frames)
    count = max(done, 1)
    return Timing(done, seconds / count, feature_seconds / count)


def segment_into(
    output: Path,
    frames: Sequence[Frame],
    segmenter: Segmenter,
    *,
    settings: dict | None = None,
    extra_candidates: int = 0,
    seed: int = 0,
    positions: Sequence[int] | None = None,
    progress: Progress | None = None,
) -> list[str]:
    """Segment ``frames`` (one, or a chunk) and write each one's masks, overlay and, where
    given, its ``settings`` record into ``output/<frame>/`` (``write_segments``; ``output``
    exists). Returns the names of the frames written."""
    prepared, results, _ = segment_chunk(
        segmenter,
        frames,
        extra_candidates=extra_candidates,
        seed=seed,
        positions=positions,
        progress=progress,
    )
    written, colors = [], object_colors(segmenter.model.objects)
    for frame, result in zip(prepared.frames, results, strict=True):
        write_segments(Path(output), [frame], [result], settings, colors=colors)
        written.append(frame.name)
    return written


def evaluate_in_chunks(
    dataset: Dataset,
    indices: Sequence[int],
    segmenter: Segmenter,
    *,
    also: Callable[[Prepared, list[Segmented]], None] | None = None,
    **options,
) -> tuple[Evaluation, list[str]]:
    """Segment and score the frames ``indices`` as ``segment_in_chunks`` does (``options``:
    its keyword arguments; ``also``: called with each chunk too, e.g. a report's
    ``FrameViews.add``); returns the evaluation (without the segments, with COCO mask AP) and
    the names of the frames without labels, not scored. Refuses frames that have no labelled
    objects at all."""
    pairs, unlabelled = [], []
    coco = CocoCollector.for_dataset(dataset, segmenter.model.objects)

    def score(prepared: Prepared, results: list[Segmented]) -> None:
        pairs.extend(score_results(prepared.frames, results))
        unlabelled.extend(frame.name for frame in prepared.frames if frame.masks is None)
        coco.add(prepared.frames, results)
        if also is not None:
            also(prepared, results)

    with posteriors_kept(segmenter):
        timing = segment_in_chunks(dataset, indices, segmenter, score, **options)
    if not pairs:
        raise JaxsegError("the selected frames have no labelled objects to score")
    evaluation = scored(pairs, timing.segmentation, timing.features)
    return evaluation._replace(coco=coco.scores()), unlabelled
