"""Image headers read before any decoding: an image's size from its first bytes (PNG, JPEG,
PNM, BMP), and whether a JPEG is whole. No decoding, nothing of jaxseg's imported."""

from __future__ import annotations

import re
import struct

JPEG_START = b"\xff\xd8\xff"
PNG_START = b"\x89PNG\r\n\x1a\n"
_PNM = re.compile(rb"P[1-6](?:\s|#[^\n]*\n)+(\d{1,9})(?:\s|#[^\n]*\n)+(\d{1,9})")
_SOF = set(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}  # JPEG start-of-frame markers


def image_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG, JPEG, PNM (.pbm, .pgm, .ppm) or BMP header; None for other
    or damaged data.

    >>> image_size(PNG_START + bytes.fromhex("0000000d 49484452 00003e80 00000010"))
    (16000, 16)
    """
    if data.startswith(PNG_START) and data[12:16] == b"IHDR" and len(data) >= 24:
        return struct.unpack(">II", data[16:24])
    if data.startswith(JPEG_START):
        return _jpeg_size(data)
    if data.startswith(b"BM") and len(data) >= 26:
        if int.from_bytes(data[14:18], "little") == 12:  # an OS/2 header
            return struct.unpack("<HH", data[18:22])
        width, height = struct.unpack("<ii", data[18:26])
        return abs(width), abs(height)  # a negative height: rows top down
    match = _PNM.match(data[:4096])
    return (int(match[1]), int(match[2])) if match else None


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    at = 2
    while at + 4 <= len(data) and data[at] == 0xFF:
        marker = data[at + 1]
        if marker == 0xFF:  # fill byte
            at += 1
        elif marker == 0x01 or 0xD0 <= marker <= 0xD8:  # markers without a length
            at += 2
        elif marker in _SOF:
            if at + 9 > len(data):
                return None
            height, width = struct.unpack(">HH", data[at + 5 : at + 9])
            return width, height
        elif marker == 0xDA:  # image data before any frame header
            return None
        else:
            at += 2 + int.from_bytes(data[at + 2 : at + 4], "big")
    return None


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
