"""What every command prints besides its results: progress bars on stderr, whose steps stop a
command after a stop signal, and warning lines. Below the commands and ``runtime`` alike."""

from __future__ import annotations

import sys
from contextlib import contextmanager

from ..console import check_stop, printable


@contextmanager
def progress_bar(total: int, description: str, quiet: bool, unit: str = "frame"):
    """A bar on stderr and its step function; a step after a stop signal stops the command
    (``jaxseg.console.stop_on_signal``)."""
    from tqdm import tqdm

    with tqdm(
        total=total, desc=description, unit=unit, disable=quiet, file=sys.stderr, leave=False
    ) as bar:

        def step(count: int = 1) -> None:
            check_stop()
            bar.update(count)

        yield step


def warn(text: str) -> None:
    """A warning line on stderr."""
    print(f"jaxseg: warning: {printable(text)}", file=sys.stderr)
