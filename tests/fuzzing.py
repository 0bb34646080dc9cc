"""The fuzz test's engine: cases run in a worker process under a memory limit and two time limits,
the trees they may touch hashed before and after, and the outcome judged.

API cases run in one long-lived worker (``python -m tests.fuzzing api``): each case under a CPU
time limit (a profiling interval timer) and a wall-clock backstop scaled by the machine's load (a
blocked read is interrupted), the worker under ``RLIMIT_AS``; a case that does not return (a C
loop) is killed by the parent after the backstop and ``HARD_MARGIN``, and the worker restarted.
CLI cases run ``jaxseg.cli.run`` in a child forked per case from a server that has imported JAX
and the CLI but computed nothing (``python -m tests.fuzzing cli``): what ``python -m jaxseg`` does,
without paying JAX's start-up per case.
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import resource
import select
import shutil
import signal
import stat
import struct
import subprocess
import sys
import time
import traceback
from pathlib import Path
from typing import NamedTuple

MEMORY_BYTES = 3 << 30  # RLIMIT_AS of every case: a decompression bomb fails, it cannot swap
# Time limits are CPU seconds (the process's, all threads), which a loaded machine does not
# stretch: a case that computes too long is a hang on any machine. A case blocked without
# computing (a read from a FIFO) is caught by a wall-clock backstop, ``WALL_FACTOR`` times the
# limit and scaled by the machine's load (``load_scale``).
SOFT_SECONDS = 10.0  # an API case's CPU time limit (a profiling interval timer in the worker)
MIT_SECONDS = 60.0  # a MIT-Princeton case (a pose that looks estimated is refined: ICP compiles)
HARD_MARGIN = 7.0  # after its backstop and this the parent kills the worker (stuck in C code)
CLI_SECONDS = 60.0  # a CLI case's CPU time (RLIMIT_CPU), JAX's start-up in the child included
WALL_FACTOR = 3.0  # the wall-clock backstop: this times the CPU limit, times ``load_scale``
CONTROL = {*map(chr, range(32)), "\x7f"} - {"\n", "\t", "\r"}  # never printed raw
REPO = Path(__file__).resolve().parents[1]


def load_scale() -> float:
    """How many times busier than its cores the machine is (at least 1): the last minute's
    load average per core."""
    return max(1.0, os.getloadavg()[0] / (os.cpu_count() or 1))


def wall_limit(cpu_seconds: float) -> float:
    """The wall-clock backstop of a case with ``cpu_seconds`` of CPU time."""
    return cpu_seconds * WALL_FACTOR * load_scale()


class Case(NamedTuple):
    kind: str  # what was done to the input, for the report ("fifo:frame.json")
    action: str  # the worker's action (``ACTIONS``) or "cli"
    args: tuple  # the action's arguments (for "cli": argv, cwd, env)
    root: Path  # the tree the case may read; hashed before and after
    expect: str = "any"  # "any": a jaxseg error or success; "refuse": a jaxseg error
    outputs: tuple = ()  # paths (and what is under them) a CLI case may write
    seconds: float = 0.0  # an API case's time limit (0: SOFT_SECONDS)


class CaseTimeout(BaseException):
    """Raised by the interval timer inside a case that runs too long."""


# ---- the tree a case may touch -------------------------------------------------------------


def snapshot(root: Path) -> dict[str, tuple]:
    """Every entry under ``root`` (not followed): type, mode, size and content hash of regular
    files, target of links. FIFOs and devices are never opened."""
    state = {}
    for folder, dirs, files in os.walk(root):
        for name in dirs + files:
            path = Path(folder, name)
            info = path.lstat()
            entry: tuple = (stat.S_IFMT(info.st_mode), info.st_mode & 0o7777)
            if stat.S_ISREG(info.st_mode):
                entry += (info.st_size, hashlib.sha1(path.read_bytes()).hexdigest())
            elif stat.S_ISLNK(info.st_mode):
                entry += (os.readlink(path),)
            elif stat.S_ISCHR(info.st_mode) or stat.S_ISBLK(info.st_mode):
                entry += (info.st_rdev,)
            state[str(path.relative_to(root))] = entry
    return state


def changes(before: dict, after: dict, root: Path, outputs=()) -> list[str]:
    """Entries created, removed or changed, less those at or under an allowed output."""
    allowed = [str(Path(out).relative_to(root)) for out in outputs]

    def free(name):
        return any(name == out or name.startswith(out + os.sep) for out in allowed)

    names = {n for n in set(before) | set(after) if before.get(n) != after.get(n)}
    return sorted(n for n in names if not free(n))


# ---- what an API case calls (in the worker) ------------------------------------------------


def read_all(path: str) -> None:
    """Open a data set (any format) and read every frame, its candidates and features."""
    import jaxseg

    dataset = jaxseg.open_dataset(path)
    repr((dataset.name, dataset.notes, dataset.frame_names))
    for index in range(len(dataset)):
        dataset.frame_candidates(index)
        jaxseg.compute_features(dataset[index])


def load_model(path: str) -> None:
    import jaxseg

    repr(jaxseg.load_model(path).objects)


def read_records(output: str, names: list) -> None:
    """What ``segment --resume`` reads of an output folder."""
    from jaxseg import runs

    records = runs.frame_records(Path(output), names)
    runs.frames_written(Path(output), records, {"frames": None})


def make_params(kwargs: dict) -> None:
    import jaxseg

    jaxseg.make_params(**kwargs)


def selection(text, count) -> None:
    """``parse_frame_selection``; its answer must be distinct indices below ``count``."""
    import jaxseg

    chosen = jaxseg.parse_frame_selection(text, count)
    if len(set(chosen)) != len(chosen) or not all(0 <= i < count for i in chosen):
        raise AssertionError(f"wrong selection {chosen[:5]} for {text!r} of {count}")


def read_camera(path: str) -> None:
    """What ``jaxseg import`` reads of a camera file (``camera*``: intrinsics) or a pose file."""
    from jaxseg.io.rig import read_intrinsics, read_poses

    if Path(path).name.startswith("camera"):
        read_intrinsics(path)
    else:
        read_poses(path)


ACTIONS = {
    f.__name__: f for f in (read_all, load_model, read_records, make_params, selection, read_camera)
}


# ---- the worker's side ---------------------------------------------------------------------


def _send(stream, value) -> None:
    data = pickle.dumps(value)
    stream.write(struct.pack("<I", len(data)) + data)
    stream.flush()


def _receive(stream):
    header = stream.read(4)
    if len(header) < 4:
        return None
    return pickle.loads(stream.read(struct.unpack("<I", header)[0]))


def _timeout(signum, frame):
    raise CaseTimeout


def _api_case(action: str, args: tuple, seconds: float) -> tuple[str, str]:
    from jaxseg import JaxsegError

    signal.setitimer(signal.ITIMER_PROF, seconds)  # CPU time: a busy machine does not stretch it
    signal.setitimer(signal.ITIMER_REAL, wall_limit(seconds))  # a case blocked without computing
    try:
        ACTIONS[action](*args)
        return "ok", ""
    except JaxsegError as error:
        return "jaxseg", str(error)[:300]
    except CaseTimeout:
        return "hang", f"still running after {seconds:g} s of CPU time (or blocked)"
    except BaseException as error:  # what the test is looking for
        where = traceback.extract_tb(error.__traceback__)[-1]
        place = f"{Path(where.filename).name}:{where.lineno}"
        return "escaped", f"{type(error).__name__} at {place}: {str(error)[:160]}"
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0)
        signal.setitimer(signal.ITIMER_REAL, 0)


def cli_child(argv: list[str], env: dict, log: str, cpu_seconds: int, setup=None) -> None:
    """In a forked child: ``jaxseg ARGV`` with ``env``, stdin from /dev/null, stdout and
    stderr into ``LOG.out`` / ``LOG.err``, at most ``cpu_seconds`` of CPU time (SIGXCPU, then
    SIGKILL 5 s later); ``setup()`` first, if given. Never returns: exits with the run's
    status."""
    code = 1
    try:
        resource.setrlimit(resource.RLIMIT_CPU, (cpu_seconds, cpu_seconds + 5))
        for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGALRM, signal.SIGXCPU):
            signal.signal(signum, signal.SIG_DFL)
        os.dup2(os.open(os.devnull, os.O_RDONLY), 0)
        for fd, suffix in ((1, ".out"), (2, ".err")):
            os.dup2(os.open(log + suffix, os.O_WRONLY | os.O_CREAT | os.O_TRUNC), fd)
        os.environ.clear()
        os.environ.update(env)
        if setup is not None:
            setup()
        sys.argv = ["jaxseg", *argv]
        from jaxseg.cli import run

        run()
        code = 0
    except SystemExit as end:
        code = end.code if isinstance(end.code, int) else 1
    except BaseException:
        traceback.print_exc()
        code = 1
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def _cli_case(argv: list[str], cwd: str, env: dict, log: str) -> tuple[str, str]:
    """Fork; the child is ``python -m jaxseg ARGV`` from here on; returns (status, detail)."""
    pid = os.fork()
    if pid == 0:  # the child: never returns
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))
        cli_child(argv, env, log, int(CLI_SECONDS), setup=lambda: os.chdir(cwd))
    deadline = time.monotonic() + wall_limit(CLI_SECONDS)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            break
        if time.monotonic() > deadline:
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            return "hang", f"blocked: still running after {wall_limit(CLI_SECONDS):.0f} s"
        time.sleep(0.01)
    if os.WIFSIGNALED(status) and os.WTERMSIG(status) in (signal.SIGXCPU, signal.SIGKILL):
        return "hang", f"still running after {CLI_SECONDS:g} s of CPU time"
    if os.WIFSIGNALED(status):
        return "crash", f"killed by signal {os.WTERMSIG(status)}"
    return "exit", str(os.WEXITSTATUS(status))


def serve(mode: str) -> None:
    """The worker: read (action, args) cases from stdin, answer on the original stdout."""
    answers = os.fdopen(os.dup(1), "wb")
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # stray prints must not break the protocol
    requests = sys.stdin.buffer
    import jax  # noqa: F401  (both modes: its start-up is paid once)

    import jaxseg

    if mode == "cli":
        import jaxseg.cli.commands  # noqa: F401  (imported, nothing computed: safe to fork)
    else:
        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))
        signal.signal(signal.SIGALRM, _timeout)
        signal.signal(signal.SIGPROF, _timeout)
        jaxseg.load_model  # noqa: B018
    _send(answers, "ready")
    while (request := _receive(requests)) is not None:
        action, args, seconds = request
        try:
            answer = _cli_case(*args) if action == "cli" else _api_case(action, args, seconds)
        except CaseTimeout:  # the timer fired as the case's exception was being reported
            answer = "hang", f"still running after {seconds:g} s of CPU time (or blocked)"
        except BaseException as error:
            answer = "escaped", f"{type(error).__name__} (while being reported)"
        _send(answers, answer)


# ---- the parent's side ---------------------------------------------------------------------


class Worker:
    """A worker process; ``run`` restarts it after a case that killed it or overran."""

    def __init__(self, mode: str, log: Path):
        self.mode, self.process, self.log = mode, None, log

    def start(self) -> None:
        self.errors = self.log.open("ab")
        env = {**os.environ, "PYTHONPATH": str(REPO), "JAXSEG_CACHE": "off"}
        self.process = subprocess.Popen(
            [sys.executable, "-m", "tests.fuzzing", self.mode],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=self.errors,
            cwd=REPO,
            env=env,
        )
        assert self._answer(120) == "ready", "the fuzz worker did not start"

    def _answer(self, seconds: float):
        ready, _, _ = select.select([self.process.stdout], [], [], seconds)
        return _receive(self.process.stdout) if ready else "overran"

    def stop(self) -> None:
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            for stream in (self.process.stdin, self.process.stdout, self.errors):
                try:
                    stream.close()
                except BrokenPipeError:
                    pass
            self.process = None

    def run(self, action: str, args: tuple, seconds: float) -> tuple[str, str]:
        if self.process is None:
            self.start()
        try:
            _send(self.process.stdin, (action, args, seconds))
            answer = self._answer(wall_limit(seconds) + HARD_MARGIN)
        except BrokenPipeError:
            answer = None
        if answer == "overran":
            self.stop()
            return "hang", f"killed after {seconds:g} s (stuck outside Python)"
        if answer is None:
            code = self.process.wait()
            self.stop()
            return "crash", f"worker died (status {code})"
        return answer


def one_error(lines: list[str]) -> bool:
    """Whether stderr is one error line, after warning and note lines and argparse's usage (if
    any)."""
    rest = [line for line in lines if not line.startswith(("jaxseg: warning: ", "note: "))]
    if rest and rest[0].startswith("usage: "):
        rest = [rest[0], *(line for line in rest[1:] if not line.startswith(" "))][1:]
    return len(rest) == 1 and re.match(r"jaxseg( [a-z]+)?: error: ", rest[0]) is not None


def judge(case: Case, status: str, detail: str, out: str, err: str) -> list[str]:
    """What is wrong with a case's outcome (empty: nothing)."""
    if status in ("hang", "crash", "escaped"):
        return [f"{status}: {detail}"]
    if case.action != "cli":
        return ["accepted (must be refused)"] if case.expect == "refuse" and status == "ok" else []
    code, lines, problems = int(detail), err.splitlines(), []
    if code not in (0, 2):
        problems.append(f"exit status {code}")
    if "Traceback" in err:
        problems.append(f"traceback ({lines[-1][:120] if lines else ''})")
    elif code == 2 and not one_error(lines):
        problems.append(f"{len(lines)} lines on stderr ({' | '.join(lines)[:160]!r})")
    if case.expect == "refuse" and code != 2:
        problems.append(f"accepted (exit {code}; must be refused)")
    raw = CONTROL & set(out + err)
    if raw:
        problems.append(f"printed raw control characters {sorted(raw)!r}")
    return problems


class Fuzzer:
    """Runs cases and keeps per class: cases, failures, seconds. After a case of a kind hung or
    crashed, the kind's other cases are not run (counted as failures): a broken class must not
    take the test's time."""

    def __init__(self, logs: Path):
        self.api, self.cli = Worker("api", logs / "api.err"), Worker("cli", logs / "cli.err")
        self.logs, self.stats = logs, {}

    def close(self) -> None:
        self.api.stop()
        self.cli.stop()

    def check(self, name: str, cases) -> list[str]:
        failures, broken, start, count, slowest = [], set(), time.monotonic(), 0, (0.0, "")
        for case in cases:
            count += 1
            if case.kind in broken:
                failures.append(f"{case.kind}: not run (a case of this kind hung or crashed)")
                continue
            out = err = ""
            began = time.monotonic()
            before = snapshot(case.root)
            if case.action == "cli":
                log = str(self.logs / f"{name}-{count}")
                status, detail = self.cli.run("cli", (*case.args, log), CLI_SECONDS)
                if status == "exit":
                    out, err = (Path(log + s).read_text(errors="replace") for s in (".out", ".err"))
            else:
                limit = case.seconds or SOFT_SECONDS
                status, detail = self.api.run(case.action, case.args, limit)
            problems = judge(case, status, detail, out, err)
            problems += [
                f"changed {p}"
                for p in changes(before, snapshot(case.root), case.root, case.outputs)
            ]
            slowest = max(slowest, (time.monotonic() - began, case.kind))
            if status in ("hang", "crash"):
                broken.add(case.kind)
            if problems:
                failures.append(f"{case.kind}: {'; '.join(problems)}")
            shutil.rmtree(case.root, ignore_errors=True)
        self.stats[name] = (count, len(failures), time.monotonic() - start, slowest)
        return failures


def report(failures: list[str], most: int = 40) -> str:
    """Failures grouped by kind: count and the first one's problem."""
    kinds: dict[str, list[str]] = {}
    for failure in failures:
        kind, _, problem = failure.partition(": ")
        kinds.setdefault(kind, []).append(problem)
    lines = [f"{len(v)} x {k}: {v[0][:220]}" for k, v in sorted(kinds.items())]
    return f"{len(failures)} failing cases:\n" + "\n".join(lines[:most])


if __name__ == "__main__":
    serve(sys.argv[1])
