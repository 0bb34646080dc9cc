"""How a Dask worker is set up for jaxseg: one thread per task (XLA and OpenCV), a compilation
cache per host, and the facts the driver checks before it sends work (the worker's jaxseg code,
its malloc setting). Local clusters also get the environment their worker processes start with."""

from __future__ import annotations

import os
import socket
import sys
from pathlib import Path
from typing import NamedTuple

from distributed import WorkerPlugin

from ..console import compilation_cache_dir, use_compilation_cache
from ..version import __version__
from .tasks import worker_code

ONE_THREAD_XLA = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
MALLOC_TRIM = "MALLOC_TRIM_THRESHOLD_"  # Dask's nanny sets it: feature extraction 2-3x slower
PLUGIN_NAME = "jaxseg"


def local_worker_environ() -> dict[str, str | None]:
    """The environment a local cluster's worker processes start with (dask's config
    ``distributed.nanny.pre-spawn-environ``: None unsets a variable): XLA and the numeric
    libraries on one thread each, and no ``MALLOC_TRIM_THRESHOLD_``.

    >>> local_worker_environ()["MALLOC_TRIM_THRESHOLD_"] is None
    True
    """
    return {
        MALLOC_TRIM: None,
        "XLA_FLAGS": _one_thread_flags(os.environ.get("XLA_FLAGS", "")),
        "OMP_NUM_THREADS": "1",
        "MKL_NUM_THREADS": "1",
        "OPENBLAS_NUM_THREADS": "1",
    }


def _one_thread_flags(flags: str) -> str:
    """``flags`` with the one-thread XLA flags added (those already there stay first).

    >>> _one_thread_flags("--xla_dump_to=/x")
    '--xla_dump_to=/x --xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1'
    """
    return f"{flags} {ONE_THREAD_XLA}".strip()


def host_cache_dir(root: Path | None, host: str) -> Path | None:
    """The compilation cache of one host under ``root`` (None: no cache). Compiled programs
    are kept per host: another machine's CPU may lack the features they were compiled for.

    >>> host_cache_dir(Path("/c"), "node-1").as_posix()
    '/c/hosts/node-1'
    """
    return None if root is None else Path(root) / "hosts" / host


class WorkerFacts(NamedTuple):
    """What the driver checks of a worker before it sends frames."""

    version: str
    code: str
    host: str
    malloc_trim: str | None  # the worker's MALLOC_TRIM_THRESHOLD_ (None: unset)
    one_thread: bool  # whether XLA was set to one thread before JAX was imported
    cache: str | None  # the compilation cache folder it uses


class JaxsegWorkerPlugin(WorkerPlugin):
    """Set a worker up for jaxseg's frames (``cache``: the folder holding the hosts' caches;
    None: the worker's own default, ``jaxseg.console.compilation_cache_dir``; "off": none)."""

    name = PLUGIN_NAME

    def __init__(self, cache: str | None = None):
        self.cache = cache

    def setup(self, worker) -> None:
        worker.jaxseg_facts = prepare_process(self.cache)


def prepare_process(cache: str | None) -> WorkerFacts:
    """Set this process up for jaxseg's tasks and say how it is set up: XLA on one thread
    (only possible before JAX is imported), OpenCV on one thread, the host's compilation
    cache."""
    one_thread = "jax" not in sys.modules or ONE_THREAD_XLA in os.environ.get("XLA_FLAGS", "")
    if "jax" not in sys.modules:
        os.environ["XLA_FLAGS"] = _one_thread_flags(os.environ.get("XLA_FLAGS", ""))
    import cv2

    cv2.setNumThreads(1)
    host = socket.gethostname()
    root = compilation_cache_dir(os.environ) if cache is None else _chosen(cache)
    folder = host_cache_dir(root, host)
    use_compilation_cache(folder)
    return WorkerFacts(
        version=__version__,
        code=worker_code(),
        host=host,
        malloc_trim=os.environ.get(MALLOC_TRIM),
        one_thread=one_thread,
        cache=None if folder is None else str(folder),
    )


def _chosen(cache: str) -> Path | None:
    return None if cache == "off" else Path(cache)


def worker_facts(dask_worker) -> WorkerFacts | None:
    """``Client.run``'s function: the facts the plugin noted on this worker (None: it has no
    jaxseg plugin yet)."""
    return getattr(dask_worker, "jaxseg_facts", None)
