"""Data set readers: ``read_dataset`` detects a folder's format and returns a lazy sequence of
frames, their bin pose as given (the shelf stage, ``jaxseg.shelf``, fits and refines it)."""

from __future__ import annotations

import itertools
import os
import re
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Protocol

from ..checks import bounded_int, counted, printable, shown
from ..constants import MAX_DATASET_FRAMES
from ..errors import DataError, JaxsegError
from ..frame import Frame
from .bop import BopScene as BopScene
from .bop import is_bop_scene
from .generic import DATASET_FILE, GenericDataset, is_generic_dataset
from .generic import write_generic_dataset as write_generic_dataset
from .mit import MitScene as MitScene
from .mit import is_mit_scene
from .rbo import RboFolder as RboFolder
from .rbo import rbo_format


class Dataset(Protocol):
    """A sequence of frames loaded on demand; ``frame_names`` gives their order; ``notes`` are
    warnings about what the data cannot provide (the CLI prints them once). A data set opened by
    ``jaxseg.open_dataset`` also has ``shelf_report`` (see ``jaxseg.shelf``)."""

    name: str
    format: str
    frame_names: tuple[str, ...]
    notes: tuple[str, ...]

    def __len__(self) -> int: ...

    def __getitem__(self, index: int) -> Frame: ...

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        """The frame's candidate objects, read without its images."""
        ...


DATA_ENV = "JAXSEG_DATA"
FRAME_RANGE = re.compile(r"\s*([0-9]+)\s*(?:-\s*([0-9]+)\s*)?")  # "8" or "0-7", ASCII digits


def data_root() -> Path:
    """The folder of shared real data sets: ``$JAXSEG_DATA``, else ``../shared/data`` seen from
    the current folder, else from the source checkout."""
    if os.environ.get(DATA_ENV):
        return Path(os.environ[DATA_ENV])
    beside_checkout = Path(__file__).resolve().parents[2].parent / "shared" / "data"
    here = Path("..") / "shared" / "data"
    return here if here.is_dir() or not beside_checkout.is_dir() else beside_checkout


def resolve_data_path(path: str | Path) -> Path:
    """``path`` itself if it is a folder, else the folder of that name under ``data_root()``."""
    path = Path(path)
    if path.is_dir():
        return path
    root = data_root()
    if not path.is_absolute() and (root / path).is_dir():
        return root / path
    if path.exists():
        raise DataError(f"{path} is a file, not a data set folder")
    if path.is_absolute() or not root.is_dir():
        where = "" if path.is_absolute() else f" (nor ${DATA_ENV}: {root} is no folder)"
        raise DataError(f"no data set folder {path}{where}")
    return _missing_data_set(path, root)


def _missing_data_set(path: Path, root: Path):
    """The error for a relative name found neither here nor under ``root``: the closest
    names of ``root``'s folders, if any is close."""
    import difflib

    try:
        names = sorted(entry.name for entry in root.iterdir() if entry.is_dir())
    except OSError:
        names = []
    lower = {name.lower(): name for name in names}  # binb is binB, not bins
    close = difflib.get_close_matches(str(path).lower(), list(lower), n=1, cutoff=0.6)
    hint = f"; did you mean {lower[close[0]]}?" if close else ""
    raise DataError(f"no data set folder {path} here or in {root} (${DATA_ENV}){hint}")


def read_dataset(path: str | Path, *, shelf_models: str | Path | None = None) -> Dataset:
    """Read a data set folder, detecting its format; the shelf stage is not run (for frames
    with a fitted bin box and a refined pose, use ``jaxseg.open_dataset``).

    Args:
      path: the folder (a generic data set, a MIT-Princeton scene, an RBO 2015 or 2016 folder:
        see ``KNOWN_FORMATS``), or a folder name under ``data_root()``.
      shelf_models: folder of bin models, for formats that need them.
    """
    path = resolve_data_path(path)
    if is_generic_dataset(path):
        return GenericDataset(path)
    if is_mit_scene(path):
        return MitScene(path, shelf_models=shelf_models)
    if rbo_format(path):
        return RboFolder(path)
    if is_bop_scene(path):
        return BopScene(path)
    if (path / DATASET_FILE).is_file():  # a damaged one: GenericDataset names the problem
        return GenericDataset(path)
    raise DataError(f"{path}: unknown data set format; {_import_hint(path)}")


KNOWN_FORMATS = (
    "jaxseg generic (dataset.json), MIT-Princeton scene (cam.info.txt), "
    "RBO 2015 (*_bin_A.jpg + .pbm [+ .pkl]), RBO 2016 (*_bin_a.jpg + .pbm + .pkl), "
    "BOP scene (scene_camera.json + scene_gt.json + rgb/)"
)


IMPORT_HINT = (
    "jaxseg import DEST --color FOLDER --depth FOLDER --depth-scale M_PER_UNIT "
    "--intrinsics FILE|FX,FY,CX,CY [--bin-box W,H,D --camera-pose JSON] [--labels PATTERN]"
)


def _import_hint(path: Path) -> str:
    """What reads a folder of no known format: the known formats, and for a folder of images
    the ``jaxseg import`` command that makes a data set of them (docs/own-frames.md)."""
    suffixes = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm", ".npy")
    try:  # a look at the first thousand entries: a folder of millions must not take long
        entries = itertools.islice(path.rglob("*"), 1000)
        images = any(entry.suffix.lower() in suffixes for entry in entries)
    except OSError:
        images = False
    make = "images of your own" if images else "a folder of your own colour and depth images"
    return (
        f"known formats: {KNOWN_FORMATS}; for {make}, make a data set with `{IMPORT_HINT}` "
        "(docs/own-frames.md), then give DEST"
    )


def describe_dataset(dataset: Dataset) -> str:
    """One line: name, format and frame count."""
    return f"{printable(dataset.name)} ({dataset.format}, {counted(len(dataset), 'frame')})"


def select_frames(dataset: Dataset, text: str | None) -> list[int]:
    """Frame indices of a data set from a selection ("0-7", "8,10,12"; None: all), the name of
    one of its splits (a generic data set's ``splits``, e.g. "lab-train"), or a selection within
    a split ("lab-test:0-24": the split's first 25 frames).

    >>> select_frames(["a", "b", "c"], "1-2")
    [1, 2]
    """
    if text is not None:
        _check_text(text)
    splits = getattr(dataset, "splits", {})
    split, colon, within = (text or "").partition(":")
    if split in splits:
        if not colon and _reads_as_frames(text, len(dataset)):
            raise DataError(
                f"{text!r} is both a split and a frame selection of {dataset.name}: rename the "
                f"split, or select its frames as {text}:0-{len(splits[split]) - 1}"
            )
        if colon and not within:
            raise DataError(f"frame selection {text!r} names no frames after the colon")
        index = {name: i for i, name in enumerate(dataset.frame_names)}
        members = [index[name] for name in splits[split]]
        chosen = parse_frame_selection(within or None, len(members), what=f"split {split!r}")
        return [members[i] for i in chosen]
    try:
        return parse_frame_selection(text, len(dataset))
    except DataError as error:
        if splits:
            raise DataError(f"{error}; or name a split: {', '.join(splits)}") from None
        if any(character.isalpha() for character in text or ""):
            raise DataError(f"{error} (this data set has no named splits)") from None
        raise


def _reads_as_frames(text: str, count: int) -> bool:
    try:
        parse_frame_selection(text, count)
    except DataError:
        return False
    return True


def parse_frame_selection(text: str | None, count: int, what: str = "the data set") -> list[int]:
    """Frame indices from "0-7", "8,10,12" or "0-3,9" (None: all), checked against ``count``
    (the frames of ``what``, for the message).

    >>> parse_frame_selection("0-2,5", 8)
    [0, 1, 2, 5]
    """
    if (
        isinstance(count, bool)
        or not isinstance(count, int)
        or not 0 <= count <= MAX_DATASET_FRAMES
    ):
        raise DataError(
            f"{what}: a frame count must be a whole number from 0 to {MAX_DATASET_FRAMES}, "
            f"not {shown(count, quote=True)}"
        )
    if text is None:
        return list(range(count))
    _check_text(text)
    indices: list[int] = []
    for part in text.split(","):
        match = FRAME_RANGE.fullmatch(part)
        first = _frame_number(match[1], count) if match else 0
        last = _frame_number(match[2] or match[1], count) if match else -1
        if last < first:
            raise DataError(
                f"bad frame selection {shown(text, 40, quote=True)}: use forms like 0-7 or 8,10,12"
            )
        if last >= count:  # before the range is built: 0-99999999999 must not fill memory
            raise DataError(
                f"frame {max(first, count)} is out of range: {what} has frames 0-{count - 1}"
            )
        indices.extend(range(first, last + 1))
    if len(set(indices)) != len(indices):
        raise DataError(f"frame selection {shown(text, 40, quote=True)} lists a frame twice")
    return indices


def _frame_number(digits: str, count: int) -> int:
    """The frame number ``digits`` say, ``count`` for any number beyond the last frame (a
    5000-digit one included)."""
    try:
        return bounded_int(digits, "frame", 0, count)
    except JaxsegError:
        return count


def _check_text(text) -> None:
    """A selection is text (None selects everything)."""
    if not isinstance(text, str):
        raise DataError(
            f"a frame selection must be text such as 0-7, not {shown(text, quote=True)}"
        )


def frames_without_labels(dataset: Dataset, indices: Sequence[int]) -> list[str]:
    """The names of the frames ``indices`` that have no labels, asked of the reader without
    reading images where it can tell (``frame_labelled``), else by reading the frame."""
    labelled = getattr(dataset, "frame_labelled", None)
    return [
        dataset.frame_names[index]
        for index in indices
        if not (labelled(index) if labelled is not None else dataset[index].masks is not None)
    ]


def load_frames(
    dataset: Dataset, indices: Sequence[int], progress: Callable[[int], None] | None = None
) -> list[Frame]:
    """The frames ``indices`` of an open data set (``progress(1)`` called per frame)."""
    frames = []
    for index in indices:
        frames.append(dataset[index])
        if progress is not None:
            progress(1)
    return frames
