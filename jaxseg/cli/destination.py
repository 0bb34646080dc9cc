"""Where a command's results go, one rule for every command that writes (docs/cli.md, "Where
results go"): an existing, non-empty destination is refused without ``--force`` unless it is
this command's own output resumed (``segment --resume``); a lock file beside each destination
refuses a second writer while one runs, and a stale lock (its process gone: a killed run) is
taken over with a note, the partial files the killed run left removed. Every writing command
ends with one summary line: its wall time and where its results are."""

from __future__ import annotations

import contextvars
import json
import os
import re
import shutil
import socket
import sys
import time
from collections.abc import Iterator, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path

from ..errors import JaxsegError

LOCK_SUFFIX = ".jaxseg-lock"
RESUMABLE = {"segment"}  # the commands whose own output a rerun may continue (--resume)
DESTINATIONS = {  # verb -> the arguments naming what it writes (None: not given, not written)
    "fit": ("output",),
    "learn": ("output",),
    "segment": ("output", "coco"),
    "evaluate": ("json", "report"),
    "demo": ("output",),
    "convert": ("dest",),
    "import": ("dest",),
    "show": ("output",),
    "benchmark": ("output",),
    "info": ("tables",),
}
TEMPORARY = re.compile(r"\..{1,40}\.[a-z0-9_]{8}\.tmp")  # files.write_bytes' temporary names
PARTIAL = re.compile(r"\..+\.partial-[a-z0-9_]{8}")  # io.generic's unfinished data set folders
_RUNNING = contextvars.ContextVar("jaxseg_running_command", default=None)
_COMMAND_LINE = contextvars.ContextVar("jaxseg_command_line", default=())


def running_command() -> str | None:
    """The verb ``writing`` runs now (None outside one): what an output folder's marker records."""
    return _RUNNING.get()


def command_line() -> list[str]:
    """The command line ``writing`` runs now, as typed (``jaxseg VERB ...``): what a report
    records."""
    return ["jaxseg", *_COMMAND_LINE.get()]


def destinations(args) -> list[Path]:
    """The paths a command's ``args`` write (``learn``: its model; the curve lies beside)."""
    names = DESTINATIONS.get(getattr(args, "verb", None), ())
    return [Path(value) for name in names if (value := getattr(args, name, None))]


@contextmanager
def writing(args, argv: Sequence[str] = ()) -> Iterator[None]:
    """Run a command (its ``args``, parsed from ``argv``) holding a lock on each of its
    destinations; when it ends well, print its summary line (``summary_line``). A command that
    writes nothing runs as is."""
    paths = destinations(args)
    token = _RUNNING.set(args.verb if paths else None)
    typed = _COMMAND_LINE.set(tuple(argv))
    start = time.perf_counter()
    try:
        with ExitStack() as locks:
            for path in paths:
                locks.enter_context(locked(path, args.verb))
            yield
        if paths:
            print(summary_line(args.verb, time.perf_counter() - start, paths))
    finally:
        _RUNNING.reset(token)
        _COMMAND_LINE.reset(typed)


def summary_line(verb: str, seconds: float, paths: list[Path]) -> str:
    """The last line of a writing command.

    >>> summary_line("fit", 3.21, [Path("m.json")])
    'jaxseg fit: done in 3.2 s; results in m.json'
    """
    return f"jaxseg {verb}: done in {seconds:.1f} s; results in {', '.join(map(str, paths))}"


def lock_path(path: Path) -> Path:
    """The lock file of destination ``path``: beside it (a folder being written, a data set
    built elsewhere and moved in, or a file), so it never counts among a folder's contents.

    >>> lock_path(Path("out/masks"))
    PosixPath('out/.masks.jaxseg-lock')
    """
    name = path.name if len(path.name) <= 120 else f"{path.name[:100]}-{len(path.name)}"
    return path.parent / f".{name}{LOCK_SUFFIX}"


@contextmanager
def locked(path: Path, verb: str) -> Iterator[None]:
    """Hold the lock of destination ``path`` while the block runs (``take_lock``); it is
    removed at the end, whatever the end, unless another process took it since."""
    lock = take_lock(Path(os.path.abspath(path)), verb)
    try:
        yield
    finally:
        if lock is not None and (lock_owner(lock) or {}).get("pid") == os.getpid():
            lock.unlink(missing_ok=True)


def take_lock(path: Path, verb: str) -> Path | None:
    """The lock file of ``path``, made for this process; a live one refuses (one line naming
    the destination and the process), a stale one is taken over with a note. None where no
    lock can be made there (a missing or read-only folder, a name too long): the command's own
    checks then say why it cannot write."""
    try:
        odd = path.is_symlink() or (path.exists() and not (path.is_file() or path.is_dir()))
    except OSError:  # a name too long
        return None
    if odd:  # a link, a device, a pipe: refused by the command's own checks, never locked
        return None
    lock = lock_path(path)
    mine = json.dumps({"pid": os.getpid(), "host": socket.gethostname(), "command": verb})
    for _ in range(3):  # a lock that vanishes between the tries is tried again
        try:
            handle = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            owner = lock_owner(lock)
            if owner is not None and is_live(owner):
                raise JaxsegError(busy_message(path, owner)) from None
            if take_over(lock, owner, mine, path):
                return lock
            continue
        except OSError:
            return None
        with os.fdopen(handle, "w") as stream:
            stream.write(mine)
        return lock
    raise JaxsegError(f"{path}: cannot take its lock {lock} (other runs keep taking it)")


def busy_message(path: Path, owner: dict) -> str:
    """The line that refuses a second writer of ``path`` while ``owner`` writes it."""
    command = f"jaxseg {owner['command']}, " if isinstance(owner.get("command"), str) else ""
    where = "" if owner.get("host") == socket.gethostname() else f" on {owner.get('host')}"
    return (
        f"{path} is being written by process {owner['pid']}{where} ({command}lock "
        f"{lock_path(path)}): wait for it to end, or pick another destination"
    )


def lock_owner(lock: Path) -> dict | None:
    """What a lock file says (pid, host, command); None if it cannot be read or is damaged
    (a run killed while making it)."""
    try:
        owner = json.loads(lock.read_text("utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(owner, dict) or not isinstance(owner.get("pid"), int):
        return None
    return owner


def is_live(owner: dict) -> bool:
    """Whether the process of a lock still runs: another host's always counts as running (it
    cannot be asked); on this host, whether its pid exists and is not this process."""
    if owner.get("host") != socket.gethostname():
        return True
    pid = owner["pid"]
    if pid == os.getpid() or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def take_over(lock: Path, owner: dict | None, mine: str, path: Path) -> bool:
    """Replace a stale ``lock`` (of ``owner``, gone) with ``mine``, remove what the killed run
    left half written at ``path`` and say so; False if another process took it first."""
    spare = lock.with_name(f"{lock.name}.{os.getpid()}")
    try:
        spare.write_text(mine, "utf-8")
        os.replace(spare, lock)
    except OSError:
        spare.unlink(missing_ok=True)
        return False
    if (lock_owner(lock) or {}).get("pid") != os.getpid():
        return False
    removed = remove_partial_files(path)
    who = f"process {owner['pid']}" if owner else "a run"
    left = f"; removed {removed} partial file(s) it left" if removed else ""
    print(
        f"note: took over the lock of {path} from {who}, which is gone (stopped or killed){left}",
        file=sys.stderr,
    )
    return True


def remove_partial_files(path: Path) -> int:
    """Remove the temporary files and unfinished data set folders a killed writer of ``path``
    left (``TEMPORARY``, ``PARTIAL``: names jaxseg alone makes) beside it and, where it is a
    folder, in it and its subfolders, two levels down; how many."""
    places = [path.parent]
    if path.is_dir() and not path.is_symlink():
        places.append(path)
        places += [entry for entry in _entries(path) if entry.is_dir() and not entry.is_symlink()]
    removed = 0
    for place in places:
        for entry in _entries(place):
            beside = place == path.parent
            if beside and not entry.name.startswith(f".{path.name[:40]}"):
                continue
            if TEMPORARY.fullmatch(entry.name) and entry.is_file() and not entry.is_symlink():
                entry.unlink(missing_ok=True)
                removed += 1
            elif beside and PARTIAL.fullmatch(entry.name) and entry.is_dir():
                shutil.rmtree(entry, ignore_errors=True)
                removed += 1
    return removed


def _entries(folder: Path) -> list[Path]:
    try:
        return list(folder.iterdir())
    except OSError:
        return []


def check_reuse(path: Path, marker: dict | None, force: bool, resuming: bool, verb: str) -> None:
    """The rule for a non-empty output folder ``path`` that a command writes into in place
    (``marker``: what its ``OUTPUT_MARKER`` records, None without one): refused without
    ``force`` unless ``resuming`` this command's own output (``RESUMABLE``)."""
    if force:
        return
    made_by = marker.get("command") if marker is not None else None
    if resuming and made_by == verb and verb in RESUMABLE:
        return
    if marker is None:
        raise JaxsegError(f"{path} is not empty; pass --force to write into it, or pick another -o")
    earlier = f"jaxseg {made_by}" if isinstance(made_by, str) else "an earlier jaxseg run"
    if made_by == verb and verb in RESUMABLE:
        raise JaxsegError(
            f"{path} holds an earlier {verb} run: --resume finishes it, --force writes over it, "
            "or pick another -o"
        )
    raise JaxsegError(
        f"{path} holds the output of {earlier}; pass --force to write into it, or pick another -o"
    )
