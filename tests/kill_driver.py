"""Run the ``jaxseg`` command with a fault planted in the one place every written file passes
through (``jaxseg.files.fill_temporary``): ``kill="N:before"`` kills the process with SIGKILL as
it starts its N-th file, ``"N:half"`` once half of it is in the temporary file; ``counter=FILE``
appends one byte to FILE per file written.

Each run is a child forked from a server (``python -m tests.kill_driver``) that has imported JAX
and the CLI but computed nothing (as ``tests/fuzzing.py``'s CLI worker): what ``python -m
jaxseg`` does, without paying JAX's start-up per run. A run is limited by its CPU time
(``RLIMIT_CPU``), never by a wall clock.
"""

from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

from .fuzzing import _receive, _send, cli_child, wall_limit

CPU_SECONDS = 300  # a run's CPU time (RLIMIT_CPU): SIGXCPU, then SIGKILL 5 s later
REPO = Path(__file__).resolve().parents[1]


class Done(NamedTuple):
    returncode: int  # as subprocess gives it: -9 for SIGKILL
    stdout: str
    stderr: str
    cpu_seconds: float  # the run's (user and system)


def planted(real, kill: str, counter: str):
    point, how = (int(kill.split(":")[0]), kill.split(":")[1]) if kill else (0, "")
    calls = []

    def fill(handle: int, data: bytes, durable: bool) -> None:
        calls.append(1)
        if counter:
            with open(counter, "ab") as stream:
                stream.write(b".")
        if len(calls) == point:
            if how == "half":
                os.write(handle, data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
        real(handle, data, durable)

    return fill


def _child(argv: list[str], env: dict, kill: str, counter: str, log: str) -> None:
    """The forked child: ``jaxseg ARGV`` with the fault planted; never returns."""

    def plant() -> None:
        from jaxseg import files

        files.fill_temporary = planted(files.fill_temporary, kill, counter)

    cli_child(argv, env, log, CPU_SECONDS, setup=plant)


def _fork(argv: list[str], env: dict, kill: str, counter: str, log: str) -> int:
    pid = os.fork()
    if pid == 0:
        _child(argv, env, kill, counter, log)
    _, status, usage = os.wait4(pid, 0)
    code = -os.WTERMSIG(status) if os.WIFSIGNALED(status) else os.WEXITSTATUS(status)
    return code, usage.ru_utime + usage.ru_stime


def serve() -> None:
    """Read (argv, env, kill, counter, log) requests from stdin; answer each run's status."""
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    import jax  # noqa: F401  (its start-up is paid once)

    import jaxseg.cli.commands  # noqa: F401  (imported, nothing computed: safe to fork)

    _send(answers, "ready")
    while (request := _receive(sys.stdin.buffer)) is not None:
        _send(answers, _fork(*request))


class Runner:
    """The parent's side: ``runner(arguments, env, kill=..., counter=...)`` runs one command."""

    def __init__(self, logs: Path):
        self.logs, self.count = logs, 0
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tests.kill_driver"],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            cwd=REPO,
            env={**os.environ, "PYTHONPATH": str(REPO)},
        )
        assert _receive(self.process.stdout) == "ready", "the kill driver did not start"

    def __call__(self, arguments, env, *, kill: str = "", counter: str = "") -> Done:
        self.count += 1
        log = str(self.logs / f"run-{self.count}")
        _send(self.process.stdin, (list(arguments), dict(env), kill, counter, log))
        ready, _, _ = select.select([self.process.stdout], [], [], wall_limit(CPU_SECONDS))
        assert ready, f"jaxseg {' '.join(arguments)}: blocked (a backstop scaled by the load)"
        answer = _receive(self.process.stdout)
        assert answer is not None, "the kill driver died"
        code, seconds = answer
        out, err = (Path(log + suffix).read_text(errors="replace") for suffix in (".out", ".err"))
        return Done(code, out, err, seconds)

    def close(self) -> None:
        self.process.stdin.close()
        self.process.wait()
        self.process.stdout.close()


if __name__ == "__main__":
    serve()
