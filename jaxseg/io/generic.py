"""The jaxseg generic data set format (version 1): a folder a robot team can write from its own
cameras, and that ``jaxseg convert`` writes from every supported format. data/FORMAT.md describes
it for people; this module reads (``GenericDataset``) and writes (``write_generic_dataset``) it.

Layout::

    dataset.json              {"format": "jaxseg-generic", "version": 1, "name": ...,
                               "frames": [names in order], "splits": {...}, "notes": [...]}
    frames/<name>/frame.json  candidates, geometry, labels; the files below by name
    frames/<name>/color.png   RGB
    frames/<name>/depth.npy   float32 metres, NaN = no depth (or depth.png: uint16 mm, 0 = none)
    frames/<name>/masks/<object>.png, bin_mask.png, shelf_mask.png   0 = no, anything else = yes
    frames/<name>/<feature>.npy   precomputed dist2shelf (mm), height3d, height2d (m), NaN = none

The writer stores everything losslessly (float depth as .npy, PNG images, JSON numbers written
with full precision), so a converted frame gives the same features as the original.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np

from ..errors import DataError
from ..files import umask_mode
from ..frame import PRECOMPUTED_KEYS, Frame
from ..geometry import BinBox, check_bin_box
from ..icp import reference_from_box, refine_frames
from ..names import check_name, clash
from ..overlay import write_png
from .mit import is_mit_scene, read_image
from .rbo import rbo_format, read_mask

FORMAT = "jaxseg-generic"
VERSION = 1
DATASET_FILE = "dataset.json"
FRAME_FILE = "frame.json"
FRAMES_DIR = "frames"


def is_generic_dataset(path: Path) -> bool:
    """Whether ``path`` holds a dataset.json of this format (any version)."""
    try:
        return json.loads((path / DATASET_FILE).read_text()).get("format") == FORMAT
    except (OSError, ValueError, AttributeError):
        return False


def _read_json(path: Path) -> dict:
    try:
        data = json.loads(path.read_text())
    except OSError as error:
        raise DataError(f"cannot read {path}: {error.strerror}") from None
    except json.JSONDecodeError as error:
        raise DataError(f"{path} is not valid JSON ({error.msg}, line {error.lineno})") from None
    except ValueError:
        raise DataError(f"{path} is not valid JSON") from None
    if not isinstance(data, dict):
        raise DataError(f"{path} must hold a JSON object")
    return data


def _file(folder: Path, relative: object, source: Path) -> Path:
    """A file named in a frame.json, which must stay inside the frame's folder."""
    if (
        not isinstance(relative, str)
        or Path(relative).is_absolute()
        or ".." in Path(relative).parts
    ):
        raise DataError(f"{source}: file {relative!r} must be a relative path inside the frame")
    return folder / relative


def read_depth(path: Path) -> np.ndarray:
    """Metres, NaN = none, from depth.npy (float metres, NaN = none) or depth.png (uint16 mm,
    0 = none)."""
    if path.suffix == ".png":
        raw = read_image(path, cv2.IMREAD_UNCHANGED)
        if raw.dtype != np.uint16 or raw.ndim != 2:
            raise DataError(f"{path}: a depth PNG must be single-channel 16-bit millimetres")
        return np.where(raw > 0, raw / 1000.0, np.nan).astype(np.float32)
    depth = read_array(path)
    if depth.dtype.kind != "f":
        raise DataError(
            f"{path} holds {depth.dtype}: depth.npy must be float metres (NaN = no depth); "
            "convert millimetres with depth.astype(np.float32) / 1000"
        )
    return np.where(depth > 0, depth, np.nan).astype(np.float32)


def read_array(path: Path) -> np.ndarray:
    """A numeric .npy array (never pickled objects)."""
    try:
        array = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise DataError(f"missing file {path}") from None
    except (OSError, ValueError, EOFError) as error:
        raise DataError(f"cannot read {path}: {error}") from None
    if array.dtype.kind not in "biuf":
        raise DataError(f"{path} holds {array.dtype}, not numbers")
    return array


def _matrix(value, shape, what: str, source: Path) -> np.ndarray | None:
    if value is None:
        return None
    try:
        matrix = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(
            f"{source}: {what} must be a {shape[0]}x{shape[1]} list of numbers"
        ) from None
    if matrix.shape != shape:
        raise DataError(f"{source}: {what} has shape {matrix.shape}, expected {shape}")
    return matrix


def _bin_box(value, source: Path) -> BinBox | None:
    """The box, checked (``check_bin_box``)."""
    if value is None:
        return None
    try:
        if any(type(value[field]) not in (int, float) for field in BinBox._fields):
            raise TypeError  # true/false and "0.4" are not numbers
        box = BinBox(**{field: float(value[field]) for field in BinBox._fields})
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{source}: bin_box needs numbers {', '.join(BinBox._fields)}") from None
    return check_bin_box(box, str(source))


def _flag(info: dict, key: str, default: bool, source: Path) -> bool:
    """A JSON true/false entry (absent: ``default``); anything else, "false" included, is an
    error."""
    value = info.get(key, default)
    if not isinstance(value, bool):
        raise DataError(f"{source}: {key} must be true or false (JSON), not {value!r}")
    return value


def _candidates(info: dict, source: Path) -> tuple[str, ...]:
    candidates = info.get("candidates")
    if not isinstance(candidates, list) or not all(isinstance(c, str) for c in candidates):
        raise DataError(f"{source}: 'candidates' must list object names")
    try:
        return tuple(check_name(name, "object") for name in candidates)
    except DataError as error:
        raise DataError(f"{source}: {error}") from None


def read_candidates(folder: Path) -> tuple[str, ...]:
    """A frame folder's candidate objects (frame.json only)."""
    return _candidates(_read_json(folder / FRAME_FILE), folder / FRAME_FILE)


def read_frame(folder: Path, name: str) -> Frame:
    """One frame folder (frame.json and the files it names)."""
    source = folder / FRAME_FILE
    info = _read_json(source)
    candidates = _candidates(info, source)
    if "color" not in info:
        raise DataError(f"{source}: needs 'color', the colour image's file")
    color = read_image(_file(folder, info["color"], source), cv2.IMREAD_COLOR)
    masks = info.get("masks")
    if masks is not None and not isinstance(masks, dict):
        raise DataError(f"{source}: masks must map object names to files")
    precomputed = info.get("precomputed") or {}
    if not isinstance(precomputed, dict):
        raise DataError(f"{source}: precomputed must map {', '.join(PRECOMPUTED_KEYS)} to files")

    def optional(key, read):
        return read(_file(folder, info[key], source)) if info.get(key) is not None else None

    return Frame(
        name=name,
        color=cv2.cvtColor(color, cv2.COLOR_BGR2RGB),
        candidates=candidates,
        depth=optional("depth", read_depth),
        intrinsics=_matrix(info.get("intrinsics"), (3, 3), "intrinsics", source),
        camera_pose=_matrix(info.get("world_from_camera"), (4, 4), "world_from_camera", source),
        bin_pose=_matrix(info.get("world_from_bin"), (4, 4), "world_from_bin", source),
        bin_box=_bin_box(info.get("bin_box"), source),
        masks=None
        if masks is None
        else {obj: read_mask(_file(folder, file, source)) for obj, file in masks.items()},
        fully_labelled=_flag(info, "fully_labelled", True, source),
        bin_mask=optional("bin_mask", read_mask),
        precomputed={
            key: read_array(_file(folder, file, source)) for key, file in precomputed.items()
        },
        shelf_mask=optional("shelf_mask", read_mask),
        pose_is_estimate=_flag(info, "pose_is_estimate", False, source),
    )


class GenericDataset:
    """A generic-format data set: frames in dataset.json's order, loaded on demand.

    Attributes:
      splits: split name -> frame names (e.g. "train", "test"), as the writer was given.
      notes: warnings its source carried (the CLI prints them once).
    """

    format = "generic"

    def __init__(self, path: str | Path, *, refine_shelf: bool | None = None):
        self.path = Path(path)
        self.refine_shelf = refine_shelf
        source = self.path / DATASET_FILE
        info = _read_json(source)
        if info.get("format") != FORMAT:
            raise DataError(f"{source} is not a {FORMAT} data set description")
        version = info.get("version")
        if type(version) is not int or version != VERSION:
            raise DataError(f"{source} is version {version!r}; this jaxseg reads version {VERSION}")
        frames = info.get("frames")
        if not isinstance(frames, list) or not frames:
            raise DataError(f"{source}: 'frames' must list at least one frame name")
        self.frame_names = tuple(check_name(name, "frame") for name in frames)
        if clash(self.frame_names):
            twice = " and ".join(map(repr, clash(self.frame_names)))
            raise DataError(
                f"{source} lists a frame twice (frames name folders; case aside): {twice}"
            )
        splits, notes = info.get("splits") or {}, info.get("notes") or []
        if not isinstance(splits, dict) or not all(isinstance(v, list) for v in splits.values()):
            raise DataError(f"{source}: 'splits' must map split names to lists of frame names")
        if not isinstance(notes, list) or not all(isinstance(note, str) for note in notes):
            raise DataError(f"{source}: 'notes' must be a list of strings")
        self.name = str(info.get("name") or self.path.name)
        self.splits = {str(key): tuple(value) for key, value in splits.items()}
        for split, members in self.splits.items():
            unknown = set(members) - set(self.frame_names)
            if unknown:
                raise DataError(f"{source}: split {split!r} names unknown frame {min(unknown)!r}")
        self.notes = tuple(str(note) for note in notes)

    def __len__(self) -> int:
        return len(self.frame_names)

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        return read_candidates(self.path / FRAMES_DIR / self.frame_names[index])

    def __getitem__(self, index: int) -> Frame:
        """The frame; its bin pose refined by ICP against its box when ``refine_shelf`` is True,
        or is None and the frame marks its pose as an estimate."""
        name = self.frame_names[index]
        frame = read_frame(self.path / FRAMES_DIR / name, name)
        refine = frame.pose_is_estimate if self.refine_shelf is None else self.refine_shelf
        if not refine:
            return frame
        if not frame.has_geometry or frame.depth is None:
            raise DataError(f"frame {name!r} has no depth and poses: its shelf cannot be refined")
        return refine_frames([frame], reference_from_box(frame.bin_box))[0][0]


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
        np.save(folder / "depth.npy", frame.depth.astype(np.float32), allow_pickle=False)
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
            np.save(folder / f"{key}.npy", np.asarray(image), allow_pickle=False)
    (folder / FRAME_FILE).write_text(json.dumps(_frame_json(frame, files), indent=1))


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
        (building / DATASET_FILE).write_text(json.dumps(description, indent=1))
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
