"""A run's plan (what to segment, with which segmenter and options, into where) and the one
path every run takes: ``segmented(plan)`` reads, prepares and segments its frames a chunk at a
time and yields each (frame, result) in order; writers, scorers and cluster workers consume it."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Collection, Iterator, Sequence
from pathlib import Path
from typing import NamedTuple

from ..frame import Frame
from ..io import Dataset, select_frames
from ..model import Model
from ..pipeline import Segmented, Segmenter
from .data import FrameWarnings
from .evaluation import Progress, prepare
from .faults import FailedFrame, read_frames
from .records import FileOptions
from .variants import with_extra_candidates

SEGMENT_CHUNK = 32  # the most frames read and held in memory at a time


@dataclasses.dataclass(frozen=True)
class RunPlan:
    """What a run segments: the frames ``indices`` of ``dataset`` (``positions``: their places
    in the selection, on which ``extra_candidates`` are drawn with ``seed``; default 0, 1,
    ...), with ``segmenter``, ``chunk`` frames at a time at most (None: ``SEGMENT_CHUNK``);
    and, for a run that writes, into ``output`` with the files ``files`` says."""

    dataset: Dataset
    indices: tuple[int, ...]
    segmenter: Segmenter
    positions: tuple[int, ...] = ()
    extra_candidates: int = 0
    seed: int = 0
    chunk: int | None = None  # None: SEGMENT_CHUNK
    output: Path | None = None
    files: FileOptions = FileOptions()

    def __post_init__(self):
        indices = tuple(int(index) for index in self.indices)
        positions = tuple(self.positions) or tuple(range(len(indices)))
        if len(positions) != len(indices):
            raise ValueError(f"{len(indices)} frames but {len(positions)} positions")
        object.__setattr__(self, "indices", indices)
        object.__setattr__(self, "positions", positions)

    @property
    def names(self) -> list[str]:
        """The names of the frames to segment, in order."""
        return [self.dataset.frame_names[index] for index in self.indices]


def frames_to_segment(
    dataset: Dataset,
    model: Model,
    frames: str | None = None,
    skip: Collection[str] = (),
) -> tuple[list[int], list[int]]:
    """The frames of selection ``frames`` (None: all) to segment, as (indices in the data set,
    places in the selection), less those named in ``skip``. Frames with objects ``model`` does
    not know are refused before any frame is read."""
    indices = select_frames(dataset, frames)
    names = [dataset.frame_names[index] for index in indices]
    positions = [place for place, name in enumerate(names) if name not in skip]
    model.check_known(
        [dataset.frame_candidates(indices[place]) for place in positions],
        [names[place] for place in positions],
    )
    return [indices[place] for place in positions], positions


class Timing(NamedTuple):
    """How many frames a run segmented, and its seconds per frame of segmentation (after
    compiling) and of feature extraction."""

    frames: int
    segmentation: float
    features: float


class Clock:
    """The frames a run segmented and their seconds of segmentation and of features, added
    chunk by chunk; ``timing()`` gives them per frame."""

    def __init__(self):
        self.frames, self.seconds, self.feature_seconds = 0, 0.0, 0.0

    def add(self, frames: int, seconds: float, feature_seconds: float) -> None:
        self.frames += frames
        self.seconds += seconds
        self.feature_seconds += feature_seconds

    def timing(self) -> Timing:
        count = max(self.frames, 1)
        return Timing(self.frames, self.seconds / count, self.feature_seconds / count)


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


def segment_frames(
    segmenter: Segmenter,
    frames: Sequence[Frame],
    positions: Sequence[int],
    *,
    extra_candidates: int = 0,
    seed: int = 0,
    progress: Progress | None = None,
) -> tuple[list[Frame], list[Segmented], float, float]:
    """``frames`` prepared (with ``extra_candidates`` of the model's objects drawn by ``seed``
    and ``positions``) and segmented: the frames as segmented, their results, and the seconds
    of segmentation (after compiling) and of features, over all of them."""
    prepared = with_extra_candidates(
        prepare(frames), segmenter.model.objects, extra_candidates, seed=seed, positions=positions
    )
    candidates = [frame.candidates for frame in prepared.frames]
    segmenter.warm_up(prepared.features, candidates)
    start = time.perf_counter()
    results = segmenter.segment(
        prepared.features, candidates, progress=progress, frames=prepared.frames
    )
    seconds = time.perf_counter() - start
    features = prepared.feature_seconds_per_frame * len(frames)
    return prepared.frames, results, seconds, features


def segmented(
    plan: RunPlan,
    *,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
    clock: Clock | None = None,
    failed: list[FailedFrame] | None = None,
) -> Iterator[tuple[Frame, Segmented]]:
    """Each frame of ``plan`` with its result, in order: read, prepared and segmented in chunks
    (``chunk_bounds``: 1, 2, 4, ... frames, then ``plan.chunk`` at a time), so memory stays flat
    however many frames. ``warnings`` collects the frames' warnings, ``clock`` the timing;
    with a ``failed`` list, a frame that cannot be read is added to it and the others go on."""
    for start, stop in chunk_bounds(len(plan.indices), plan.chunk or SEGMENT_CHUNK):
        indices, positions = plan.indices[start:stop], plan.positions[start:stop]
        frames, positions = read_frames(plan.dataset, indices, positions, failed)
        if not frames:
            continue
        if warnings is not None:
            warnings.add(frames)
        made, results, seconds, features = segment_frames(
            plan.segmenter,
            frames,
            positions,
            extra_candidates=plan.extra_candidates,
            seed=plan.seed,
            progress=progress,
        )
        if clock is not None:
            clock.add(len(frames), seconds, features)
        yield from zip(made, results, strict=True)
