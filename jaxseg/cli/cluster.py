"""``segment`` and ``evaluate`` on a Dask cluster (``--workers N``, ``--scheduler ADDRESS``):
the commands hand their run's plan to the cluster instead of running it here. Dask is imported
only here, and only when one of the two options is given."""

from __future__ import annotations

import argparse
import os

from ..errors import JaxsegError
from .progress import warn


def on_cluster(args) -> bool:
    """Whether the command runs on a Dask cluster."""
    return args.workers is not None or args.scheduler is not None


def check_local_only(args, option: str) -> None:
    """Refuse ``--OPTION`` on a cluster: what it writes is made from every frame's result on
    one machine (the COCO results, the report)."""
    if on_cluster(args) and getattr(args, option, None):
        raise JaxsegError(
            f"--{option} runs locally only: drop --workers / --scheduler or --{option}"
        )


def with_absolute_paths(args) -> argparse.Namespace:
    """``args`` with the data set and bin models as absolute paths: workers of a cluster read
    them where they are, whatever their working folder (the records are the same: they hold
    the resolved paths anyway)."""
    from pathlib import Path

    from ..io import resolve_data_path

    found = {"data": str(resolve_data_path(args.data).resolve())}
    if args.shelf_models:
        found["shelf_models"] = str(Path(args.shelf_models).resolve())
    return argparse.Namespace(**{**vars(args), **found})


def distributed():
    """``jaxseg.distributed``, or one line saying how to install Dask."""
    try:
        from .. import distributed
    except ImportError as error:  # a broken install of Dask itself
        raise JaxsegError(
            f"cannot import Dask ({error}): pip install 'jaxseg[distributed]'"
        ) from None
    return distributed


def run_on_cluster(args, verb: str, plan, **options):
    """``jaxseg.distributed``'s ``segment_on_cluster`` (``verb`` "segment") or
    ``evaluate_on_cluster`` ("evaluate") of ``plan`` on the cluster ``args`` name (opened
    only where the plan has frames); ``options``: its keyword arguments."""
    from ..console import compilation_cache_dir

    engine = distributed()
    run = engine.segment_on_cluster if verb == "segment" else engine.evaluate_on_cluster
    if not plan.indices:  # a resumed run with every frame done
        return run(None, plan, **options)
    cache = None  # an existing cluster's workers: each its own default
    if args.workers is not None:  # this machine's workers: this machine's cache
        cache = compilation_cache_dir(os.environ) or "off"
    with engine.open_cluster(
        workers=args.workers, scheduler=args.scheduler, cache=cache
    ) as cluster:
        for note in cluster.notes:
            warn(note)
        return run(cluster, plan, **options)
