"""The jaxseg command: fit, learn, segment, evaluate, demo, convert, show, info, benchmark.

Bad arguments and bad data end with one line on stderr and exit status 2; outputs never replace
a user's files without ``--force`` (a folder jaxseg wrote before, marked by ``OUTPUT_MARKER``,
may be written again).
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import signal
import sys
import time
from collections import defaultdict
from collections.abc import Callable, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import NamedTuple

import jax
from tqdm import tqdm

from . import __version__
from .checks import OVERLAY, SAFE_NAME, check_png_name, counted
from .errors import JaxsegError
from .evaluation import Evaluation, evaluate, prepare, score_results, scored, segment_timed
from .extras import add_extra_candidates
from .features import FEATURES
from .files import write_png
from .forest import MIN_SAMPLES_LEAF, N_TREES, Forests, ForestSegmenter
from .frame import SHELF, frame_warnings
from .io import describe_dataset, resolve_data_path, select_frames, write_generic_dataset
from .io.generic import check_destination, leftovers
from .learn import (
    BATCH_SIZE,
    TEMPERATURE,
    LearnConfig,
    check_frames,
    learn_parameters,
    learning_curve_png,
    parameter_table,
    smoothing_note,
)
from .model import fit_model, known_features
from .model_file import load_model, save_model
from .overlay import overlay_image
from .params import paper_params
from .pipeline import Segmenter
from .segment import LABELLINGS, SELECTIONS, SegmentConfig
from .shelf import open_dataset
from .show import frame_figure, tables_figure
from .synthetic import DEMO_CATALOGUE, benchmark, generate_frames

OUTPUT_MARKER = ".jaxseg-output"
MAX_SEED = 2**32 - 1  # scikit-learn's and NumPy's limit
FRAME_SETTINGS = "settings.json"  # in a frame's output folder, written last: what made it
RECORDED_FILES = "files"  # the key of FRAME_SETTINGS that lists the files written
INTERRUPTED = 130  # the exit status after Ctrl-C, as a shell reports SIGINT
TERMINATED = 143  # and after SIGTERM (a batch system's time limit, ``kill``)
STOP_SIGNALS: list[int] = []  # the signals that asked the running command to stop
BROKEN_PIPE = 141  # the exit status when stdout's reader has gone, as a shell reports SIGPIPE
SEGMENT_CHUNK = 32  # frames that segment and evaluate hold in memory at a time
CACHE_ENV = "JAXSEG_CACHE"
CACHE_MAX_BYTES = 512 * 2**20  # least recently used programs go first beyond this


@contextmanager
def progress_bar(total: int, description: str, quiet: bool, unit: str = "frame"):
    """A bar on stderr and its step function; a step after a stop signal stops the command
    (``stop_on_signal``)."""
    with tqdm(
        total=total, desc=description, unit=unit, disable=quiet, file=sys.stderr, leave=False
    ) as bar:

        def step(count: int = 1) -> None:
            if STOP_SIGNALS:
                raise KeyboardInterrupt
            bar.update(count)

        yield step


def handle_stop_signals() -> None:
    """``stop_on_signal`` for SIGINT and SIGTERM, but where the command was started to ignore
    one (a shell's background job ignores Ctrl-C)."""
    for signum in (signal.SIGINT, signal.SIGTERM):
        if signal.getsignal(signum) is not signal.SIG_IGN:
            signal.signal(signum, stop_on_signal)


def stop_on_signal(signum: int, frame) -> None:
    """The command's SIGINT and SIGTERM handler: stop as Ctrl-C does, and note the signal. Where
    the KeyboardInterrupt is swallowed (raised inside a garbage collector callback of JAX's:
    "Exception ignored in _xla_gc_callback", and the run went on to the end), the next
    progress step raises it again."""
    STOP_SIGNALS.append(signum)
    raise KeyboardInterrupt


def parse_names(text: str | None) -> tuple[str, ...]:
    """Names from a comma-separated option (None: none)."""
    return tuple(name.strip() for name in (text or "").split(",") if name.strip())


def parse_features(text: str | None) -> tuple[str, ...]:
    """``--features``: all of them when not given (``known_features`` checks the names)."""
    return FEATURES if text is None else known_features(parse_names(text))


def whole_number(least: int, most: int | None = None) -> Callable[[str], int]:
    """An argparse type: a whole number >= ``least`` (and <= ``most`` where given).

    >>> whole_number(0)("3")
    3
    """
    wanted = f">= {least}" if most is None else f"from {least} to {most}"

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"must be a whole number {wanted}, got {text!r}"
            ) from None
        if value < least or (most is not None and value > most):
            raise argparse.ArgumentTypeError(f"must be a whole number {wanted}, got {value}")
        return value

    return parse


def check_parent(path: Path) -> None:
    """Outputs go into existing folders only (a mistyped path must not grow a tree)."""
    if not path.absolute().parent.is_dir():
        raise JaxsegError(f"folder {path.parent} does not exist")


def check_new_file(path: Path, force: bool) -> None:
    """Refuse a file name that is a folder, or an existing file without ``force``."""
    if path.is_dir():
        raise JaxsegError(f"{path} is a folder; give a file name")
    if path.exists() and not force:
        raise JaxsegError(f"{path} exists; pass --force to overwrite it")
    check_parent(path)


def prepare_output_dir(path: Path, force: bool, resuming: bool = False) -> None:
    """Create ``path``, or reuse it if empty, written by jaxseg before, or ``force``
    (``resuming``: the caller says what stays)."""
    if path.exists() and not path.is_dir():
        raise JaxsegError(f"{path} exists and is not a folder")
    check_parent(path)
    earlier = (
        [entry for entry in path.iterdir() if entry.name != OUTPUT_MARKER] if path.is_dir() else []
    )
    if earlier and not (path / OUTPUT_MARKER).exists() and not force:
        raise JaxsegError(f"{path} is not empty; pass --force to write into it, or pick another -o")
    if earlier and not resuming:
        held = "earlier output" if (path / OUTPUT_MARKER).exists() else "files jaxseg did not write"
        print(
            f"note: {path} holds {held} ({len(earlier)} "
            f"entr{'y' if len(earlier) == 1 else 'ies'}); files this run writes replace "
            "those of the same names (a frame segmented again also drops the masks its "
            "earlier run wrote), the others stay",
            file=sys.stderr,
        )
    path.mkdir(exist_ok=True)
    (path / OUTPUT_MARKER).write_text("written by jaxseg; it may overwrite files here\n")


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


def segment_config(args) -> SegmentConfig:
    return SegmentConfig(
        labelling=args.labelling,
        selection=args.selection,
        convex=not args.no_convex,
        shrink=not args.no_shrink,
        greedy=not args.no_greedy,
    ).check()


def open_with_notes(args):
    """Open the data set (refining its shelf pose where asked or needed) and print its
    warnings once."""
    dataset = open_dataset(
        args.data, shelf_models=args.shelf_models, refine_shelf=getattr(args, "refine_shelf", None)
    )
    for note in dataset.notes:
        print(f"jaxseg: warning: {note}", file=sys.stderr)
    return dataset


def load_selected(args, selection: str | None, quiet: bool):
    dataset = open_with_notes(args)
    return load_indices(dataset, select_frames(dataset, selection), quiet)


def load_indices(dataset, indices: list[int], quiet: bool):
    """The frames ``indices`` of an open data set, with their features."""
    with progress_bar(len(indices), f"loading {dataset.name}", quiet) as step:
        frames = []
        for index in indices:
            frames.append(dataset[index])
            step(1)
    lacking = FrameWarnings()
    lacking.add(frames)
    lacking.print()
    print_refinement(dataset)
    with progress_bar(len(frames), "features", quiet) as step:
        return prepare(frames, step)


class FrameWarnings:
    """``frame_warnings`` collected over the frames of a run; ``print`` writes one line per
    kind of lack, naming the first few frames."""

    def __init__(self, shown: int = 3):
        self.shown, self.frames, self.lacking = shown, 0, defaultdict(list)

    def add(self, frames) -> None:
        self.frames += len(frames)
        for frame in frames:
            for warning in frame_warnings(frame):
                self.lacking[warning].append(frame.name)

    def print(self) -> None:
        for warning, names in self.lacking.items():
            listed = ", ".join(names[: self.shown]) + (", ..." if len(names) > self.shown else "")
            count = f"{len(names)} of {self.frames} frames ({listed}) " + (
                "has" if len(names) == 1 else "have"
            )
            print(f"jaxseg: warning: {count} {warning}", file=sys.stderr)


def print_refinement(dataset) -> None:
    """The shelf tracking's report line, where the data set's pose was refined."""
    refinement = dataset.shelf_report
    if refinement is not None:
        print(refinement.report.line())


def training_info(args) -> dict:
    """What a model records of its training data: the data set as typed, the folder it was
    (absolute), the frames."""
    folder = str(resolve_data_path(args.data).resolve())
    return {"data": str(args.data), "data_path": folder, "frames": args.frames or "all"}


def recorded_data(info: dict) -> str:
    """The data set a model's ``info`` says it was fitted on: the folder it recorded where that
    is a folder here (wherever the command runs), else the name as typed (older models, and
    models from another machine: a name is looked up under $JAXSEG_DATA).

    >>> recorded_data({"data": "apc2016-mit-binB", "data_path": "/elsewhere/apc2016-mit-binB"})
    'apc2016-mit-binB'
    """
    folder = info.get("data_path")
    return folder if folder is not None and Path(folder).is_dir() else info["data"]


def forest_training(args, model, tested: Sequence[str] = ()):
    """The forest's training frames: ``--forest-train DATA[:FRAMES]``, else the model's own
    (``recorded_data``); a warning names those among ``tested``, the frames to segment."""
    spec = args.forest_train
    if spec is None:
        if "data" not in model.info:
            raise JaxsegError("the model does not say what it was fitted on; pass --forest-train")
        for key in ("data", "data_path", "frames"):
            if not isinstance(model.info.get(key), (str, type(None))):
                raise JaxsegError(
                    f"the model's info.{key} is {model.info[key]!r}, not text; pass --forest-train"
                )
        frames = model.info.get("frames")
        data = recorded_data(model.info)
        selection = None if frames in (None, "all") else frames
        if not args.quiet:
            print(f"forest trained on the model's training frames: {data}, frames {frames}")
    else:
        data, colon, selection = spec.partition(":")
        if colon and not selection:
            raise JaxsegError(f"--forest-train {spec!r} names no frames after the colon")
    try:
        train = load_selected(
            argparse.Namespace(**{**vars(args), "data": data}), selection or None, args.quiet
        )
    except JaxsegError as error:
        if spec is not None:
            raise
        raise JaxsegError(
            f"{error} (the model says it was fitted on {data!r}; pass --forest-train DATA[:FRAMES])"
        ) from None
    same_data = resolve_data_path(data).resolve() == resolve_data_path(args.data).resolve()
    shared = [frame.name for frame in train.frames if same_data and frame.name in tested]
    if shared:
        print(
            f"jaxseg: warning: the forest is trained on {counted(len(shared), 'frame')} it "
            f"segments ({', '.join(shared[:3])}{', ...' if len(shared) > 3 else ''}): "
            "they are not held out",
            file=sys.stderr,
        )
    return train


def variant_model(args, model):
    """``model`` using only ``--features`` of its features where given (names it was not fitted
    with are refused; the commands call this before reading any frame)."""
    return model if args.features is None else model.with_features(parse_features(args.features))


def variant_segmenter(args, model, tested: Sequence[str] = ()):
    """The segmenter the variant options ask for (features, labelling, post-processing,
    random-forest posteriors; ``tested``: the frames it will segment, for ``forest_training``)."""
    model = variant_model(args, model)
    config = segment_config(args)
    if args.posterior == "likelihoods":
        return Segmenter(model, config)
    train = forest_training(args, model, tested)
    forests = Forests(
        train.frames,
        train.features,
        kind="raw" if args.posterior == "raw_forest" else "features",
        use_features=model.features,
        seed=args.seed,
        n_trees=args.forest_trees,
        min_samples_leaf=args.forest_leaf,
    )
    return ForestSegmenter(model, forests, config)


def with_extra_candidates(args, model, prepared, positions: list[int]):
    """``prepared`` with ``--extra-candidates`` added (``positions``: its frames' places in the
    selection, on which their draws depend)."""
    if not args.extra_candidates:
        return prepared
    frames = add_extra_candidates(
        prepared.frames, model.objects, args.extra_candidates, seed=args.seed, positions=positions
    )
    return prepared._replace(frames=frames)


def command_fit(args) -> None:
    output = Path(args.output)
    check_new_file(output, args.force)
    features = parse_features(args.features)  # before any frame is read
    prepared = load_selected(args, args.frames, args.quiet)
    model = fit_model(
        prepared.frames,
        prepared.features,
        use_features=features,
        info=training_info(args),
    )
    save_model(model, output)
    objects = [name for name in model.objects if name != SHELF]
    fitted = f"{counted(len(objects), 'object')} on {counted(len(prepared.frames), 'frame')}"
    print(f"fitted {fitted} -> {output}")
    print_objects(model)


def print_objects(model) -> None:
    """One line per object: how many training masks it had and their mean size."""
    for name in model.objects:
        if name == SHELF:
            continue
        sizes = model.sizes.get(name, [])  # none for an object never visible
        note = (
            f"{len(sizes)} masks, mean {sum(sizes) / len(sizes):.0f} px"
            if sizes
            else "never visible"
        )
        print(f"  {name}: {note}")


def print_parameters(params, reference, columns: tuple[str, str]) -> None:
    """The natural parameters of ``reference`` and ``params`` side by side, under ``columns``
    (their headers, in that order), with a note where ``params``' smoothing is past its reach."""
    print(f"{'parameter':<22} {columns[0]:>9} {columns[1]:>9}")
    for name, before, after in parameter_table(params, reference):
        note = smoothing_note(name, after)
        print(f"{name:<22} {before:9.4f} {after:9.4f}" + (f"  ({note})" if note else ""))


def command_info(args) -> None:
    if args.tables:
        check_png_name(args.tables)
        check_new_file(Path(args.tables), args.force)
    model = load_model(args.model)
    against = load_model(args.against) if args.against else None
    objects = counted(len(model.objects) - 1, "object")
    print(f"{args.model}: {objects}, features {','.join(model.features)}")
    print_objects(model)
    print("made with:" if model.info else "made with: (not recorded)")
    for key, value in model.info.items():
        print(f"  {key}: {value}")
    reference = against.params if against else paper_params()
    names = (Path(args.against).stem if against else "paper", "model")
    print_parameters(model.params, reference, names)
    if args.tables:
        title = f"{args.model}: likelihood tables p(bin | object), {names[0]} dashed"
        write_png(Path(args.tables), tables_figure(model, reference, names=names, title=title))
        print(f"likelihood tables -> {args.tables}")


def write_segments(output: Path, frames, results, settings: dict | None = None) -> None:
    """Per frame, a mask PNG per object and shelf and an overlay, in ``output/<frame>/``; last,
    where given, the ``settings`` that made them and the files written (``FRAME_SETTINGS``:
    the frame is complete). The files an earlier record lists and this frame does not write
    again (masks of other candidates) are removed: a frame's folder holds one run's output."""
    for frame, result in zip(frames, results, strict=True):
        folder = output / frame.name
        masks = result.full_masks()
        files = [f"{name}.png" for name in masks] + [f"{OVERLAY}.png"]
        earlier = recorded_files(recorded_settings(folder))
        try:
            folder.mkdir(exist_ok=True)
            (folder / FRAME_SETTINGS).unlink(missing_ok=True)
            for name in set(earlier) - set(files):
                (folder / name).unlink(missing_ok=True)
        except OSError as error:
            raise JaxsegError(f"cannot write {error.filename}: {error.strerror}") from None
        for name, mask in masks.items():
            write_png(folder / f"{name}.png", mask.astype("uint8") * 255)
        write_png(folder / f"{OVERLAY}.png", overlay_image(frame.color, masks, frame.masks))
        if settings is not None:
            record = {**settings, RECORDED_FILES: files}
            (folder / FRAME_SETTINGS).write_text(json.dumps(record, indent=1))


class Timing(NamedTuple):
    """How many frames a run segmented, and its seconds per frame of segmentation (after
    compiling) and of feature extraction."""

    frames: int
    segmentation: float
    features: float


def segment_in_chunks(
    args, model, handle: Callable, skip: Callable[[list[str]], set[str]] | None = None
) -> Timing:
    """Read, prepare and segment the selected frames ``SEGMENT_CHUNK`` at a time and hand each
    chunk's ``(prepared, results)`` to ``handle``: memory stays flat however many frames.
    ``skip`` gets the selected frames' names and returns those not to segment (each other
    frame's extra candidates are drawn as in a whole run). Frames with objects the model does
    not know are refused before any is read. The frames' warnings and the shelf tracking's
    report are printed at the end, also when a run stops on an error."""
    dataset = open_with_notes(args)
    indices = select_frames(dataset, args.frames)
    names = [dataset.frame_names[index] for index in indices]
    skipped = skip(names) if skip else set()
    positions = [place for place, name in enumerate(names) if name not in skipped]
    model.check_known(
        [dataset.frame_candidates(indices[place]) for place in positions],
        [names[place] for place in positions],
    )
    segmenter = variant_segmenter(args, model, [names[place] for place in positions])
    lacking, seconds, feature_seconds = FrameWarnings(), 0.0, 0.0
    try:
        with progress_bar(len(positions), f"segmenting {dataset.name}", args.quiet) as step:
            for start in range(0, len(positions), SEGMENT_CHUNK):
                chunk = positions[start : start + SEGMENT_CHUNK]
                frames = [dataset[indices[place]] for place in chunk]
                lacking.add(frames)
                prepared = with_extra_candidates(args, model, prepare(frames), chunk)
                results, per_frame = segment_timed(segmenter, prepared, step)
                handle(prepared, results)
                seconds += per_frame * len(frames)
                feature_seconds += prepared.feature_seconds_per_frame * len(frames)
    finally:
        lacking.print()
        print_refinement(dataset)
    count = max(len(positions), 1)
    return Timing(len(positions), seconds / count, feature_seconds / count)


def code_sha256() -> str:
    """SHA-256 of jaxseg's own source files (an edited or updated install makes other masks).

    >>> len(code_sha256())
    64
    """
    digest = hashlib.sha256()
    package = Path(__file__).parent
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def segment_settings(args) -> dict:
    """What decides a segment run's files: jaxseg's version and code, the model's contents, the
    data folder and every option but the output's and the display's."""
    ignored = {"run", "verb", "quiet", "force", "resume", "output", "model", "data"}
    options = {key: value for key, value in vars(args).items() if key not in ignored}
    if options.get("shelf_models"):
        options["shelf_models"] = str(Path(options["shelf_models"]).resolve())
    return {
        "jaxseg": __version__,
        "code_sha256": code_sha256(),
        "model_sha256": hashlib.sha256(Path(args.model).read_bytes()).hexdigest(),
        "data": str(resolve_data_path(args.data).resolve()),
        **dict(sorted(options.items())),
    }


def recorded_settings(folder: Path) -> dict | None:
    """What a frame's output folder records (settings and files written); None if it has no
    record (the frame is not complete) or the record cannot be read."""
    try:
        record = json.loads((folder / FRAME_SETTINGS).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return None
    return record if isinstance(record, dict) else None


def recorded_files(record: dict | None) -> list[str]:
    """The mask and overlay files a frame's record lists as written: none unless the record is
    jaxseg's (it names the code and the model that made the frame), and only names of the
    form ``<object>.png`` (never another file, never a path).

    >>> recorded_files({"code_sha256": "c", "model_sha256": "m", "files": ["a.png", "../b.png"]})
    ['a.png']
    """
    record = record or {}
    files = record.get(RECORDED_FILES)
    if not isinstance(files, list) or not {"code_sha256", "model_sha256"} <= set(record):
        return []
    return [
        name
        for name in files
        if isinstance(name, str) and name.endswith(".png") and SAFE_NAME.match(name[:-4])
    ]


def same_settings(made: dict | None, settings: dict) -> bool:
    """Whether a frame ``made`` with these settings is what ``settings`` would make: the frame
    selection only matters where extra candidates are drawn (by place in the selection), so
    a wider selection resumes the frames of a narrower one.

    >>> same_settings({"frames": "0-3", "seed": 0}, {"frames": "0-9", "seed": 0})
    True
    """
    if made is None:
        return False
    made = {key: value for key, value in made.items() if key != RECORDED_FILES}
    if settings.get("extra_candidates"):
        return made == settings
    return {**made, "frames": None} == {**settings, "frames": None}


def complete(folder: Path, record: dict | None, settings: dict) -> bool:
    """Whether ``folder``, recording ``record``, holds a frame made with ``settings``, every
    file it lists still there."""
    files = recorded_files(record)
    return (
        same_settings(record, settings)
        and bool(files)
        and all((folder / name).is_file() for name in files)
    )


def frames_to_skip(
    output: Path, settings: dict, resume: bool, force: bool
) -> Callable[[list[str]], set[str]]:
    """``segment_in_chunks``' ``skip`` for ``segment``: refuses, before any frame is read, a
    file where a frame's folder of masks goes, and (without ``force``) a frame folder that
    holds a frame of another data set of the same name; with ``resume``, the
    ``frames_written``."""

    def skip(names: list[str]) -> set[str]:
        blocked = [name for name in names if (output / name).exists()]
        blocked = [name for name in blocked if not (output / name).is_dir()]
        if blocked:
            raise JaxsegError(
                f"{output / blocked[0]} is a file, where the masks of frame {blocked[0]} go: "
                "move it away"
            )
        records = {name: recorded_settings(output / name) for name in names}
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
        return frames_written(output, records, settings) if resume else set()

    return skip


def frames_written(output: Path, records: dict[str, dict | None], settings: dict) -> set[str]:
    """The frames (names -> their ``recorded_settings``) that ``output`` holds complete and
    made with ``settings``."""
    done = {name for name, made in records.items() if complete(output / name, made, settings)}
    other = sum(name not in done and made is not None for name, made in records.items())
    again = (
        f"; {other} made with other settings or missing files are segmented again" if other else ""
    )
    print(
        f"resuming: {len(done)} of {len(records)} frames are in {output} already{again}",
        file=sys.stderr,
    )
    return done


def command_segment(args) -> None:
    """Masks and overlays, written chunk by chunk: the frames done are on disk if a run stops."""
    model = variant_model(args, load_model(args.model))
    output = Path(args.output)
    args = with_data_found(args)
    check_apart(Path(args.data), output, "-o")
    settings = segment_settings(args)
    written = []

    def write(prepared, results) -> None:
        for frame, result in zip(prepared.frames, results, strict=True):
            write_segments(output, [frame], [result], settings)
            written.append(frame.name)

    try:
        with output_folder(output, args.force, resuming=args.resume):
            timing = segment_in_chunks(
                args, model, write, skip=frames_to_skip(output, settings, args.resume, args.force)
            )
    except KeyboardInterrupt:
        if written:
            print(
                f"note: {counted(len(written), 'frame')} of this run are in {output}; the same "
                "command with --resume segments the others",
                file=sys.stderr,
            )
        raise
    per_frame = f" ({timing.segmentation * 1000:.1f} ms per frame)" if timing.frames else ""
    print(f"segmented {counted(timing.frames, 'frame')}{per_frame} -> {output}")


def print_evaluation(evaluation: Evaluation) -> None:
    print(f"{'object':<36} {'P':>6} {'R':>6} {'F0.5':>6} {'pairs':>5}")
    for name, row in sorted(evaluation.per_object.items()):
        print(f"{name:<36} {row.precision:6.3f} {row.recall:6.3f} {row.f05:6.3f} {row.n_pairs:5d}")
    total = evaluation.summary
    print(
        f"{'ALL (F0.5 of mean P, mean R)':<36} {total.precision:6.3f} {total.recall:6.3f} "
        f"{total.f05:6.3f} {total.n_pairs:5d}"
    )
    print(
        f"segmentation {evaluation.seconds_per_frame * 1000:.1f} ms per frame (all targets, after "
        f"compilation); features {evaluation.feature_seconds_per_frame * 1000:.1f} ms per frame"
    )


def command_evaluate(args) -> None:
    model = variant_model(args, load_model(args.model))
    if args.json:
        check_new_file(Path(args.json), args.force)
    pairs, unlabelled = [], []

    def score(prepared, results) -> None:
        pairs.extend(score_results(prepared.frames, results))
        unlabelled.extend(frame.name for frame in prepared.frames if frame.masks is None)

    timing = segment_in_chunks(args, model, score)
    if not pairs:
        raise JaxsegError("the selected frames have no labelled objects to score")
    if unlabelled:
        shown = ", ".join(unlabelled[:3]) + (", ..." if len(unlabelled) > 3 else "")
        print(
            f"note: {counted(len(unlabelled), 'selected frame')} without labels not scored "
            f"({shown})",
            file=sys.stderr,
        )
    evaluation = scored(pairs, timing.segmentation, timing.features)
    print_evaluation(evaluation)
    if args.json:
        Path(args.json).write_text(json.dumps(evaluation.to_json(), indent=1))


def command_demo(args) -> None:
    start = time.perf_counter()
    least = 2 * len(DEMO_CATALOGUE)
    if args.frames < least:
        raise JaxsegError(f"--frames must be at least {least}, so that training shows every object")
    output = Path(args.output)
    with output_folder(output, args.force):
        frames = generate_frames(args.frames, seed=args.seed)
        half = args.frames // 2
        prepared = prepare(frames)
        model = fit_model(frames[:half], prepared.features[:half], info={"data": "synthetic demo"})
        save_model(model, output / "model.json")
        test = prepared._replace(frames=frames[half:], features=prepared.features[half:])
        evaluation = evaluate(model, test)
        print(
            f"synthetic demo: {len(frames)} frames (seed {args.seed}), fit on {half}, tested on "
            f"{len(frames) - half}"
        )
        print_evaluation(evaluation)
        write_segments(output, test.frames, evaluation.results)
        (output / "evaluation.json").write_text(json.dumps(evaluation.to_json(), indent=1))
        print(
            f"overlays, masks, model.json and evaluation.json in {output}/ "
            f"({time.perf_counter() - start:.1f} s in all)"
        )


def validation_reporter(args) -> Callable:
    """``learn_parameters``' ``on_validation``: a line above the progress bar per validation."""
    where = "training frames, cross-validated" if args.val_frames is None else "validation frames"

    def report(step, best: bool) -> None:
        note = " (best so far)" if best else ""
        tqdm.write(f"step {step.step}: F0.5 {step.val_f05:.3f} on {where}{note}", file=sys.stderr)

    return report


def command_learn(args) -> None:
    output = Path(args.output)
    check_new_file(output, args.force)
    curve = output.with_suffix(".curve.png")
    check_new_file(curve, args.force)
    frozen = parse_names(args.freeze)
    config = LearnConfig(  # bad settings fail before any reading
        steps=args.steps,
        learning_rate=args.learning_rate,
        batch_size=args.batch_size,
        temperature=args.temperature,
        learn_trust=args.trust,
        frozen=frozen,
        l2=args.l2,
    )
    features = parse_features(args.features)  # before any frame is read
    init = load_model(args.init) if args.init else None
    if init is not None and args.features is not None:  # its parameters, the features asked
        init = dataclasses.replace(init, features=features)
    elif init is not None and init.features != FEATURES:
        chosen = ",".join(init.features)
        print(f"features of {args.init}: {chosen} (--features to choose)", file=sys.stderr)
    dataset = open_with_notes(args)
    train_indices = select_frames(dataset, args.frames)
    val_indices = None if args.val_frames is None else select_frames(dataset, args.val_frames)
    check_frames(
        [dataset.frame_names[i] for i in train_indices],
        None if val_indices is None else [dataset.frame_names[i] for i in val_indices],
    )
    train = load_indices(dataset, train_indices, args.quiet)
    val = None if val_indices is None else load_indices(dataset, val_indices, args.quiet)
    with progress_bar(args.steps, "learning", args.quiet, unit="step") as step:
        learned = learn_parameters(
            train,
            config,
            val=val,
            init=init,
            features=features,
            info={
                **training_info(args),
                "val_frames": args.val_frames,
                "init": args.init,
                "trust": args.trust,
                "frozen": list(frozen),
                "l2": args.l2,
                "learning_rate": args.learning_rate,
                "steps": args.steps,
                "batch_size": args.batch_size,
                "temperature": args.temperature,
            },
            progress=step,
            on_validation=None if args.quiet else validation_reporter(args),
            keep_on_interrupt=True,
        )
    model = learned.model
    save_model(model, output)
    write_png(curve, learning_curve_png(learned, title=str(args.data)))
    print_parameters(model.params, init.params if init else paper_params(), ("start", "learned"))
    print(
        f"kept step {learned.best_step} (best F0.5 on {learned.validation}: "
        f"{model.info['kept_f05']:.3f}); "
        f"stopped {learned.stopped}; {learned.seconds_per_step:.2f} s per step -> {output}, "
        f"learning curve {curve}"
    )
    if learned.interrupted:
        raise KeyboardInterrupt  # saved; the exit status still says it was stopped


def command_convert(args) -> None:
    dest = Path(args.dest)
    check_apart(resolve_data_path(args.data), dest, "DEST")
    check_dataset_folder(dest, args.force)
    dataset = open_with_notes(args)
    indices = select_frames(dataset, args.frames)
    with progress_bar(len(indices), f"converting {dataset.name}", args.quiet) as step:
        path = write_generic_dataset(
            (dataset[index] for index in indices),
            dest,
            name=dataset.name,
            notes=dataset.notes,
            overwrite=args.force,
            progress=step,
        )
    converted = f"{counted(len(indices), 'frame')} of {describe_dataset(dataset)}"
    print(f"converted {converted} -> {path} (generic)")


def command_show(args) -> None:
    output = Path(args.output)
    typed, args = args.data, with_data_found(args)
    check_apart(Path(args.data), output, "-o")
    with output_folder(output, args.force):
        prepared = load_selected(args, args.frames, args.quiet)
        with progress_bar(len(prepared.frames), "drawing", args.quiet) as step:
            for frame, features in zip(prepared.frames, prepared.features):
                picture = frame_figure(frame, features, title=f"{typed}: {frame.name}")
                write_png(output / f"{frame.name}.png", picture)
                step(1)
        print(f"drew {counted(len(prepared.frames), 'frame')} -> {output}/<frame>.png")


def command_benchmark(args) -> None:
    start = time.perf_counter()
    sizes = benchmark.parse_split_sizes(args.frames_per_split)
    benchmark.check_split_sizes(sizes)
    height, width = benchmark.parse_image_size(args.size)
    check_dataset_folder(Path(args.output), args.force)
    benchmark.generic_writer()  # fails before minutes of rendering where it is missing
    with progress_bar(sum(sizes.values()), "rendering", args.quiet) as step:
        output = benchmark.write_benchmark(
            args.output,
            seed=args.seed,
            frames_per_split=sizes,
            shape=(height, width),
            overwrite=args.force,
            progress=step,
        )
    counts = ", ".join(f"{split} {count}" for split, count in sizes.items())
    print(
        f"benchmark (seed {args.seed}, {width}x{height}): {counts} frames -> {output} "
        f"({time.perf_counter() - start:.0f} s)"
    )


def add_data_arguments(parser, frames_help: str) -> None:
    parser.add_argument(
        "data",
        help="a data set folder (its format is detected), or a folder "
        "name under $JAXSEG_DATA (default ../shared/data)",
    )
    parser.add_argument(
        "--frames", help=frames_help + "; or a split, e.g. lab-train or lab-test:0-24"
    )
    parser.add_argument(
        "--shelf-models",
        metavar="DIR",
        help="folder of bin models (default: apc2016-mit-bins next to DATA)",
    )
    parser.add_argument(
        "--refine-shelf",
        action=argparse.BooleanOptionalAction,
        help="refine the bin pose by ICP against the bin model (default: only where the data "
        "set marks the pose as an estimate or it evidently is one)",
    )


def add_seed(parser, seeded: str) -> None:
    """``--seed`` (0 to ``MAX_SEED``, default 0) of what is ``seeded``."""
    parser.add_argument(
        "--seed",
        type=whole_number(0, MAX_SEED),
        default=0,
        help=f"seed of {seeded} (default %(default)s)",
    )


def add_variant_arguments(parser) -> None:
    group = parser.add_argument_group("variant (defaults: the paper's configuration)")
    group.add_argument(
        "--labelling",
        choices=LABELLINGS,
        default="max_smooth",
        help="each pixel to the object of highest posterior (max) or smoothed posterior "
        "(max_smooth, the paper's), or a graph cut with uniform or depth-edge weights",
    )
    group.add_argument(
        "--selection",
        choices=SELECTIONS,
        default="max_smooth",
        help="per object keep all its pixels, its largest region, or the region holding its "
        "highest smoothed posterior (max_smooth, the paper's)",
    )
    group.add_argument("--no-convex", action="store_true", help="skip the convex hull")
    group.add_argument("--no-shrink", action="store_true", help="skip shrinking oversized segments")
    group.add_argument("--no-greedy", action="store_true", help="skip greedy relabelling")
    group.add_argument(
        "--features", help=f"use only these of the model's features ({','.join(FEATURES)})"
    )
    group.add_argument(
        "--extra-candidates",
        type=int,
        default=0,
        metavar="N",
        help="add N random known objects that are not in the frame to its candidates",
    )
    group.add_argument(
        "--posterior",
        choices=("likelihoods", "forest", "raw_forest"),
        default="likelihoods",
        help="per-pixel posteriors: the model's likelihoods and Bayes (default), a random "
        "forest per bin on HSV + the other features, or on raw RGB-D (the CRF baseline's)",
    )
    group.add_argument(
        "--forest-train",
        metavar="DATA[:FRAMES]",
        help="the forest's labelled training frames (default: those the model was fitted on)",
    )
    group.add_argument(
        "--forest-trees",
        type=whole_number(1),
        default=N_TREES,
        metavar="N",
        help="trees per forest (default %(default)s)",
    )
    group.add_argument(
        "--forest-leaf",
        type=whole_number(1),
        default=MIN_SAMPLES_LEAF,
        metavar="N",
        help="the forest's min_samples_leaf (default %(default)s)",
    )
    add_seed(group, "extra candidates and random forests")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="jaxseg", description=__doc__.splitlines()[0])
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--version", action="version", version=f"jaxseg {__version__}")
    quiet = argparse.ArgumentParser(add_help=False)  # -q after the verb too
    quiet.add_argument(
        "-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bars"
    )
    verbs = parser.add_subparsers(dest="verb", required=True)

    fit = verbs.add_parser("fit", parents=[quiet], help="learn likelihoods from labelled frames")
    add_data_arguments(fit, "training frames, e.g. 0-7 (default: all)")
    fit.add_argument("--features", help=f"comma-separated subset of {','.join(FEATURES)}")
    fit.add_argument("-o", "--output", required=True, metavar="MODEL")
    fit.add_argument("--force", action="store_true", help="overwrite MODEL")
    fit.set_defaults(run=command_fit)

    segment = verbs.add_parser("segment", parents=[quiet], help="write masks and overlays")
    segment.add_argument("model", help="a model file written by fit or learn")
    add_data_arguments(segment, "frames to segment, e.g. 8-14 (default: all)")
    segment.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    segment.add_argument("--force", action="store_true", help="write into a non-empty OUTDIR")
    segment.add_argument(
        "--resume",
        action="store_true",
        help="go on with a stopped run: skip the frames OUTDIR holds complete and made with "
        "the same jaxseg version, model, data and options (the --frames selection counts only "
        "with --extra-candidates)",
    )
    add_variant_arguments(segment)
    segment.set_defaults(run=command_segment)

    evaluation = verbs.add_parser(
        "evaluate", parents=[quiet], help="score against ground truth (SPEC section 5)"
    )
    evaluation.add_argument("model", help="a model file written by fit or learn")
    add_data_arguments(evaluation, "test frames, e.g. 8-14 (default: all)")
    evaluation.add_argument("--json", metavar="FILE", help="also write the scores as JSON")
    evaluation.add_argument("--force", action="store_true", help="overwrite the JSON file")
    add_variant_arguments(evaluation)
    evaluation.set_defaults(run=command_evaluate)

    demo = verbs.add_parser(
        "demo", parents=[quiet], help="generate synthetic frames, fit, segment, evaluate"
    )
    demo.add_argument(
        "-o",
        "--output",
        default="jaxseg-demo",
        metavar="OUTDIR",
        help="where to write (default %(default)s)",
    )
    demo.add_argument(
        "--frames",
        type=int,
        default=24,
        help="frames to generate, half to train on (default %(default)s)",
    )
    add_seed(demo, "the synthetic frames")
    demo.add_argument("--force", action="store_true", help="write into a non-empty OUTDIR")
    demo.set_defaults(run=command_demo)

    learning = verbs.add_parser(
        "learn", parents=[quiet], help="learn the parameters by gradient descent on F0.5"
    )
    add_data_arguments(learning, "training frames, e.g. 0-7 (default: all)")
    learning.add_argument("--val-frames", help="validation frames for early stopping, e.g. 6-7")
    learning.add_argument(
        "--init",
        metavar="MODEL",
        help="start from this model's parameters (and its features, unless --features)",
    )
    learning.add_argument("--features", help=f"comma-separated subset of {','.join(FEATURES)}")
    learning.add_argument(
        "--steps", type=int, default=150, help="at most this many steps (default %(default)s)"
    )
    learning.add_argument(
        "--batch-size", type=int, default=BATCH_SIZE, help="frames per step (default %(default)s)"
    )
    learning.add_argument(
        "--learning-rate", type=float, default=0.05, help="Adam's step size (default %(default)s)"
    )
    learning.add_argument(
        "--temperature",
        type=float,
        default=TEMPERATURE,
        help="softness of the labelling softmax (default %(default)s)",
    )
    learning.add_argument(
        "--l2",
        type=float,
        default=0.0,
        metavar="WEIGHT",
        help="pull the parameters towards their starting values: WEIGHT times their squared "
        "distance (unconstrained) is added to the loss (default 0)",
    )
    learning.add_argument(
        "--trust", action="store_true", help="also learn a trust exponent per feature"
    )
    learning.add_argument(
        "--freeze",
        metavar="NAMES",
        help="comma-separated parameters that keep their starting values, e.g. "
        "sigma_hue,sigma_achromatic (names as the printed table gives them)",
    )
    learning.add_argument("-o", "--output", required=True, metavar="MODEL")
    learning.add_argument("--force", action="store_true", help="overwrite MODEL and its curve")
    learning.set_defaults(run=command_learn)

    convert = verbs.add_parser(
        "convert", parents=[quiet], help="write a data set in the generic format"
    )
    add_data_arguments(convert, "frames to convert, e.g. 0-1 (default: all)")
    convert.add_argument("dest", metavar="DEST", help="the generic data set folder to write")
    convert.add_argument("--force", action="store_true", help="replace DEST's data set")
    convert.set_defaults(run=command_convert)

    show = verbs.add_parser(
        "show", parents=[quiet], help="draw each frame's inputs and six feature images"
    )
    add_data_arguments(show, "frames to draw, e.g. 0 (default: all)")
    show.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    show.add_argument("--force", action="store_true", help="write into a non-empty OUTDIR")
    show.set_defaults(run=command_show)

    info = verbs.add_parser(
        "info", help="what a model file holds: objects, features, how it was made, parameters"
    )
    info.add_argument("model", help="a model file written by fit or learn")
    info.add_argument(
        "--tables", metavar="PNG", help="also draw each object's likelihood tables, both ways"
    )
    info.add_argument("--force", action="store_true", help="overwrite PNG")
    info.add_argument(
        "--against",
        metavar="MODEL",
        help="compare the parameters with this model's (default: the paper's)",
    )
    info.set_defaults(run=command_info)

    bench = verbs.add_parser(
        "benchmark",
        parents=[quiet],
        help="write the synthetic warehouse benchmark (lab / venue lighting)",
    )
    bench.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    add_seed(bench, "the synthetic frames")
    bench.add_argument(
        "--frames-per-split",
        default=",".join(str(count) for count in benchmark.DEFAULT_FRAMES.values()),
        metavar="N|TRAIN,TEST,VENUE",
        help=f"frames of {', '.join(benchmark.SPLITS)} (default %(default)s)",
    )
    bench.add_argument("--size", default="640x480", help="WIDTHxHEIGHT (default %(default)s)")
    bench.add_argument("--force", action="store_true", help="replace a data set in OUTDIR")
    bench.set_defaults(run=command_benchmark)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        args.run(args)
    except JaxsegError as error:
        print(f"jaxseg: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        terminated = signal.SIGTERM in STOP_SIGNALS
        print(f"jaxseg: {'terminated' if terminated else 'interrupted'}", file=sys.stderr)
        return TERMINATED if terminated else INTERRUPTED
    except BrokenPipeError:  # stdout's reader went away (``jaxseg info MODEL | head``)
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # for the exit's flush
        return BROKEN_PIPE
    return 0


def compilation_cache_dir(environ: Mapping[str, str]) -> Path | None:
    """Where the command keeps compiled XLA programs between runs: ``$JAXSEG_CACHE`` ("off":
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
    its compiles (``jaxseg learn`` 10 steps on binB: 29 s -> 14 s, measured). A folder that
    cannot be made is warned about, and the run goes on without a cache."""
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
    jax.config.update("jax_compilation_cache_dir", str(folder))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.2)
    jax.config.update("jax_compilation_cache_max_size", CACHE_MAX_BYTES)


def run() -> None:
    """The ``jaxseg`` command: exits with ``main``'s status. SIGTERM stops it as Ctrl-C does (its
    clean-ups run: a failed ``segment`` leaves no empty folder). After either the process ends
    at once (``os._exit``, once ``main``'s clean-ups have run): XLA's compiler threads may still
    be busy, and the interpreter's shutdown then crashed (a segmentation fault in 2 of 8
    interrupts during a compile, measured). Compiled programs are cached between runs
    (``compilation_cache_dir``)."""
    use_compilation_cache(compilation_cache_dir(os.environ))
    handle_stop_signals()
    status = main()
    if status in (INTERRUPTED, TERMINATED):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)
