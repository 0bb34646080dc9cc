"""What every command prints besides its results: progress bars on stderr, whose steps stop a
command after a stop signal, and warning lines. Below the commands and ``runtime`` alike."""

from __future__ import annotations

import sys
from contextlib import contextmanager

from ..console import check_stop, printable


@contextmanager
def progress_bar(total: int, description: str, quiet: bool, unit: str = "frame"):
    """A bar on stderr and its step function; a step after a stop signal stops the command
    (``jaxseg.console.stop_on_signal``). Only on a terminal (``disable=None``): in a log or a
    pipe a bar's carriage returns would leave its remains on the next line, an error's."""
    from tqdm import tqdm

    with tqdm(
        total=total,
        desc=description,
        unit=unit,
        disable=True if quiet else None,
        file=sys.stderr,
        leave=False,
    ) as bar:

        def step(count: int = 1) -> None:
            check_stop()
            bar.update(count)

        yield step


def warn(text: str) -> None:
    """A warning line on stderr."""
    print(f"jaxseg: warning: {printable(text)}", file=sys.stderr)
