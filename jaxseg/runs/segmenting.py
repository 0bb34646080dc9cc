"""The consumers of ``segmented(plan)``: the local writer (each frame's files into the plan's
output folder, one frame at a time, so the frames done are on disk if a run stops) and the
scorer (pairs, COCO mask AP), both a chunk of frames in memory at most."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from ..errors import JaxsegError
from ..frame import Frame
from ..io import Dataset
from ..io.coco import CocoCollector
from ..pipeline import Segmented, Segmenter
from ..viz.overlay import object_colors
from .data import FrameWarnings
from .evaluation import Evaluation, Prepared, Progress, score_results, scored
from .faults import FailedFrame
from .plan import Clock, RunPlan, segmented
from .plan import chunk_bounds as chunk_bounds  # where it was
from .records import FileOptions, frame_files, write_frame


def written_frames(
    plan: RunPlan,
    *,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
    clock: Clock | None = None,
    failed: list[FailedFrame] | None = None,
) -> Iterator[tuple[Frame, Segmented]]:
    """``segmented(plan)``, each frame's files (``frame_files`` with ``plan.files``) written
    into ``plan.output/<frame>/`` before it is yielded. A plan whose files hold posteriors is
    segmented by a segmenter that keeps them."""
    if plan.output is None:
        raise JaxsegError("a run that writes needs an output folder")
    if plan.files.posteriors:
        plan = dataclasses.replace(plan, segmenter=plan.segmenter.with_posteriors())
    run = segmented(plan, progress=progress, warnings=warnings, clock=clock, failed=failed)
    for frame, result in run:
        write_frame(plan.output, frame.name, frame_files(frame, result, plan.files))
        yield frame, result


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
    """Segment ``frames`` (one, or a chunk, already read) and write each one's masks, overlay
    and, where given, its ``settings`` record into ``output/<frame>/`` (``output`` exists).
    Returns the names of the frames written."""
    from .plan import segment_frames

    made, results, _, _ = segment_frames(
        segmenter,
        frames,
        list(range(len(frames))) if positions is None else positions,
        extra_candidates=extra_candidates,
        seed=seed,
        progress=progress,
    )
    options = FileOptions(settings, object_colors(segmenter.model.objects))
    for frame, result in zip(made, results, strict=True):
        write_frame(Path(output), frame.name, frame_files(frame, result, options))
    return [frame.name for frame in made]


def evaluate_plan(
    plan: RunPlan,
    *,
    also: Callable[[Prepared, list[Segmented]], None] | None = None,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
) -> tuple[Evaluation, list[str]]:
    """Segment and score the frames of ``plan``; ``also(prepared, results)`` is called with
    each frame too (e.g. a report's ``FrameViews.add``). Returns the evaluation (without the
    segments, with COCO mask AP) and the names of the frames without labels, not scored.
    Refuses frames that have no labelled objects at all."""
    plan = dataclasses.replace(plan, segmenter=plan.segmenter.with_posteriors())  # COCO scores
    pairs, unlabelled, clock = [], [], Clock()
    coco = CocoCollector.for_dataset(plan.dataset, plan.segmenter.model.objects)
    for frame, result in segmented(plan, progress=progress, warnings=warnings, clock=clock):
        pairs.extend(score_results([frame], [result]))
        if frame.masks is None:
            unlabelled.append(frame.name)
        coco.add([frame], [result])
        if also is not None:
            also(Prepared([frame], [result.features], 0.0), [result])
    if not pairs:
        raise JaxsegError("the selected frames have no labelled objects to score")
    timing = clock.timing()
    evaluation = scored(pairs, timing.segmentation, timing.features)
    return evaluation._replace(coco=coco.scores()), unlabelled


def evaluate_in_chunks(
    dataset: Dataset,
    indices: Sequence[int],
    segmenter: Segmenter,
    *,
    also: Callable[[Prepared, list[Segmented]], None] | None = None,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
    **options,
) -> tuple[Evaluation, list[str]]:
    """``evaluate_plan`` of the frames ``indices`` (``options``: ``RunPlan``'s other fields,
    as positions, extra_candidates, seed, chunk)."""
    plan = RunPlan(dataset, tuple(indices), segmenter, **_plan_fields(options))
    return evaluate_plan(plan, also=also, progress=progress, warnings=warnings)


def _plan_fields(options: dict) -> dict:
    """``RunPlan`` fields from keyword arguments (None: the field's default)."""
    fields = {key: value for key, value in options.items() if value is not None}
    if "positions" in fields:
        fields["positions"] = tuple(fields["positions"])
    return fields
