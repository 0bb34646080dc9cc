"""A segmented frame's folder: its masks, overlay and ``settings.json`` record of what made them,
and which frames a folder already holds complete (what a resumed run skips)."""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..checks import OVERLAY, SAFE_NAME
from ..errors import JaxsegError
from ..files import JSON, MODEL, png_bytes, read_bytes, read_json, write_bytes
from ..frame import SHELF, Frame
from ..io import resolve_data_path
from ..pipeline import Segmented
from ..version import __version__
from ..viz.overlay import error_image, overlay_image

FRAME_SETTINGS = "settings.json"  # in a frame's output folder, written last: what made it
RECORDED_FILES = "files"  # the key of FRAME_SETTINGS that lists the files written
POSTERIORS = "posteriors.npz"  # a frame's smoothed posteriors (segment --posteriors)
POSTERIOR_SCALE = 65535  # posteriors are stored as round(p * POSTERIOR_SCALE) in uint16


MASK_FILES = ("objects", "labels", "both")  # a mask PNG per object, the label image, or both
LABELS = "_labels.png"  # a frame's label image (no object name starts with "_")


@dataclasses.dataclass(frozen=True)
class FileOptions:
    """What a frame's folder holds: the ``settings`` record (None: none, the frame is not
    marked complete); ``masks``: a mask PNG per object and the shelf ("objects"), one label
    image ``LABELS`` ("labels") or both; the overlay (unless ``overlay`` is False) in
    ``colors`` (object -> RGB: ``object_colors`` of the model's objects, the same in every
    frame) with the ``error_map`` beside it (labelled frames); the ``posteriors`` (results
    that kept them). ``objects``: the model's objects, whose places the label image holds."""

    settings: Mapping | None = None
    colors: Mapping[str, tuple[int, int, int]] | None = None
    error_map: bool = False
    posteriors: bool = False
    masks: str = "objects"
    overlay: bool = True
    objects: tuple[str, ...] = ()

    def __post_init__(self):
        if self.masks not in MASK_FILES:
            raise JaxsegError(f"unknown mask files {self.masks!r}; choose from {MASK_FILES}")


def frame_files(frame: Frame, result: Segmented, options: FileOptions) -> dict[str, bytes]:
    """A segmented frame's files by name, in the order they are written: a mask PNG per object
    and the shelf and/or the label image, the overlay, the posteriors where asked, and last the
    record (where ``options`` has settings) listing the others. A local run and a cluster's
    worker both make a frame's files here."""
    masks = result.full_masks()
    files = {}
    if options.masks != "labels":
        for name, mask in masks.items():
            files[f"{name}.png"] = png_bytes(mask.astype("uint8") * 255, f"{name}.png")
    if options.masks != "objects":
        labels = label_image(masks, options.objects or tuple(masks))
        files[LABELS] = png_bytes(labels, LABELS)  # OpenCV's default: its fastest level here
    if options.overlay:
        picture = frame_overlay(frame, masks, colors=options.colors, error_map=options.error_map)
        files[f"{OVERLAY}.png"] = png_bytes(picture, f"{OVERLAY}.png")
    if options.posteriors:
        files[POSTERIORS] = posterior_file(result)
    if options.settings is not None:
        record = {**options.settings, RECORDED_FILES: list(files)}
        files[FRAME_SETTINGS] = json.dumps(record, indent=1).encode("utf-8")
    return files


def label_image(masks: Mapping[str, np.ndarray], objects: Sequence[str]) -> np.ndarray:
    """One image of a frame's segments: each pixel the place (1, 2, ...) of its object among
    ``objects`` with the shelf left out, 0 where no segment is (the shelf, or nothing); where
    segments overlap, the object listed first. uint8, or uint16 beyond 255 objects.

    >>> masks = {"shelf": np.array([[1, 0, 0]], bool), "b": np.array([[0, 1, 1]], bool),
    ...          "a": np.array([[0, 0, 1]], bool)}
    >>> label_image(masks, ("shelf", "a", "b")).tolist()
    [[0, 2, 1]]
    """
    order = [name for name in objects if name != SHELF]
    shape = next(iter(masks.values())).shape
    labels = np.zeros(shape, np.uint8 if len(order) < 256 else np.uint16)
    for place in range(len(order), 0, -1):  # the first listed last: it wins an overlap
        mask = masks.get(order[place - 1])
        if mask is not None:
            np.copyto(labels, labels.dtype.type(place), where=mask)
    return labels


def write_frame(output: Path, name: str, files: Mapping[str, bytes]) -> None:
    """Write a frame's ``files`` (``frame_files``) into ``output/<name>/``: first the old
    record goes (the frame is incomplete until the new one is in) with the files it listed
    that are not written again (a frame's folder holds one run's output), then the images, the
    record last. Only names ``frame_files`` gives are written, never a path."""
    folder = check_frame_folder(Path(output) / name)
    strange = [file for file in files if not is_frame_file(file) and file != FRAME_SETTINGS]
    if strange:
        raise JaxsegError(f"{strange[0]!r} is not a name of a frame's file (frame {name})")
    images = {file: data for file, data in files.items() if file != FRAME_SETTINGS}
    earlier = recorded_files(recorded_settings(folder))
    try:
        folder.mkdir(exist_ok=True)
        (folder / FRAME_SETTINGS).unlink(missing_ok=True)  # a link: the link goes
        for file in set(earlier) - set(images):
            (folder / file).unlink(missing_ok=True)
    except OSError as error:
        raise JaxsegError(f"cannot write {error.filename}: {error.strerror}") from None
    for file, data in images.items():
        write_bytes(folder / file, data)
    if FRAME_SETTINGS in files:
        write_bytes(folder / FRAME_SETTINGS, files[FRAME_SETTINGS])


def is_frame_file(file: str) -> bool:
    """Whether ``file`` is a name ``frame_files`` gives a frame's image or posteriors: a PNG of
    a safe name, ``LABELS`` or ``POSTERIORS``.

    >>> is_frame_file("a.png"), is_frame_file("../b.png"), is_frame_file(POSTERIORS)
    (True, False, True)
    """
    if file in (POSTERIORS, LABELS):
        return True
    return file.endswith(".png") and bool(SAFE_NAME.fullmatch(file[:-4]))


def write_segments(
    output: Path,
    frames: Sequence[Frame],
    results: Sequence[Segmented],
    settings: dict | None = None,
    *,
    colors: Mapping[str, tuple[int, int, int]] | None = None,
    error_map: bool = False,
    posteriors: bool = False,
) -> None:
    """Per frame, its files (``frame_files``: masks, overlay, posteriors, the ``settings``
    record last) written into ``output/<frame>/`` (``write_frame``)."""
    options = FileOptions(settings, colors, error_map, posteriors)
    for frame, result in zip(frames, results, strict=True):
        write_frame(Path(output), frame.name, frame_files(frame, result, options))


def frame_overlay(frame: Frame, masks, *, colors=None, error_map: bool = False) -> np.ndarray:
    """The overlay of a frame's full-size ``masks`` with its legend; with ``error_map`` and
    labels, its error map beside it."""
    picture = overlay_image(frame.color, masks, frame.masks, colors=colors, legend=True)
    if not error_map or frame.masks is None:
        return picture
    errors = error_image(frame.color, masks, frame.masks, legend=True)
    height = max(picture.shape[0], errors.shape[0])
    pad = [np.pad(p, ((0, height - p.shape[0]), (0, 0), (0, 0))) for p in (picture, errors)]
    return np.concatenate(pad, axis=1)


def posterior_file(result: Segmented) -> bytes:
    """A compressed ``.npz``: per object (the shelf first, then the candidates) its smoothed
    posterior, frame-sized uint16, ``round(p * POSTERIOR_SCALE)``; outside the bin's crop the
    shelf's is 1 and the objects' 0."""
    if result.smoothed is None:
        raise JaxsegError("writing posteriors needs a Segmenter(keep_posteriors=True)")
    top, left, bottom, right = result.features.crop
    arrays = {}
    for name, plane in zip(result.segments, result.smoothed, strict=True):
        full = np.full(result.features.frame_shape, 1.0 if name == SHELF else 0.0, np.float32)
        full[top:bottom, left:right] = plane
        arrays[name] = np.round(np.clip(full, 0, 1) * POSTERIOR_SCALE).astype(np.uint16)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **arrays)
    return buffer.getvalue()


def check_frame_folder(folder: Path) -> Path:
    """``folder``, a frame's folder in an output folder, unless it is a symbolic link or a
    file: jaxseg neither reads a record through a link nor deletes or writes through one.

    >>> check_frame_folder(Path("/nowhere/frame-1")).name
    'frame-1'
    """
    if folder.is_symlink():
        raise JaxsegError(
            f"{folder} is a symbolic link, where the masks of frame {folder.name} go: jaxseg "
            "does not write through links; remove it"
        )
    if folder.exists() and not folder.is_dir():
        raise JaxsegError(
            f"{folder} is a file, where the masks of frame {folder.name} go: move it away"
        )
    return folder


def code_sha256() -> str:
    """SHA-256 of jaxseg's own source files (an edited or updated install makes other masks).

    >>> len(code_sha256())
    64
    """
    digest = hashlib.sha256()
    package = Path(__file__).parents[1]
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def segment_settings(model_path: str | Path, data: str | Path, options: Mapping) -> dict:
    """What decides a segment run's files: jaxseg's version and code, the contents of the model
    file ``model_path``, the data folder and the run's ``options`` (by name, each option that
    changes the masks: labelling, seed, frames, ...)."""
    options = dict(options)
    if options.get("shelf_models"):
        options["shelf_models"] = str(Path(options["shelf_models"]).resolve())
    return {
        "jaxseg": __version__,
        "code_sha256": code_sha256(),
        "model_sha256": hashlib.sha256(read_bytes(model_path, MODEL)).hexdigest(),
        "data": str(resolve_data_path(data).resolve()),
        **dict(sorted(options.items())),
    }


def recorded_settings(folder: Path) -> dict | None:
    """What a frame's output folder records (settings and files written); None if it has no
    record (the frame is not complete) or the record cannot be read (a link, a record that
    leads out of its folder, a named pipe: none)."""
    folder = Path(folder)
    if folder.is_symlink():
        return None
    try:
        record = read_json(folder / FRAME_SETTINGS, JSON, within=folder)
    except JaxsegError:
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
    return [name for name in files if isinstance(name, str) and is_frame_file(name)]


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
        and all(_regular(Path(folder) / name) for name in files)
    )


def _regular(path: Path) -> bool:
    """Whether ``path`` is a regular file, not a link to one."""
    return path.is_file() and not path.is_symlink()


def frame_records(output: Path, names: Sequence[str]) -> dict[str, dict | None]:
    """The ``recorded_settings`` of the frames ``names`` in ``output`` (None: no record)."""
    return {name: recorded_settings(Path(output) / name) for name in names}


def frames_written(output: Path, records: Mapping[str, dict | None], settings: dict) -> set[str]:
    """The frames (names -> their ``recorded_settings``) that ``output`` holds complete and
    made with ``settings``: those a resumed run skips."""
    return {name for name, made in records.items() if complete(Path(output) / name, made, settings)}
