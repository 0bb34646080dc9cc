"""File helpers the readers and writers share: images in and out, masks, and the permissions of
files written atomically."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np

from .checks import check_png_name
from .errors import DataError, JaxsegError

JPEG_START = b"\xff\xd8\xff"


def umask_mode(mode: int) -> int:
    """``mode`` less the process's umask (tempfile creates files 0o600 and folders 0o700).

    >>> umask_mode(0o666) & ~0o666
    0
    """
    mask = os.umask(0)
    os.umask(mask)
    return mode & ~mask


def read_image(path: Path, flags: int) -> np.ndarray:
    """cv2.imread that raises DataError for a missing, unreadable or truncated file (every
    reader's images come through here)."""
    if not path.is_file():
        raise DataError(f"missing file {path}")
    try:
        data = path.read_bytes()
    except OSError as error:
        raise DataError(f"cannot read {path}: {error.strerror}") from None
    if data.startswith(JPEG_START) and not jpeg_is_complete(data):
        raise DataError(f"{path}: truncated JPEG (no end-of-image marker after its image data)")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), flags) if data else None
    if image is None:
        raise DataError(f"cannot decode image {path} (corrupt or not an image)")
    return image


def jpeg_is_complete(data: bytes) -> bool:
    """Whether a JPEG file's bytes hold its end-of-image marker (FF D9) after its last
    start-of-scan marker (FF DA). OpenCV decodes a truncated JPEG without complaint (grey below
    the cut); neither marker can occur inside entropy-coded data, and whatever follows the end
    marker (padding, a maker's trailer) is allowed.

    >>> whole = bytes.fromhex("ffd8 ffda 0102 ffd9 0a")
    >>> jpeg_is_complete(whole), jpeg_is_complete(whole[:6])
    (True, False)
    """
    scan = data.rfind(b"\xff\xda")
    return scan >= 0 and data.find(b"\xff\xd9", scan + 2) >= 0


def read_mask(path: Path) -> np.ndarray:
    """A mask image as bool (non-zero = in the mask): PNG, or .pbm whether 1-bit P4 or, as in
    the RBO 2016 files despite the name, 8-bit P5."""
    image = read_image(path, cv2.IMREAD_GRAYSCALE)
    return image > 0


def write_png(path: str | Path, image: np.ndarray) -> None:
    """Write an RGB (H, W, 3) or single-channel image as PNG to ``path`` (ending in .png),
    raising JaxsegError on failure."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    check_png_name(path)
    encoded, data = cv2.imencode(".png", image)
    if not encoded:
        raise JaxsegError(f"cannot encode {path} as PNG")
    try:
        Path(path).write_bytes(data.tobytes())
    except OSError as error:
        raise JaxsegError(f"cannot write {path}: {error.strerror}") from None
