"""How the ``jaxseg`` command runs: stop signals installed first, the arguments parsed before
anything heavy is imported, one line for an error or an interrupt, progress bars on stderr,
compiled programs cached between runs."""

from __future__ import annotations

import os
import sys
from contextlib import contextmanager
from pathlib import Path

from ..console import (
    check_stop,
    compilation_cache_dir,
    deferred_stop,
    exit_with,
    handle_stop_signals,
    printable,
    reported,
    use_compilation_cache,
)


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


def main(argv: list[str] | None = None, *, cache: Path | None = None) -> int:
    """Parse ``argv`` (help and bad arguments exit at once, as argparse does), then run the
    command, compiled programs cached in ``cache`` where given; returns the exit status."""

    def command() -> None:
        from .parser import build_parser

        args = build_parser().parse_args(argv)
        with deferred_stop():  # every command needs JAX
            import jax  # noqa: F401

            use_compilation_cache(cache)
        from .commands import COMMANDS

        COMMANDS[args.verb](args)

    return reported("jaxseg", command)


def run() -> None:
    """The ``jaxseg`` command: exits with ``main``'s status. SIGINT and SIGTERM stop it as
    Ctrl-C does (its clean-ups run: a failed ``segment`` leaves no empty folder), and then the
    process ends at once (``jaxseg.console.exit_with``)."""
    handle_stop_signals()
    exit_with(main(cache=compilation_cache_dir(os.environ)))
