"""Every read and write of a file. Reads open regular files only, each kind within a size limit
(``MAX_BYTES``), JSON within ``MAX_JSON_DEPTH`` levels, images within ``MAX_IMAGE_PIXELS``
(checked from the header, before decoding), .npy arrays from a checked header; a data-set file
may have to resolve inside its folder (``within``). Writes are atomic and go to regular files or
new names only (``console.check_output``). docs/limits.md lists the limits."""

from __future__ import annotations

import errno
import io
import json
import math
import os
import re
import stat
import tempfile
from pathlib import Path

import cv2
import numpy as np

from .checks import check_png_name
from .console import check_output, file_kind
from .errors import DataError, JaxsegError, ModelFileError
from .headers import JPEG_START as JPEG_START
from .headers import PNG_START as PNG_START
from .headers import image_size as image_size
from .headers import jpeg_is_complete as jpeg_is_complete

MIB = 2**20
JSON, MODEL, CAM_INFO, NAMES, PICKLE, PLY, IMAGE, NPY = (
    "JSON file",
    "model file",
    "cam.info.txt",
    "object names file",
    "pickle",
    "PLY file",
    "image",
    ".npy file",
)
MAX_BYTES = {  # the largest file of each kind read (the real ones are 100 to 1000 times smaller)
    JSON: 64 * MIB,  # dataset.json, frame.json, settings.json
    MODEL: 64 * MIB,
    CAM_INFO: 16 * MIB,
    NAMES: 1 * MIB,
    PICKLE: 512 * MIB,
    PLY: 512 * MIB,
    IMAGE: 256 * MIB,
    NPY: 512 * MIB,
}
MAX_JSON_DEPTH = 64  # nesting levels of [ and { (jaxseg's own files use 4)
MAX_IMAGE_PIXELS = 8192 * 8192  # width x height, read from the header before decoding
MAX_IMAGE_SIDE = 32768  # pixels, width or height
PNG_END = b"IEND\xaeB`\x82"  # the last chunk of every PNG, with its CRC
_CHUNK = 16 * MIB
_STRINGS = re.compile(rb'"[^"\\]*(?:\\.[^"\\]*)*"')


def umask_mode(mode: int) -> int:
    """``mode`` less the process's umask (tempfile creates files 0o600 and folders 0o700).

    >>> umask_mode(0o666) & ~0o666
    0
    """
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def _error(kind: str) -> type[JaxsegError]:
    return ModelFileError if kind == MODEL else DataError


def check_inside(path: Path, folder: Path) -> Path:
    """``path`` if, symbolic links followed, it is inside ``folder``; else DataError (a data
    set's files may not lead out of its folder).

    >>> check_inside(Path("/data/set/a.png"), Path("/data/set")).name
    'a.png'
    """
    try:
        resolved, home = Path(path).resolve(), Path(folder).resolve()
    except (OSError, RuntimeError) as error:  # a loop of links
        raise DataError(f"cannot follow {path}: {error}") from None
    if not resolved.is_relative_to(home):
        raise DataError(
            f"{path} leads out of {folder} (to {resolved}): a data set's files must stay inside "
            "its folder"
        )
    return Path(path)


def read_bytes(path: str | Path, kind: str, *, within: Path | None = None) -> bytes:
    """The bytes of ``path``, a regular file (never a named pipe, a device, a folder) of at
    most ``MAX_BYTES[kind]``; ``within``: a folder it must resolve inside. One-line errors."""
    path = Path(path)
    if within is not None:
        check_inside(path, within)
    error, limit = _error(kind), MAX_BYTES[kind]
    try:
        _check_regular(path, os.stat(path).st_mode, kind)  # before opening: no device opened
        handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except FileNotFoundError:
        raise error(f"{'cannot read model' if kind == MODEL else 'missing file'} {path}") from None
    except OSError as problem:
        raise error(f"cannot read {path}: {problem.strerror}") from None
    with os.fdopen(handle, "rb", buffering=0) as stream:
        _check_regular(path, os.fstat(handle).st_mode, kind)  # what was opened
        chunks, size = [], 0
        try:
            while size <= limit and (chunk := stream.read(min(_CHUNK, limit + 1 - size))):
                chunks.append(chunk)
                size += len(chunk)
        except OSError as problem:
            raise error(f"cannot read {path}: {problem.strerror}") from None
    if size > limit:
        raise error(f"{path} is over {limit // MIB} MiB, the limit for a {kind}")
    return b"".join(chunks)


def _check_regular(path: Path, mode: int, kind: str) -> None:
    if not stat.S_ISREG(mode):
        raise _error(kind)(
            f"{path} is {file_kind(mode)}, not a regular file: jaxseg reads only regular files"
        )


def read_text(
    path: str | Path, kind: str, *, within: Path | None = None, errors: str = "strict"
) -> str:
    """``read_bytes`` as UTF-8 text (``errors`` as ``bytes.decode``'s)."""
    try:
        return read_bytes(path, kind, within=within).decode("utf-8", errors)
    except UnicodeDecodeError as problem:
        raise _error(kind)(
            f"{path} is not UTF-8 text (byte {problem.start}: {problem.reason})"
        ) from None


def parse_json(text: str | bytes, source: str, error: type[JaxsegError] = DataError):
    """JSON ``text`` (from ``source``) parsed, nested at most ``MAX_JSON_DEPTH`` levels (checked
    before parsing); damage is one ``error`` line.

    >>> parse_json('{"a": [1, 2]}', "x")
    {'a': [1, 2]}
    """
    data = text.encode("utf-8", "surrogatepass") if isinstance(text, str) else text
    depth = json_depth(data)
    if depth > MAX_JSON_DEPTH:
        raise error(f"{source}: JSON nested {depth} levels deep; jaxseg reads {MAX_JSON_DEPTH}")
    try:
        return json.loads(text)
    except json.JSONDecodeError as problem:
        raise error(f"{source} is not valid JSON ({problem.msg}, line {problem.lineno})") from None
    except UnicodeDecodeError:
        raise error(f"{source} is not valid JSON (not UTF-8 text)") from None
    except RecursionError:
        raise error(f"{source}: JSON nested too deep") from None
    except ValueError as problem:  # an integer of over 4300 digits
        digits = "digits" in str(problem)
        reason = "a number in it has thousands of digits" if digits else str(problem)
        raise error(f"{source} is not valid JSON ({reason})") from None


def json_depth(data: bytes) -> int:
    """How deep ``[`` and ``{`` nest in JSON ``data`` (strings aside; a cheap scan, no parse).

    >>> json_depth(b'{"a": [[1], "]]]["]}')
    3
    """
    brackets = re.sub(rb"[^\[\]{}]", b"", _STRINGS.sub(b"", data))
    if not brackets:
        return 0
    codes = np.frombuffer(brackets, np.uint8)
    steps = np.where((codes == ord("[")) | (codes == ord("{")), 1, -1)
    return int(np.cumsum(steps).max())


def read_json(path: str | Path, kind: str = JSON, *, within: Path | None = None):
    """``read_bytes`` parsed as JSON (``parse_json``)."""
    return parse_json(read_bytes(path, kind, within=within), str(path), _error(kind))


def read_image(path: Path, flags: int, *, within: Path | None = None) -> np.ndarray:
    """An image (``cv2.imdecode`` with ``flags``) whose header gives a size within
    ``MAX_IMAGE_PIXELS`` and ``MAX_IMAGE_SIDE``; else, or if missing, truncated or corrupt, one
    DataError line (every reader's images come through here)."""
    return _decode(path, _image_bytes(path, within), flags)


def read_rgb(path: Path, *, within: Path | None = None) -> np.ndarray:
    """A colour image as (H, W, 3) uint8 RGB, read and checked as ``read_image`` reads it with
    ``cv2.IMREAD_COLOR``: PNGs decoded straight into RGB where OpenCV can (the same pixels as
    its BGR, swapped), other formats decoded as BGR and swapped."""
    data = _image_bytes(path, within)
    if data.startswith(PNG_START) and _IMREAD_COLOR_RGB is not None:
        return _decode(path, data, _IMREAD_COLOR_RGB)
    return cv2.cvtColor(_decode(path, data, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)


_IMREAD_COLOR_RGB = getattr(cv2, "IMREAD_COLOR_RGB", None)  # OpenCV 4.10 and later


def _image_bytes(path: Path, within: Path | None) -> bytes:
    """The bytes of an image file whose header gives a size within the limits (``read_image``)."""
    data = read_bytes(path, IMAGE, within=within)
    size = image_size(data)
    if size is None:
        raise DataError(f"cannot decode image {path} (corrupt, or not PNG, JPEG, PNM or BMP)")
    width, height = size
    if width * height > MAX_IMAGE_PIXELS or max(size) > MAX_IMAGE_SIDE:
        raise DataError(
            f"{path}: an image of {width} x {height} pixels; jaxseg reads at most "
            f"{MAX_IMAGE_PIXELS / 1e6:.0f} million pixels, {MAX_IMAGE_SIDE} a side"
        )
    if data.startswith(JPEG_START) and not jpeg_is_complete(data):
        raise DataError(f"{path}: truncated JPEG (no end-of-image marker after its image data)")
    if data.startswith(PNG_START) and PNG_END not in data[-4096:]:
        raise DataError(f"{path}: truncated PNG (no IEND chunk at its end)")
    return data


def _decode(path: Path, data: bytes, flags: int) -> np.ndarray:
    try:
        image = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    except cv2.error:
        image = None
    if image is None:
        raise DataError(f"cannot decode image {path} (corrupt or not an image)")
    return image


def read_mask(path: Path, *, within: Path | None = None) -> np.ndarray:
    """A mask image as bool (non-zero = in the mask): PNG, or .pbm whether 1-bit P4 or, as in
    the RBO 2016 files despite the name, 8-bit P5."""
    image = read_image(path, cv2.IMREAD_GRAYSCALE, within=within)
    return image > 0


def read_depth_image(
    path: Path, scale: float, *, shape: tuple[int, int] | None = None, within: Path | None = None
) -> np.ndarray:
    """Depth in metres (float32, NaN = none) from a single-channel image (16-bit PNG) of
    ``scale`` metres per unit, 0 = none (``depth_metres``), read as ``read_image`` reads;
    ``shape``: the colour image's (h, w), which the depth must have."""
    raw = read_image(path, cv2.IMREAD_UNCHANGED, within=within)
    if raw.ndim != 2 or (shape is not None and raw.shape != tuple(shape)):
        raise DataError(f"{path}: depth must be one channel of the colour's size")
    return depth_metres(raw, scale)


def depth_metres(raw: np.ndarray, scale: float) -> np.ndarray:
    """Metres (float32, NaN = none) of depth ``raw`` in units of ``scale`` metres; a value of 0
    or less (or NaN) is no depth: the one decoding of unit depth every reader shares.

    >>> depth_metres(np.array([0, 1500], np.uint16), 0.001).tolist()
    [nan, 1.5]
    """
    with np.errstate(invalid="ignore"):
        return np.where(raw > 0, raw.astype(np.float64) * scale, np.nan).astype(np.float32)


def read_npy(path: Path, *, within: Path | None = None) -> np.ndarray:
    """A numeric array from a .npy file (never pickled objects, never a .npz archive): its
    header is read first, and the shape it claims must match the file's size."""
    data = read_bytes(path, NPY, within=within)
    stream = io.BytesIO(data)
    try:
        version = np.lib.format.read_magic(stream)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"format version {version[0]}.{version[1]}")
        read_header = getattr(np.lib.format, f"read_array_header_{version[0]}_0")
        shape, fortran, dtype = read_header(stream)
    except (ValueError, EOFError) as problem:
        kind = "a .npz archive" if data.startswith(b"PK") else "damaged or not a .npy file"
        raise DataError(f"cannot read {path}: {kind} ({shown_error(problem)})") from None
    if dtype.hasobject or dtype.kind not in "biuf":
        raise DataError(f"cannot read {path}: it holds {dtype}, not numbers")
    count = math.prod(shape)
    if count * dtype.itemsize != len(data) - stream.tell():
        raise DataError(
            f"cannot read {path}: its header claims shape {shape} of {dtype} "
            f"({count * dtype.itemsize} bytes), the file holds {len(data) - stream.tell()}"
        )
    array = np.frombuffer(data, dtype, count, stream.tell()).copy()
    return array.reshape(shape, order="F" if fortran else "C")


def shown_error(problem: Exception) -> str:
    """The first line of an exception's message, at most 80 characters."""
    text = (str(problem).splitlines() or [type(problem).__name__])[0]
    return text if len(text) <= 80 else text[:77] + "..."


def write_bytes(path: str | Path, data: bytes, *, durable: bool = False) -> None:
    """Write ``data`` to ``path`` atomically (a temporary file beside it, renamed over it; with
    ``durable``, synced first): only a regular file or a new name is replaced, never a link, a
    device or a pipe (``check_output``); a failure (a read-only place, a name too long, /proc)
    is one JaxsegError line, and no temporary file stays."""
    path = Path(path)
    check_output(path)
    temporary = None
    try:
        handle, temporary = tempfile.mkstemp(
            dir=path.parent, prefix=f".{path.name[:40]}.", suffix=".tmp"
        )
        fill_temporary(handle, data, durable)
        os.chmod(temporary, umask_mode(0o666))
        check_output(path)  # again, just before replacing it
        os.replace(temporary, path)
    except OSError as problem:
        raise JaxsegError(f"cannot write {path}: {write_problem(problem)}") from None
    finally:
        if temporary is not None:
            Path(temporary).unlink(missing_ok=True)


def fill_temporary(handle: int, data: bytes, durable: bool) -> None:
    """Write ``data`` into the open temporary file ``handle`` and close it (synced first
    with ``durable``): the one place every file jaxseg writes passes through."""
    with os.fdopen(handle, "wb") as stream:
        stream.write(data)
        if durable:
            stream.flush()
            os.fsync(stream.fileno())


def write_problem(problem: OSError) -> str:
    """Why a write failed, for its one line; a full disk says what to do.

    >>> write_problem(OSError(errno.ENOSPC, "No space left on device"))[:40]
    'No space left on device: free some space'
    """
    reason = problem.strerror or str(problem)
    if problem.errno in (errno.ENOSPC, errno.EDQUOT):
        reason += ": free some space, then run the command again (segment: with --resume)"
    return reason


def write_text(path: str | Path, text: str, *, durable: bool = False) -> None:
    """``write_bytes`` of UTF-8 ``text``."""
    write_bytes(path, text.encode("utf-8"), durable=durable)


def write_npy(path: str | Path, array: np.ndarray) -> None:
    """``write_bytes`` of ``array`` as a .npy file (no pickles)."""
    stream = io.BytesIO()
    np.save(stream, array, allow_pickle=False)
    write_bytes(path, stream.getvalue())


def png_bytes(image: np.ndarray, name: str | Path, *, level: int | None = None) -> bytes:
    """An RGB (H, W, 3) or single-channel image encoded as PNG for the file ``name`` (ending
    in .png); ``level``: zlib's compression level (None: OpenCV's default); JaxsegError on
    failure."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    check_png_name(name)
    flags = [] if level is None else [cv2.IMWRITE_PNG_COMPRESSION, level]
    encoded, data = cv2.imencode(".png", image, flags)
    if not encoded:
        raise JaxsegError(f"cannot encode {name} as PNG")
    return data.tobytes()


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB (H, W, 3) or single-channel image as PNG to ``path`` (ending in .png),
    raising JaxsegError on failure."""
    write_bytes(path, png_bytes(image, path))
