"""A reader for the vertex positions of PLY point clouds (ascii or binary)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import DataError
from ..files import PLY, read_bytes

_PLY_TYPES = {
    "char": "i1",
    "int8": "i1",
    "uchar": "u1",
    "uint8": "u1",
    "short": "i2",
    "int16": "i2",
    "ushort": "u2",
    "uint16": "u2",
    "int": "i4",
    "int32": "i4",
    "uint": "u4",
    "uint32": "u4",
    "float": "f4",
    "float32": "f4",
    "double": "f8",
    "float64": "f8",
}
_ENDIAN = {"binary_little_endian": "<", "binary_big_endian": ">", "ascii": "<"}


def read_ply_points(path: str | Path) -> np.ndarray:
    """The (N, 3) float64 vertex positions of a PLY file.

    Only the vertex element is read; it must come first and have x, y, z properties.
    """
    path = Path(path)
    data = read_bytes(path, PLY)
    end = data.find(b"end_header")
    if not data.startswith(b"ply") or end < 0:
        raise DataError(f"{path} is not a PLY file")
    body_start = data.index(b"\n", end) + 1
    header = data[:end].decode("ascii", errors="replace").splitlines()
    fmt, vertices, fields, element = None, 0, [], None
    for line in header:
        words = line.split()
        if not words:
            continue
        if words[0] == "format":
            fmt = words[1]
        elif words[0] == "element":
            element = words[1]
            if element == "vertex":
                vertices = int(words[2])
        elif words[0] == "property" and element == "vertex":
            if words[1] == "list" or words[1] not in _PLY_TYPES:
                raise DataError(f"{path}: unsupported vertex property {line.strip()!r}")
            fields.append((words[2], _ENDIAN.get(fmt, "<") + _PLY_TYPES[words[1]]))
    names = [name for name, _ in fields]
    if fmt not in _ENDIAN or not {"x", "y", "z"} <= set(names) or vertices == 0:
        raise DataError(f"{path}: need a vertex element with x, y, z in a known PLY format")
    if fmt == "ascii":
        rows = data[body_start:].decode("ascii").split("\n")[:vertices]
        table = np.array([row.split()[: len(names)] for row in rows], dtype=np.float64)
        if table.shape != (vertices, len(names)):
            raise DataError(f"{path}: truncated vertex list")
        return table[:, [names.index(axis) for axis in "xyz"]]
    dtype = np.dtype(fields)
    if len(data) - body_start < vertices * dtype.itemsize:
        raise DataError(f"{path}: truncated vertex data")
    table = np.frombuffer(data, dtype=dtype, count=vertices, offset=body_start)
    return np.stack([table[axis].astype(np.float64) for axis in "xyz"], axis=1)
