"""What a Dask worker runs for one frame: read it from the data set that travels with the task,
segment it with the segmenter the worker holds, and hand back its output files (or its scores)
for the driver to write. Runs on the workers; imports no Dask."""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Any, NamedTuple

from ..errors import JaxsegError
from ..frame import frame_warnings
from ..io import Dataset
from ..io.coco import CocoCollector
from ..pipeline import Segmenter
from ..runs.evaluation import score_results
from ..runs.plan import segment_frames
from ..runs.records import FileOptions, code_sha256, frame_files

COUNT_ENV = "JAXSEG_COUNT_FRAMES"  # tests only: a folder where each finished task notes its frame
_CODE: list[str] = []  # this process's jaxseg code hash, computed once


class FrameJob(NamedTuple):
    """One frame's task: the opened data set (its shelf fitted: it pickles to a few KB), the
    frame's index in it and its place in the selection (extra candidates are drawn by it), the
    options that change its masks, and the files to make (``jaxseg.runs.FileOptions``; None:
    score the frame instead)."""

    dataset: Dataset
    index: int
    position: int
    extra_candidates: int
    seed: int
    files: FileOptions | None
    code: str  # the driver's jaxseg code hash: a worker running other code refuses the task


class FrameDone(NamedTuple):
    """A frame's outcome: its name, place, output files (name -> bytes, the record among them)
    or score pairs, its warnings, seconds of segmentation and features, and the error that
    failed it (None: it was segmented)."""

    name: str
    position: int
    files: dict[str, bytes]
    pairs: list
    labelled: bool
    warnings: tuple[str, ...]
    seconds: float
    feature_seconds: float
    error: str | None = None
    coco: Any = None  # scoring: the frame's COCO truth and segments (a CocoCollector)


class CodeMismatch(JaxsegError):
    """A worker runs other jaxseg code than the driver."""


def worker_code() -> str:
    """This process's ``code_sha256``, computed once."""
    if not _CODE:
        _CODE.append(code_sha256())
    return _CODE[0]


def run_frame(job: FrameJob, segmenter: Segmenter) -> FrameDone:
    """Segment the frame of ``job`` (the worker's ``segmenter`` is compiled once, for its first
    frame of each canvas shape). Bad data fails this frame only: the outcome names the error."""
    if worker_code() != job.code:
        from distributed import get_worker  # only ever run by a Dask worker

        raise CodeMismatch(
            f"worker {get_worker().address} runs other jaxseg code than the driver (code "
            f"{worker_code()[:10]}, the driver's {job.code[:10]}): install the same jaxseg on "
            "every worker"
        )
    name = job.dataset.frame_names[job.index]
    try:
        done = _segmented(job, segmenter)
    except JaxsegError as error:
        return FrameDone(name, job.position, {}, [], False, (), 0.0, 0.0, str(error))
    _count(done.name)
    return done


def _segmented(job: FrameJob, segmenter: Segmenter) -> FrameDone:
    frame = job.dataset[job.index]
    made, results, seconds, feature_seconds = segment_frames(
        segmenter,
        [frame],
        [job.position],
        extra_candidates=job.extra_candidates,
        seed=job.seed,
    )
    files, pairs, coco = {}, [], None
    if job.files is not None:  # the files a local run writes, made by the same function
        files = frame_files(made[0], results[0], job.files)
    else:  # scoring
        pairs = score_results(made, results)
        coco = CocoCollector([], {made[0].name: job.index + 1})  # the driver's merge names
        coco.add(made, results)  # the categories; the id is image_ids' (its place)
    return FrameDone(
        name=made[0].name,
        position=job.position,
        files=files,
        pairs=pairs,
        labelled=made[0].masks is not None,
        warnings=frame_warnings(frame),
        seconds=seconds,
        feature_seconds=feature_seconds,
        coco=coco,
    )


def _count(name: str) -> None:
    """Tests only: where ``COUNT_ENV`` names a folder, note one finished execution of frame
    ``name`` there (one file per execution: the tests count them)."""
    folder = os.environ.get(COUNT_ENV)
    if folder:
        marker = Path(folder) / f"{name}.{os.getpid()}.{time.monotonic_ns()}"
        marker.write_bytes(b"")


def segmenter_on_worker(segmenter: Any) -> Any:
    """The task that puts the driver's segmenter on a worker (held there for every frame; if
    every worker holding it is lost, Dask runs this again)."""
    return segmenter
