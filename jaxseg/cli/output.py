"""Where the commands write: outputs never replace a user's files without ``--force`` (a folder
jaxseg wrote before, marked by ``OUTPUT_MARKER``, may be written again), never anything but a
regular file (``console.check_output``), never through a link, never where the source data set
is, and a failed run leaves no empty folder behind."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

from ..checks import counted
from ..console import check_new_file as check_new_file
from ..console import check_parent
from ..errors import JaxsegError

OUTPUT_MARKER = ".jaxseg-output"


def prepare_output_dir(
    path: Path, force: bool, resuming: bool = False, command: str | None = None
) -> None:
    """Create ``path``, or reuse it if empty, ``command``'s own output resumed, or ``force``
    (``destination.check_reuse``: the one rule); ``command`` (default: the verb running) is
    recorded in the folder's marker."""
    from .destination import check_reuse, running_command

    if path.exists() and not path.is_dir():
        raise JaxsegError(f"{path} exists and is not a folder")
    check_parent(path)
    command = command or running_command()
    earlier = (
        [entry for entry in path.iterdir() if entry.name != OUTPUT_MARKER] if path.is_dir() else []
    )
    marker = output_marker(path) if earlier else None
    if earlier:
        check_reuse(path, marker, force, resuming, command)
    if earlier and not resuming:
        held = "earlier output" if marker is not None else "files jaxseg did not write"
        print(
            f"note: {path} holds {held} ({len(earlier)} "
            f"entr{'y' if len(earlier) == 1 else 'ies'}); files this run writes replace "
            "those of the same names (a frame segmented again also drops the masks its "
            "earlier run wrote), the others stay",
            file=sys.stderr,
        )
    from ..files import write_text

    path.mkdir(exist_ok=True)
    record = {"written by": "jaxseg; it may overwrite files here", "command": command}
    write_text(path / OUTPUT_MARKER, json.dumps(record) + "\n")


def output_marker(path: Path) -> dict | None:
    """What ``path``'s ``OUTPUT_MARKER`` records (``command``: the verb that made the folder;
    None for a marker of an older jaxseg); None without a marker (a folder jaxseg did not
    write)."""
    from ..files import JSON, read_json

    marker = path / OUTPUT_MARKER
    if not marker.exists():
        return None
    try:
        record = read_json(marker, JSON, within=path)
    except JaxsegError:
        return {}
    return record if isinstance(record, dict) else {}


@contextmanager
def output_folder(path: Path, force: bool, resuming: bool = False):
    """``prepare_output_dir``; if the run then stops, for whatever reason, before writing
    anything, what it added (the folder, its marker) is taken away: a failed run leaves no
    litter."""
    made, marked = not path.exists(), (path / OUTPUT_MARKER).exists()
    prepare_output_dir(path, force, resuming)
    try:
        yield path
    except BaseException:
        if not marked and path.is_dir() and [e.name for e in path.iterdir()] == [OUTPUT_MARKER]:
            (path / OUTPUT_MARKER).unlink()
            if made:
                path.rmdir()
        raise


def check_dataset_folder(path: Path, force: bool) -> None:
    """Refuse, before any work, a data set folder that ``write_generic_dataset`` would replace
    without ``--force`` (its own message names the Python option)."""
    from ..io.generic import check_destination, leftovers

    check_destination(path, force, "--force")
    check_parent(path)
    left = leftovers(path)
    if left:
        print(
            f"note: {left[0]}{' and others' if len(left) > 1 else ''} beside {path.name}: "
            "left by an earlier write that was killed; delete it",
            file=sys.stderr,
        )


def with_data_found(args) -> argparse.Namespace:
    """``args`` with the data set's folder as found now (a name under $JAXSEG_DATA made a
    path), so that creating the output folder cannot change which folder the name means."""
    from ..io import resolve_data_path

    return argparse.Namespace(**{**vars(args), "data": str(resolve_data_path(args.data))})


def check_apart(source: Path, output: Path, option: str) -> None:
    """Refuse an output folder that is the source data set's folder, inside it, or holds it
    (writing there could replace the source's files), whatever ``--force`` says; ``option``
    names the argument to change."""
    source, output = source.resolve(), output.resolve()
    if output == source or output.is_relative_to(source) or source.is_relative_to(output):
        inside = output.is_relative_to(source)
        where = "is" if output == source else "is inside" if inside else "holds"
        raise JaxsegError(
            f"{output} {where} the source data set {source}: writing there could replace the "
            f"source's files; pick another {option}"
        )


def frames_to_skip(
    output: Path, settings: dict, resume: bool, force: bool
) -> Callable[[list[str]], set[str]]:
    """``jaxseg.runs.frames_to_segment``'s ``skip`` for ``segment``: refuses, before any frame
    is read, a file where a frame's folder of masks goes, and (without ``force``) a frame
    folder that holds a frame of another data set of the same name; with ``resume``, the
    frames written already (``jaxseg.runs.frames_written``)."""
    from .. import runs

    def skip(names: list[str]) -> set[str]:
        for name in names:  # a file or a link where a frame's folder goes
            runs.check_frame_folder(output / name)
        records = runs.frame_records(output, names)
        others = [
            (name, made.get("data", "not recorded"))
            for name, made in records.items()
            if made is not None and made.get("data") != settings["data"]
        ]
        if others and not force:
            name, data = others[0]
            raise JaxsegError(
                f"{output / name} holds frame {name} of another data set ({data}); "
                f"{counted(len(others), 'frame')} of this run would replace another data set's: "
                "pick another -o, or pass --force to replace them"
            )
        if not resume:
            return set()
        if not force:
            check_same_run(output, records, settings)
        done = runs.frames_written(output, records, settings)
        other = sum(name not in done and made is not None for name, made in records.items())
        again = f"; {other} made with other settings or missing files are segmented again"
        print(
            f"resuming: {len(done)} of {len(records)} frames are in {output} already"
            f"{again if other else ''}",
            file=sys.stderr,
        )
        return done

    return skip


SETTING_NAMES = {  # settings.json keys, as a refusal names them
    "model_sha256": "model",
    "code_sha256": "jaxseg code",
    "jaxseg": "jaxseg version",
    "data": "data set",
}


def check_same_run(output: Path, records: dict, settings: dict) -> None:
    """Refuse (one line) to resume into ``output`` where a frame's record (``records``: name ->
    settings.json or None) was made with another model or other settings than ``settings``."""
    from ..runs.records import RECORDED_FILES, same_settings

    for name, made in records.items():
        if made is None or same_settings(made, settings):
            continue
        ignored = {RECORDED_FILES} | ({"frames"} if not settings.get("extra_candidates") else set())
        keys = sorted(
            key
            for key in set(made) | set(settings)
            if key not in ignored and made.get(key) != settings.get(key)
        )
        shown = ", ".join(SETTING_NAMES.get(key, f"--{key.replace('_', '-')}") for key in keys)
        raise JaxsegError(
            f"--resume: frame {name} in {output} was made by another run (different "
            f"{shown or 'settings'}): pick another -o, or add --force to segment such frames again"
        )


def check_coco_file(args) -> None:
    """Refuse a ``--coco`` file that is not new (without --force), lies in the data set, or
    goes with --resume (the file holds the frames of one whole run)."""
    if not args.coco:
        return
    if args.resume:
        raise JaxsegError("--coco writes the segments of one whole run: drop --resume or --coco")
    check_new_file(Path(args.coco), args.force)
    check_apart(Path(args.data), Path(args.coco), "--coco")


def check_failed(failed: list, written: int) -> None:
    """After a run: each frame that could not be read (``jaxseg.runs.faults``), one warning
    line, and an error (exit status 2) naming them; nothing if all were read."""
    from ..errors import DataError
    from ..runs.faults import failure_message
    from .progress import warn

    if not failed:
        return
    for frame in failed:
        warn(f"frame {frame.name} not segmented: {frame.reason}")
    raise DataError(failure_message(failed, written + len(failed)))


def report_summary(args, model, ignored: set[str]) -> dict[str, str]:
    """What an evaluate report records of its run (``jaxseg.viz.report.run_summary``): the
    settings are the options less ``ignored`` and the frames."""
    import hashlib

    from ..files import MODEL, read_bytes
    from ..viz.report import run_summary
    from .destination import command_line

    settings = {k: v for k, v in vars(args).items() if k not in ignored}
    settings.pop("frames", None)
    return run_summary(
        command=command_line(),
        model_path=args.model,
        model_sha256=hashlib.sha256(read_bytes(args.model, MODEL)).hexdigest(),
        model_info=model.info,
        data=args.data,
        frames=args.frames,
        settings=settings,
    )
