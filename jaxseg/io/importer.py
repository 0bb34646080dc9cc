"""Importing a user's own frames: colour and depth files (globs or folders), intrinsics, the bin
and optional label masks become a generic data set (``import_frames``), which every command
reads. Each input is checked where it enters, and what the frames cannot give is said."""

from __future__ import annotations

import glob
import re
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import NamedTuple

import cv2
import numpy as np

from ..checks import check_name, counted, json_kind, shown
from ..errors import DataError
from ..files import read_image, read_json, read_rgb
from ..frame import Frame
from .generic import write_generic_dataset
from .generic.read import IMPLAUSIBLE_DEPTH_NOTE
from .rig import BinPlacement, Intrinsics, check_depth_scale
from .user_depth import estimated_bin, read_depth_file

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".ppm", ".pgm")  # what files.read_image reads
DEPTH_SUFFIXES = (".png", ".npy")
ROLE_WORDS = ("color", "colour", "rgb", "image", "depth")  # dropped from file names
_ROLE = re.compile(rf"(^|[._-])({'|'.join(ROLE_WORDS)})(?=$|[._-])", re.IGNORECASE)
NO_BIN_NOTE = (
    "no bin box: the whole image counts as the bin, and the features dist2shelf, height3d and "
    "height2d are missing (colour, edge and miss3d only); give the bin's box and pose for all six"
)


def list_files(spec: str | Path, suffixes: Sequence[str], what: str) -> list[Path]:
    """The files a folder holds (of ``suffixes``) or a glob pattern matches, sorted by name."""
    folder = Path(spec)
    if folder.is_dir():
        found = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in suffixes]
    else:
        found = [Path(p) for p in glob.glob(str(spec)) if Path(p).is_file()]
    if not found:
        raise DataError(f"{what}: no files match {str(spec)!r}")
    return sorted(found)


def frame_key(path: Path) -> str:
    """A file's frame name: its name without suffixes and role words (color, rgb, depth...).

    >>> frame_key(Path("frame-000003.color.png")), frame_key(Path("depth_0007.png"))
    ('frame-000003', '0007')
    """
    key = _ROLE.sub("", path.stem).strip("._-")
    return key or path.stem


def pair_files(
    colors: Sequence[Path], depths: Sequence[Path] | None, pairing: str = "stem"
) -> list[tuple[str, Path, Path | None]]:
    """(frame name, colour file, depth file) per frame: depth files paired with colour files by
    their names less role words (``pairing="stem"``) or by sorted order (``"order"``)."""
    if pairing not in ("stem", "order"):
        raise DataError(f"pairing must be 'stem' or 'order', not {pairing!r}")
    keys = [frame_key(path) for path in colors]
    _check_keys(keys, colors)
    if depths is None:
        return [(key, path, None) for key, path in zip(keys, colors)]
    if pairing == "order":
        if len(depths) != len(colors):
            extra = (colors if len(colors) > len(depths) else depths)[min(len(colors), len(depths))]
            raise DataError(
                f"{counted(len(colors), 'colour file')} but {counted(len(depths), 'depth file')}"
                f" to pair by order; the first unpaired: {extra}"
            )
        return [(key, c, d) for key, c, d in zip(keys, colors, depths)]
    by_key = {frame_key(path): path for path in depths}
    lonely_colour = [path for key, path in zip(keys, colors) if key not in by_key]
    lonely_depth = sorted(set(by_key) - set(keys))
    if lonely_colour or lonely_depth:
        parts = []
        if lonely_colour:
            parts.append(f"colour without depth: {_listed(lonely_colour)}")
        if lonely_depth:
            parts.append(f"depth without colour: {_listed([by_key[k] for k in lonely_depth])}")
        raise DataError(
            f"colour and depth files do not pair by name ({'; '.join(parts)}); name them alike "
            "(frame-0001.color.png, frame-0001.depth.png) or pair them by sorted order"
        )
    return [(key, path, by_key[key]) for key, path in zip(keys, colors)]


def _listed(paths: Sequence[Path], most: int = 3) -> str:
    names = ", ".join(str(path) for path in paths[:most])
    return names + (f" and {len(paths) - most} more" if len(paths) > most else "")


def _check_keys(keys: Sequence[str], colors: Sequence[Path]) -> None:
    seen: dict[str, Path] = {}
    for key, path in zip(keys, colors):
        try:
            check_name(key, "frame")
        except DataError as error:
            raise DataError(f"{path}: {error}") from None
        if key.lower() in seen:
            raise DataError(f"{seen[key.lower()]} and {path} make the same frame name {key!r}")
        seen[key.lower()] = path


class Labels(NamedTuple):
    """Label masks: ``pattern`` names a frame's files with ``{frame}`` and ``{object}`` (one
    PNG per object per frame; non-zero = the object), or with ``{frame}`` only (an instance
    PNG; ``values`` maps its pixel values to object names, 0 = none)."""

    pattern: str
    values: Mapping[int, str] | None = None


def read_label_values(path: str | Path) -> dict[int, str]:
    """A name map JSON: pixel value -> object name (``{"1": "book", "2": "cup"}``)."""
    return label_values(read_json(Path(path)), str(path))


def label_values(info, where: str) -> dict[int, str]:
    """Pixel value -> object name from a parsed name map (``where`` names it in errors)."""
    if not isinstance(info, dict) or not info:
        raise DataError(f"{where} must map pixel values to object names, not {json_kind(info)}")
    values = {}
    for key, name in info.items():
        if not (key.isascii() and key.isdigit() and len(key) < 6 and 0 < int(key) < 65536):
            raise DataError(
                f"{where}: {shown(key, quote=True)} is not a pixel value from 1 to 65535"
            )
        try:
            values[int(key)] = check_name(name, "object")
        except DataError as error:
            raise DataError(f"{where}: value {key}: {error}") from None
    return values


def check_labels(labels: Labels) -> Labels:
    if "{frame}" not in labels.pattern:
        raise DataError(f"label pattern {labels.pattern!r} needs {{frame}}")
    if ("{object}" in labels.pattern) == (labels.values is not None):
        raise DataError(
            f"label pattern {labels.pattern!r}: give {{object}} (a PNG per object) or a name map "
            "(an instance PNG per frame), not both or neither"
        )
    return labels


def label_files(labels: Labels, frame: str) -> dict[str, Path] | Path | None:
    """A frame's label files: object -> PNG, or its instance PNG; None when it has none."""
    if labels.values is not None:
        path = Path(labels.pattern.replace("{frame}", frame))
        return path if path.is_file() else None
    literal = labels.pattern.replace("{frame}", frame)
    head, _, tail = literal.partition("{object}")
    matcher = re.compile(re.escape(head) + r"([A-Za-z0-9][A-Za-z0-9_.+-]*)" + re.escape(tail))
    found = {}
    for name in sorted(glob.glob(glob.escape(head) + "*" + glob.escape(tail))):
        match = matcher.fullmatch(name)
        if match and Path(name).is_file():
            found[match[1]] = Path(name)
    return found or None


def read_labels(files, labels: Labels, shape: tuple[int, int]) -> dict[str, np.ndarray]:
    """Object -> bool mask from a frame's label files."""
    if isinstance(files, Path):
        image = read_image(files, cv2.IMREAD_UNCHANGED)
        image = image[..., 0] if image.ndim == 3 else image
        _check_shape(files, image, shape)
        unknown = sorted(set(np.unique(image).tolist()) - {0, *labels.values})
        if unknown:
            raise DataError(f"{files}: pixel value {unknown[0]} is not in the name map")
        return {name: image == value for value, name in labels.values.items()}
    masks = {}
    for obj, path in files.items():
        image = read_image(path, cv2.IMREAD_GRAYSCALE)
        _check_shape(path, image, shape)
        masks[obj] = image > 0
    return masks


def _check_shape(path: Path, image: np.ndarray, shape: tuple[int, int]) -> None:
    if image.shape[:2] != shape:
        raise DataError(
            f"{path}: a label of {image.shape[1]} x {image.shape[0]}, its colour image "
            f"{shape[1]} x {shape[0]}"
        )


class Imported(NamedTuple):
    """What ``import_frames`` wrote: the folder, its frame names, those with labels, and
    warnings about what the frames lack (``fit``, ``segment`` and ``evaluate`` say it again, per
    frame)."""

    folder: Path
    frames: tuple[str, ...]
    labelled: tuple[str, ...]
    notes: tuple[str, ...]


def import_frames(
    dest: str | Path,
    *,
    color: str | Path,
    depth: str | Path | None = None,
    depth_scale: float | None = None,
    intrinsics: np.ndarray | Intrinsics | None = None,
    bin: BinPlacement | None = None,
    labels: Labels | None = None,
    objects: Sequence[str] | None = None,
    pairing: str = "stem",
    name: str | None = None,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
    accept_implausible_depth: bool = False,
) -> Imported:
    """Make a generic data set at ``dest`` from a user's files.

    Args:
      color, depth: a folder of images or a glob pattern; depth registered to colour.
      depth_scale: metres per depth unit (0.001 for millimetre PNGs); needed with ``depth``
        (a camera file's scale, as BOP's, is used where this is None).
      intrinsics: the colour camera's 3x3 matrix, or ``read_intrinsics``'s ``Intrinsics``.
      bin: the bin's box and the camera's pose to it (``place_bin``); None: no bin, colour
        features only (a note says which features are lost).
      labels: label masks (``Labels``); frames without label files are unlabelled.
      objects: the objects in the bin (the candidates of every frame); default: every object
        the labels show. A candidate without a mask in a labelled frame is not in view.
      pairing: "stem" (colour and depth named alike) or "order" (sorted order).
      name, overwrite, progress: as ``write_generic_dataset``'s.
      accept_implausible_depth: keep depth that ``check_depth_plausible`` refuses (the data
        set records it in a note, and its reader does not check it again).
    """
    colors = list_files(color, IMAGE_SUFFIXES, "colour files")
    depths = None if depth is None else list_files(depth, DEPTH_SUFFIXES, "depth files")
    pairs = pair_files(colors, depths, pairing)
    if isinstance(intrinsics, np.ndarray):
        intrinsics = Intrinsics(intrinsics, {}, None)
    if depths is not None:
        scale = depth_scale if depth_scale is not None else getattr(intrinsics, "depth_scale", None)
        if scale is None:
            raise DataError("depth files need a depth scale (metres per unit: 0.001 for mm)")
        depth_scale = check_depth_scale(scale)
    if bin is not None and intrinsics is None:
        raise DataError("a bin box needs the camera's intrinsics")
    labels = None if labels is None else check_labels(labels)
    found = _disowned({key: label_files(labels, key) for key, _, _ in pairs}) if labels else {}
    if labels is not None and not any(found.values()):
        raise DataError(f"label pattern {labels.pattern!r} matches no file of any frame")
    candidates = _candidates(objects, found, labels)
    for key, _, _ in pairs if bin is not None else ():
        bin.bin_from_camera(key)  # every frame has its pose, before anything is written
    if bin is not None and bin.box is None:
        bin = estimated_bin(bin, pairs, depth_scale, intrinsics, accept_implausible_depth)
    notes = () if bin is not None else (NO_BIN_NOTE,)
    recorded = [*getattr(bin, "notes", ())]
    if accept_implausible_depth and depths is not None:
        recorded.append(IMPLAUSIBLE_DEPTH_NOTE)

    def frames() -> Iterator[Frame]:
        for key, color_path, depth_path in pairs:
            yield _frame(
                key,
                (color_path, depth_path),
                depth_scale,
                intrinsics,
                bin,
                found.get(key),
                labels,
                candidates,
                accept_implausible_depth,
            )

    labelled = tuple(key for key, _, _ in pairs if found.get(key))
    unlabelled = [key for key, _, _ in pairs if not found.get(key)]
    splits = {"labelled": list(labelled), "unlabelled": unlabelled}
    folder = write_generic_dataset(
        frames(),
        dest,
        name=name,
        splits={split: members for split, members in splits.items() if members},
        notes=recorded,
        overwrite=overwrite,
        progress=progress,
    )
    return Imported(folder, tuple(key for key, _, _ in pairs), labelled, (*notes, *recorded))


def _disowned(found: dict) -> dict:
    """Each label file to one frame: with frames ``a`` and ``a_b``, ``labels/a_b_cup.png``
    matches ``a``'s pattern too (object ``b_cup``); the longest frame name keeps it."""
    owner: dict[Path, str] = {}
    for key, files in found.items():
        for path in files.values() if isinstance(files, dict) else ():
            if path not in owner or len(key) > len(owner[path]):
                owner[path] = key
    kept = {}
    for key, files in found.items():
        if isinstance(files, dict):
            files = {obj: path for obj, path in files.items() if owner[path] == key} or None
        kept[key] = files
    return kept


def _candidates(objects, found: dict, labels: Labels | None) -> tuple[str, ...]:
    shown = set()
    for files in found.values():
        if isinstance(files, dict):
            shown.update(files)
    if labels is not None and labels.values is not None:
        shown.update(labels.values.values())
    if objects is None:
        if not shown:
            raise DataError("name the objects in the bin (there are no labels to find them in)")
        return tuple(sorted(shown))
    candidates = tuple(check_name(obj, "object") for obj in objects)
    unknown = sorted(shown - set(candidates))
    if unknown:
        raise DataError(f"the labels show {unknown[0]!r}, which is not among the objects named")
    return candidates


def _frame(key, paths, scale, intrinsics, bin, files, labels, candidates, accept):
    color_path, depth_path = paths
    color = read_rgb(color_path)
    shape = color.shape[:2]
    matrix = None
    if intrinsics is not None:
        image_id = int(key) if key.isdigit() else None
        matrix = intrinsics.for_frame(image_id, str(color_path))
        intrinsics.check_size(shape, color_path)
    geometry = None
    if bin is not None:
        geometry = (matrix, bin.bin_from_camera(key), bin.box, bin.mistaken(key))
    depth = None
    if depth_path is not None:
        depth = read_depth_file(depth_path, scale, shape, geometry, accept)
    masks = None
    if files:
        shown = read_labels(files, labels, shape)
        empty = np.zeros(shape, bool)
        masks = {obj: shown.get(obj, empty) for obj in candidates}
    geometry = {}
    if bin is not None:
        geometry = {
            "camera_pose": bin.bin_from_camera(key),
            "bin_pose": np.eye(4),
            "bin_box": bin.box,
            "pose_is_estimate": bin.pose_is_estimate,
        }
    return Frame(
        name=key,
        color=color,
        candidates=candidates,
        depth=depth,
        intrinsics=matrix,
        masks=masks,
        bin_mask=None if bin is not None else np.ones(shape, bool),
        **geometry,
    )
