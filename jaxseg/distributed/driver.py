"""The driver of a run on a Dask cluster: a run's plan (``jaxseg.runs.RunPlan``) goes out as
one task per frame, a bounded number at a time; each frame's files (``jaxseg.runs.frame_files``,
made on the worker) come back and are written here (``jaxseg.runs.write_frame``, the record
last), and its task is released at once (a worker lost later then costs no finished frame).
The folders and records are those of a local run, so either kind of run resumes the other."""

from __future__ import annotations

import uuid
from collections.abc import Callable, Iterable, Sequence

from distributed import Future, as_completed

from ..checks import counted
from ..console import deferred_stop
from ..errors import JaxsegError
from ..io.coco import CocoCollector
from ..pipeline import Segmenter
from ..runs.data import FrameWarnings
from ..runs.evaluation import Evaluation, Progress, scored
from ..runs.plan import RunPlan, Timing
from ..runs.records import FileOptions, write_frame
from .cluster import Cluster, ClusterError
from .tasks import CodeMismatch, FrameDone, FrameJob, run_frame, segmenter_on_worker, worker_code

SHOWN_FAILURES = 5  # failed frames named in the error line


class FramesFailed(JaxsegError):
    """Some frames could not be segmented (their data is bad); the others were."""

    def __init__(self, failed: Sequence[tuple[str, str]], total: int):
        self.failed = list(failed)
        shown = "; ".join(f"{name}: {error}" for name, error in self.failed[:SHOWN_FAILURES])
        more = ", ..." if len(self.failed) > SHOWN_FAILURES else ""
        super().__init__(
            f"{counted(len(self.failed), 'frame')} of {total} failed ({shown}{more}); the "
            "others are done"
        )


def segment_on_cluster(
    cluster: Cluster | None,
    plan: RunPlan,
    *,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
    written: Callable[[str], None] | None = None,
    in_flight: int | None = None,
) -> Timing:
    """Segment the frames of ``plan`` on ``cluster`` into ``plan.output`` (which exists): each
    worker makes a frame's files as a local run does (``jaxseg.runs.frame_files`` with
    ``plan.files``) and this process writes them (``jaxseg.runs.write_frame``), calling
    ``written(name)`` per frame. Frames whose data is bad fail alone: the others are written,
    then ``FramesFailed`` names them. (``cluster`` may be None for a plan without frames.)"""
    if plan.output is None:
        raise JaxsegError("a run that writes needs an output folder")
    segmenter = plan.segmenter.with_posteriors() if plan.files.posteriors else plan.segmenter

    def write(done: FrameDone) -> None:
        write_frame(plan.output, done.name, done.files)
        if written is not None:
            written(done.name)

    ran = run_frames(cluster, _jobs(plan, plan.files), segmenter, write, progress, in_flight)
    return _timing(_finished(ran, warnings))


def evaluate_on_cluster(
    cluster: Cluster | None,
    plan: RunPlan,
    *,
    progress: Progress | None = None,
    warnings: FrameWarnings | None = None,
    in_flight: int | None = None,
) -> tuple[Evaluation, list[str]]:
    """``jaxseg.runs.evaluate_plan`` on ``cluster``: the same evaluation (the pairs in the
    selection's order) and the frames without labels."""
    segmenter = plan.segmenter.with_posteriors()  # for the segments' COCO scores
    ran = run_frames(cluster, _jobs(plan, None), segmenter, lambda _: None, progress, in_flight)
    done = _finished(ran, warnings)
    pairs = [pair for frame in done for pair in frame.pairs]
    if not pairs:
        raise JaxsegError("the selected frames have no labelled objects to score")
    timing = _timing(done)
    unlabelled = [frame.name for frame in done if not frame.labelled]
    coco = CocoCollector.for_dataset(plan.dataset, segmenter.model.objects)
    for frame in done:  # in the selection's order, as a local run adds them
        coco.merge(frame.coco)
    evaluation = scored(pairs, timing.segmentation, timing.features)
    return evaluation._replace(coco=coco.scores()), unlabelled


def _jobs(plan: RunPlan, files: FileOptions | None) -> list[FrameJob]:
    """One job per frame of ``plan`` (``files``: what to make of it; None: score it), each
    carrying the data set with its shelf fitted here, once (a scene's box fit and ICP are not
    repeated per frame)."""
    code = worker_code()
    if plan.indices:
        getattr(plan.dataset, "shelf_report", None)  # runs a scene's shelf stage now
    return [
        FrameJob(plan.dataset, index, position, plan.extra_candidates, plan.seed, files, code)
        for index, position in zip(plan.indices, plan.positions, strict=True)
    ]


def run_frames(
    cluster: Cluster,
    jobs: Iterable[FrameJob],
    segmenter: Segmenter,
    handle: Callable[[FrameDone], None],
    progress: Progress | None = None,
    in_flight: int | None = None,
) -> tuple[list[FrameDone], list[tuple[str, str]], int]:
    """Run ``jobs`` on the cluster, at most ``in_flight`` at once (default: two per worker
    thread), ``handle`` each frame done as it comes, then release its task. Returns the frames
    done in the selection's order, the (name, error) of those that failed, and the number of
    frames. An interrupt (or any error here) cancels the cluster's remaining work."""
    jobs = list(jobs)
    if not jobs:
        return [], [], 0
    client = cluster.client
    limit = in_flight or 2 * cluster.threads
    run = uuid.uuid4().hex[:8]
    held = client.submit(segmenter_on_worker, segmenter, key=f"jaxseg-segmenter-{run}", pure=False)
    queue, pending = iter(jobs), as_completed(loop=client.loop)
    names: dict[str, str] = {}
    done, failed = [], []

    def submit() -> None:
        job = next(queue, None)
        if job is not None:
            name = job.dataset.frame_names[job.index]
            key = f"jaxseg-frame-{run}-{job.position}"
            names[key] = name
            pending.add(client.submit(run_frame, job, held, key=key, pure=False))

    try:
        for _ in range(min(limit, len(jobs))):
            submit()
        for future in pending:
            outcome = _outcome(future, names[future.key])
            if outcome.error is None:
                with deferred_stop():  # a frame's files are written whole
                    handle(outcome)
                done.append(outcome)
            else:
                failed.append((outcome.name, outcome.error))
            future.release()
            del future
            if progress is not None:
                progress(1)
            submit()
    except BaseException:
        client.cancel([*pending.futures, held], force=True)
        raise
    finally:
        held.release()
    return sorted(done, key=lambda outcome: outcome.position), sorted(failed), len(jobs)


def _finished(ran, warnings: FrameWarnings | None) -> list[FrameDone]:
    """The frames done (their warnings added to ``warnings``), or ``FramesFailed``."""
    done, failed, total = ran
    _add_warnings(warnings, done)
    if failed:
        raise FramesFailed(failed, total)
    return done


def _outcome(future: Future, name: str) -> FrameDone:
    """The frame ``future`` computed; an error of the task (but a worker running other code)
    is the frame's failure."""
    try:
        return future.result()
    except CodeMismatch as error:  # a worker that joined after the cluster was checked
        raise ClusterError(str(error)) from None
    except Exception as error:  # a worker crashing on this frame again and again, a bug
        return FrameDone(name, -1, {}, [], False, (), 0.0, 0.0, f"{type(error).__name__}: {error}")


def _add_warnings(warnings: FrameWarnings | None, done: Sequence[FrameDone]) -> None:
    """The frames' warnings, in the selection's order, as a local run collects them."""
    if warnings is None:
        return
    warnings.frames += len(done)
    for frame in done:
        for warning in frame.warnings:
            warnings.lacking[warning].append(frame.name)


def _timing(done: Sequence[FrameDone]) -> Timing:
    count = max(len(done), 1)
    return Timing(
        len(done),
        sum(frame.seconds for frame in done) / count,
        sum(frame.feature_seconds for frame in done) / count,
    )
