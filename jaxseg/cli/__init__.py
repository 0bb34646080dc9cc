"""The ``jaxseg`` command: parse the arguments, call the library (``jaxseg.runs``), print.

Bad arguments and bad data end with one line on stderr and exit status 2; outputs never replace
a user's files without ``--force``. Importing this package imports no JAX.
"""

from .runtime import main as main
from .runtime import run as run

__all__ = ["build_parser", "main", "run"]

_MOVED = {  # imported on first use (the parser after the stop signals' handlers); and names
    # tests import from the old single-module CLI -> where they live now
    "build_parser": "jaxseg.cli.parser",
    "print_objects": "jaxseg.cli.commands",
    "variant_segmenter": "jaxseg.cli.variants",
    "with_extra_candidates": "jaxseg.cli.variants",
    "recorded_data": "jaxseg.runs",
}


def __getattr__(name: str):
    if name not in _MOVED:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(_MOVED[name]), name)
