"""Connecting to a Dask cluster for jaxseg, or starting one on this machine: every worker gets
jaxseg's plugin, and a cluster whose workers run other jaxseg code than the driver is refused."""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import NamedTuple

import dask
from distributed import Client, LocalCluster

from ..checks import counted
from ..errors import JaxsegError
from ..version import __version__
from .plugin import MALLOC_TRIM, JaxsegWorkerPlugin, WorkerFacts, local_worker_environ, worker_facts
from .tasks import worker_code

WAIT_FOR_WORKERS = 60.0  # seconds an existing cluster may take to show its first worker


class ClusterError(JaxsegError):
    """A cluster jaxseg cannot use: no workers, workers that cannot import jaxseg, or workers
    running other jaxseg code than the driver."""


class Cluster(NamedTuple):
    """A client connected to a cluster whose workers are set up for jaxseg, the workers'
    facts by address and the notes worth telling the user (a malloc setting that slows the
    features down, XLA left on many threads)."""

    client: Client
    workers: dict[str, WorkerFacts]
    notes: tuple[str, ...]

    @property
    def threads(self) -> int:
        """The tasks the cluster runs at once."""
        return max(sum(self.client.nthreads().values()), 1)


@contextmanager
def open_cluster(
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    cache: Path | str | None = None,
    wait: float = WAIT_FOR_WORKERS,
) -> Iterator[Cluster]:
    """A ``Cluster``: ``workers`` single-threaded worker processes started on this machine
    (closed at the end), or the cluster whose scheduler is at ``scheduler`` (an address such
    as tcp://host:8786). ``cache``: the folder under which each host keeps its compilation
    cache (None: each worker's default; "off": none). Refuses, before any work, a cluster
    with a worker running other jaxseg code than this process (``ClusterError``)."""
    if (workers is None) == (scheduler is None):
        raise JaxsegError("give either a number of local workers or a scheduler's address")
    with ExitStack() as stack:
        if workers is not None:
            target = stack.enter_context(local_cluster(workers))
        else:
            target = scheduler
        client = stack.enter_context(_connect(target))
        if scheduler is not None:
            _wait_for_workers(client, scheduler, wait)
        facts = set_up_workers(client, None if cache is None else str(cache))
        yield Cluster(client, facts, cluster_notes(facts))


def local_cluster(workers: int) -> LocalCluster:
    """``workers`` worker processes of one thread each on this machine, started with
    ``local_worker_environ`` and without a dashboard."""
    environ = {**dask.config.get("distributed.nanny.pre-spawn-environ"), **local_worker_environ()}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        return LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # a free port: never a clash with another cluster
            silence_logs=logging.ERROR,
        )


def _connect(target) -> Client:
    try:
        return Client(target, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as error:
        raise ClusterError(f"cannot connect to the scheduler at {target}: {error}") from None


def _wait_for_workers(client: Client, address: str, wait: float) -> None:
    try:
        client.wait_for_workers(1, timeout=wait)
    except TimeoutError:
        raise ClusterError(
            f"the scheduler at {address} has no workers (waited {wait:.0f} s): start some with "
            f"dask worker {address} --nthreads 1"
        ) from None


def set_up_workers(client: Client, cache: str | None) -> dict[str, WorkerFacts]:
    """Register jaxseg's plugin on every worker (and every worker that joins later) and check
    them: each must run this process's jaxseg code."""
    try:
        client.register_plugin(JaxsegWorkerPlugin(cache))
    except Exception as error:  # a worker without jaxseg, or one that cannot import it
        raise ClusterError(f"a worker cannot set up jaxseg: {type(error).__name__}: {error}")
    facts = client.run(worker_facts)
    check_same_code(facts, worker_code())
    return facts


def check_same_code(facts: dict[str, WorkerFacts | None], code: str) -> None:
    """Refuse a cluster with a worker whose jaxseg code is not ``code`` (the driver's), naming
    the first such worker.

    >>> facts = WorkerFacts("0.1", "ab" * 32, "node-2", None, True, None)
    >>> try:
    ...     check_same_code({"tcp://10.0.0.2:4000": facts}, "cd" * 32)
    ... except ClusterError as error:
    ...     print(str(error)[:63])
    worker tcp://10.0.0.2:4000 (node-2) runs other jaxseg code than
    """
    for address, fact in sorted(facts.items()):
        if fact is None:
            raise ClusterError(f"worker {address} did not set jaxseg up")
        if fact.code != code:
            raise ClusterError(
                f"worker {address} ({fact.host}) runs other jaxseg code than this driver "
                f"(jaxseg {fact.version}, code {fact.code[:10]}, here jaxseg {__version__}, "
                f"code {code[:10]}): install the same jaxseg on every worker"
            )


def cluster_notes(facts: dict[str, WorkerFacts]) -> tuple[str, ...]:
    """Warnings about workers set up in a way that slows jaxseg down."""
    notes = []
    trimmed = [address for address, fact in facts.items() if fact.malloc_trim is not None]
    if trimmed:
        notes.append(
            f"{counted(len(trimmed), 'worker')} run with {MALLOC_TRIM} set (Dask's nanny sets "
            "it): feature extraction is 2-3x slower there; docs/distributed.md says how to "
            "unset it"
        )
    threaded = [address for address, fact in facts.items() if not fact.one_thread]
    if threaded:
        notes.append(
            f"{counted(len(threaded), 'worker')} imported JAX before jaxseg could set XLA to "
            "one thread per task: their tasks may compete for cores"
        )
    return tuple(notes)
