"""How the ``jaxseg`` command runs: stop signals installed first, the arguments parsed before
anything heavy is imported, one line for an error or an interrupt, compiled programs cached
between runs. The commands (``commands.COMMANDS``) sit above it; what they share with it, the
progress bars and warnings, below it (``progress.py``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

from ..console import (
    compilation_cache_dir,
    deferred_stop,
    exit_with,
    handle_stop_signals,
    reported,
    use_compilation_cache,
)
from .progress import progress_bar as progress_bar  # the commands' helpers, where they were
from .progress import warn as warn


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
        from .destination import writing

        typed = sys.argv[1:] if argv is None else argv
        with writing(args, typed):  # its destinations locked, its summary line at the end
            COMMANDS[args.verb](args)

    return reported("jaxseg", command)


def run() -> None:
    """The ``jaxseg`` command: exits with ``main``'s status. SIGINT and SIGTERM stop it as
    Ctrl-C does (its clean-ups run: a failed ``segment`` leaves no empty folder), and then the
    process ends at once (``jaxseg.console.exit_with``)."""
    handle_stop_signals()
    exit_with(main(cache=compilation_cache_dir(os.environ)))
