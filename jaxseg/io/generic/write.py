"""Writing the jaxseg generic data set format: ``write_generic_dataset`` stores frames losslessly
(float depth as .npy, PNG images, JSON numbers with full precision), so a converted frame gives
the same features as the original; a write builds beside its folder and moves into place.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np

from ...checks import check_name
from ...errors import DataError
from ...files import umask_mode, write_npy, write_png, write_text
from ...frame import Frame
from ..mit import is_mit_scene
from ..rbo import rbo_format
from .read import DATASET_FILE, FORMAT, FRAME_FILE, FRAMES_DIR, VERSION, is_generic_dataset


def _frame_json(frame: Frame, files: Mapping[str, object]) -> dict:
    def matrix(value):
        return None if value is None else np.asarray(value).tolist()

    box = frame.bin_box
    return {
        "candidates": list(frame.candidates),
        "intrinsics": matrix(frame.intrinsics),
        "world_from_camera": matrix(frame.camera_pose),
        "world_from_bin": matrix(frame.bin_pose),
        "bin_box": None
        if box is None
        else {key: float(value) for key, value in box._asdict().items()},
        "pose_is_estimate": frame.pose_is_estimate,
        "fully_labelled": frame.fully_labelled,
        **files,
    }


def write_frame(frame: Frame, folder: Path) -> None:
    """Write one frame into an empty ``folder`` (lossless)."""
    folder.mkdir(parents=True)
    files: dict[str, object] = {"color": "color.png"}
    write_png(folder / "color.png", frame.color)
    if frame.depth is not None:
        files["depth"] = "depth.npy"
        write_npy(folder / "depth.npy", frame.depth.astype(np.float32))
    for key in ("bin_mask", "shelf_mask"):
        if getattr(frame, key) is not None:
            files[key] = f"{key}.png"
            write_png(folder / f"{key}.png", getattr(frame, key).astype(np.uint8) * 255)
    if frame.masks is not None:
        (folder / "masks").mkdir()
        files["masks"] = {}
        for obj, mask in frame.masks.items():
            files["masks"][obj] = f"masks/{obj}.png"  # Frame checked the name
            write_png(folder / files["masks"][obj], mask.astype(np.uint8) * 255)
    if frame.precomputed:
        files["precomputed"] = {}
        for key, image in frame.precomputed.items():
            files["precomputed"][key] = f"{key}.npy"
            write_npy(folder / f"{key}.npy", np.asarray(image))
    write_text(folder / FRAME_FILE, json.dumps(_frame_json(frame, files), indent=1))


PARTIAL, OLD = "partial", "old"  # the hidden work folders of a write, beside its data set


def _work_prefix(folder: Path, kind: str) -> str:
    return f".{folder.name}.{kind}-"


def leftovers(folder: Path) -> list[Path]:
    """The work folders that writes to ``folder`` left beside it when killed (a kill leaves no
    time to remove them; they are never read as data)."""
    prefixes = tuple(_work_prefix(folder, kind) for kind in (PARTIAL, OLD))
    parent = folder.absolute().parent
    if not parent.is_dir():
        return []
    return sorted(entry for entry in parent.iterdir() if entry.name.startswith(prefixes))


def check_destination(folder: Path, overwrite: bool, option: str) -> None:
    """Raise ``DataError`` unless a generic data set can be written to ``folder``: a file
    there, a folder holding an MIT or RBO data set (the generic one would hide it) and,
    without ``overwrite`` (``option`` names it), a non-empty folder are refused."""
    if folder.exists() and not folder.is_dir():
        raise DataError(f"{folder} exists and is not a folder")
    if not folder.is_dir() or not any(folder.iterdir()):
        return
    generic = is_generic_dataset(folder)
    if not generic and (is_mit_scene(folder) or _holds_rbo(folder)):
        raise DataError(
            f"{folder} holds a data set of another format; a generic one written there would "
            "hide it: pick another folder"
        )
    if not overwrite:
        kind = "a generic data set" if generic else "not empty"
        raise DataError(f"{folder} is {kind}; pass {option} to replace it")


def _holds_rbo(folder: Path) -> bool:
    """Whether ``folder`` holds RBO frames (of one year or, damaged, of both)."""
    try:
        return rbo_format(folder) is not None
    except DataError:
        return True


def write_generic_dataset(
    frames: Iterable[Frame],
    folder: str | Path,
    *,
    name: str | None = None,
    splits: Mapping[str, Sequence[str]] | None = None,
    notes: Sequence[str] = (),
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Write frames as a generic-format data set; returns the folder.

    Args:
      frames: any iterable of frames (a generator is consumed once; frame names must be unique
        and usable as file names).
      folder: the data set folder. It is built beside ``folder`` and moved into place at the
        end, so an interruption never leaves half a data set. An existing data set there, or a
        non-empty folder of other files, is replaced (only its dataset.json and frames/) when
        ``overwrite`` is true and refused otherwise; an empty folder is used. A folder that
        holds an MIT or RBO data set is refused: the generic one would hide it.
      name: the data set's name (default: the folder's name).
      splits: split name -> frame names, e.g. {"train": [...], "test": [...]}.
      notes: warnings for its users (e.g. "colour features only"); readers print them.
      progress: called with 1 after each frame.

    >>> import jaxseg
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     path = write_generic_dataset(jaxseg.generate_frames(2, seed=1), Path(tmp) / "two")
    ...     print(jaxseg.open_dataset(path).frame_names)
    ('synthetic-1-0000', 'synthetic-1-0001')
    """
    if isinstance(notes, str) or not all(isinstance(note, str) for note in notes):
        raise DataError(f"notes must be a list of strings, not {notes!r}")
    if any(isinstance(members, str) for members in (splits or {}).values()):
        raise DataError("splits must map split names to lists of frame names, not to strings")
    folder = Path(folder)
    check_destination(folder, overwrite, "--force (overwrite=True)")
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        building = Path(tempfile.mkdtemp(dir=folder.parent, prefix=_work_prefix(folder, PARTIAL)))
        building.chmod(umask_mode(0o777))
    except OSError as error:
        raise DataError(f"cannot write into {folder.parent}: {error.strerror}") from None
    try:
        names, folders = [], set()  # frames name folders: case aside (macOS, Windows)
        for frame in frames:
            if frame.name.lower() in folders:
                raise DataError(f"two frames are named {frame.name!r} (case aside)")
            names.append(frame.name)
            folders.add(frame.name.lower())
            write_frame(frame, building / FRAMES_DIR / check_name(frame.name, "frame"))
            if progress is not None:
                progress(1)
        if not names:
            raise DataError("no frames to write")
        splits = {str(key): list(value) for key, value in (splits or {}).items()}
        for split, members in splits.items():
            unknown = [member for member in members if member not in names]
            if unknown:
                raise DataError(f"split {split!r} names frame {unknown[0]!r}, which is not written")
        description = {
            "format": FORMAT,
            "version": VERSION,
            "name": name or folder.name,
            "frames": names,
            "splits": splits,
            "notes": list(notes),
        }
        write_text(building / DATASET_FILE, json.dumps(description, indent=1))
        _install(building, folder)
    except OSError as error:
        raise DataError(f"cannot write {folder}: {error.strerror or error}") from None
    finally:
        shutil.rmtree(building, ignore_errors=True)
    return folder


def _install(building: Path, folder: Path) -> None:
    """Move the built data set into ``folder``: its entries replace same-named ones there (put
    back if a move fails)."""
    if not folder.exists():
        building.rename(folder)
        return
    old = Path(tempfile.mkdtemp(dir=folder.parent, prefix=_work_prefix(folder, OLD)))
    moved_out, moved_in = [], []
    try:
        for entry in (FRAMES_DIR, DATASET_FILE):
            if (folder / entry).exists():
                (folder / entry).rename(old / entry)
                moved_out.append(entry)
        for entry in (FRAMES_DIR, DATASET_FILE):
            (building / entry).rename(folder / entry)
            moved_in.append(entry)
    except OSError:
        for entry in moved_in:
            (folder / entry).rename(building / entry)
        for entry in moved_out:
            (old / entry).rename(folder / entry)
        raise
    finally:
        shutil.rmtree(old, ignore_errors=True)
