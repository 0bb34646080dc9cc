"""What command-line front ends share (the ``jaxseg`` command, the experiment scripts): one-line
errors and exit statuses, stop signals, the compilation cache, whole-number options and new
output files. Imports nothing heavy: a front end installs this before importing JAX."""

from __future__ import annotations

import os
import signal
import stat
import sys
from collections.abc import Callable, Mapping
from contextlib import contextmanager
from pathlib import Path

from .checks import bounded_int, printable
from .constants import MAX_COUNT
from .errors import JaxsegError

BAD_INPUT = 2  # the exit status after bad arguments or bad data, as argparse's
INTERRUPTED = 130  # the exit status after Ctrl-C, as a shell reports SIGINT
TERMINATED = 143  # and after SIGTERM (a batch system's time limit, ``kill``)
BROKEN_PIPE = 141  # the exit status when stdout's reader has gone, as a shell reports SIGPIPE
STOP_SIGNALS: list[int] = []  # the signals that asked the running command to stop
_DEFERRING: list[bool] = []  # non-empty inside ``deferred_stop``
CACHE_ENV = "JAXSEG_CACHE"
CACHE_MAX_BYTES = 512 * 2**20  # least recently used programs go first beyond this


def handle_stop_signals() -> None:
    """``stop_on_signal`` for SIGINT and SIGTERM, but where the command was started to ignore
    one (a shell's background job ignores Ctrl-C)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, stop_on_signal)
    sys.unraisablehook = quiet_interrupts


def quiet_interrupts(unraisable) -> None:
    """``sys.unraisablehook``: a stop signal's KeyboardInterrupt raised where Python cannot
    pass it on (a garbage collector callback of JAX's) is not printed; ``check_stop`` raises it
    again at the next progress step, or when the command ends (``reported``)."""
    if not isinstance(unraisable.exc_value, KeyboardInterrupt):
        sys.__unraisablehook__(unraisable)


def stop_on_signal(signum: int, frame) -> None:
    """The SIGINT and SIGTERM handler: stop as Ctrl-C does, and note the signal. Where the
    KeyboardInterrupt is swallowed (raised inside a garbage collector callback of JAX's), the
    next progress step raises it again (``check_stop``)."""
    STOP_SIGNALS.append(signum)
    if not _DEFERRING:
        raise KeyboardInterrupt


@contextmanager
def deferred_stop():
    """A block that a stop signal does not interrupt (importing JAX: an interrupt inside its
    extensions' start-up crashed the interpreter); the signal stops the command at its end."""
    _DEFERRING.append(True)
    try:
        yield
    finally:
        _DEFERRING.pop()
    check_stop()


def check_stop() -> None:
    """Raise KeyboardInterrupt where a stop signal came (a progress step calls this)."""
    if STOP_SIGNALS:
        raise KeyboardInterrupt


def reported(program: str, function: Callable[[], object]) -> int:
    """Run ``function`` and return the exit status: bad input ends with one line on stderr
    (status 2), Ctrl-C or SIGTERM with one line (130, 143), a closed stdout quietly (141)."""
    try:
        function()
        check_stop()  # a stop signal whose interrupt was swallowed: the run still stopped
    except JaxsegError as error:
        print(f"{program}: error: {printable(str(error))}", file=sys.stderr)
        return BAD_INPUT
    except KeyboardInterrupt:
        terminated = signal.SIGTERM in STOP_SIGNALS
        print(f"{program}: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return TERMINATED if terminated else INTERRUPTED
    except BrokenPipeError:  # stdout's reader went away (``jaxseg info MODEL | head``)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # for the exit's flush
        return BROKEN_PIPE
    return 0


def exit_with(status: int) -> None:
    """End the process with ``status``; after a stop signal at once (``os._exit``, once the
    clean-ups have run): XLA's compiler threads may still be busy, and the interpreter's
    shutdown then crashed (a segmentation fault in 2 of 8 interrupts during a compile)."""
    if status in (INTERRUPTED, TERMINATED):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


def compilation_cache_dir(environ: Mapping[str, str]) -> Path | None:
    """Where a command keeps compiled XLA programs between runs: ``$JAXSEG_CACHE`` ("off":
    nowhere), else ``$XDG_CACHE_HOME/jaxseg/xla`` (default ``~/.cache/jaxseg/xla``).

    >>> compilation_cache_dir({"JAXSEG_CACHE": "off"}) is None
    True
    >>> compilation_cache_dir({"XDG_CACHE_HOME": "/c"}).as_posix()
    '/c/jaxseg/xla'
    """
    chosen = environ.get(CACHE_ENV)
    if chosen == "off":
        return None
    if chosen:
        return Path(chosen)
    return Path(environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "jaxseg" / "xla"


def use_compilation_cache(folder: Path | None) -> None:
    """Let JAX keep compiled programs in ``folder``: the next run of a command skips most of
    its compiles. A folder that cannot be made is warned about, and the run goes on without a
    cache. Imports JAX."""
    if folder is None:
        return
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        print(
            f"jaxseg: warning: no compilation cache ({error}; set {CACHE_ENV} to a folder or off)",
            file=sys.stderr,
        )
        return
    import jax

    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    jax.config.update("jax_compilation_cache_max_size", CACHE_MAX_BYTES)


def whole_number(least: int, most: int = MAX_COUNT) -> Callable[[str], int]:
    """An argparse type: a whole number from ``least`` to ``most`` (every count has a bound;
    ``jaxseg.values.bounded_int`` checks it).

    >>> whole_number(0)("3")
    3
    """

    def parse(text: str) -> int:
        import argparse

        try:
            return bounded_int(text, "value", least, most)
        except JaxsegError as error:
            raise argparse.ArgumentTypeError(str(error).removeprefix("value ")) from None

    return parse


def check_parent(path: Path) -> None:
    """Outputs go into existing folders only (a mistyped path must not grow a tree)."""
    try:
        there = path.absolute().parent.is_dir()
    except OSError as error:  # a name too long
        raise JaxsegError(f"cannot write {path}: {error.strerror}") from None
    if not there:
        raise JaxsegError(f"folder {path.parent} does not exist")


def file_kind(mode: int) -> str:
    """What ``os.stat``'s ``st_mode`` says a path is, for messages.

    >>> file_kind(stat.S_IFIFO), file_kind(stat.S_IFREG)
    ('a named pipe', 'a regular file')
    """
    kinds = [
        (stat.S_ISREG, "a regular file"),
        (stat.S_ISDIR, "a folder"),
        (stat.S_ISLNK, "a symbolic link"),
        (stat.S_ISFIFO, "a named pipe"),
        (stat.S_ISCHR, "a character device"),
        (stat.S_ISBLK, "a block device"),
        (stat.S_ISSOCK, "a socket"),
    ]
    return next((kind for test, kind in kinds if test(mode)), "not a file")


def check_output(path: Path) -> None:
    """The rule for every output file: it goes to a new name or replaces a regular file; a
    folder, a symbolic link, a device, a named pipe or a socket there is refused, ``--force``
    or not, and so is a name the file system cannot take."""
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        return
    except OSError as error:  # a name too long, a file where a folder should be
        raise JaxsegError(f"cannot write {path}: {error.strerror}") from None
    if stat.S_ISDIR(mode):
        raise JaxsegError(f"{path} is a folder; give a file name")
    if not stat.S_ISREG(mode):
        raise JaxsegError(
            f"{path} is {file_kind(mode)}: jaxseg writes only to regular files or new names "
            "(never through or over a link), --force or not"
        )


def check_new_file(path: Path, force: bool) -> None:
    """Refuse an output name that ``check_output`` refuses, or an existing file without
    ``force``."""
    check_output(path)
    if os.path.lexists(path) and not force:
        raise JaxsegError(f"{path} exists; pass --force to overwrite it")
    check_parent(path)
