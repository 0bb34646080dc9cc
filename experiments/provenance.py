"""Where a result came from: the commit and the header line every result table starts with (the
command, its seconds, the commit). Imports nothing of jaxseg's, so scripts that drive another
checkout can use it."""

from __future__ import annotations

import shlex
import subprocess
import sys
import time
from pathlib import Path


def commit() -> str:
    """``git describe --always --dirty`` of this checkout, or "unknown"."""
    try:
        result = subprocess.run(
            ["git", "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            cwd=Path(__file__).parent,
            check=True,
        )
        return result.stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def command() -> str:
    """The command line that ran this script, as ``python experiments/NAME ARGS``."""
    return " ".join(["python", f"experiments/{Path(sys.argv[0]).name}", shlex.join(sys.argv[1:])])


def header(started: float) -> str:
    """The first line of a result table: the command, its seconds since ``started``
    (``time.perf_counter``), the commit."""
    seconds = time.perf_counter() - started
    return f"<!-- {command().strip()} ; {seconds:.0f} s ; commit {commit()} -->\n"
