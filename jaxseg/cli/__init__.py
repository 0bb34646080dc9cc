"""The ``jaxseg`` command: parse the arguments, call the library (``jaxseg.runs``), print.

Bad arguments and bad data end with one line on stderr and exit status 2; outputs never replace
a user's files without ``--force``. Importing this package imports no JAX.
"""

from .runtime import main as main
from .runtime import run as run

__all__ = ["main", "run"]
