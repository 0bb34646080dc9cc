"""The vertex positions of PLY point clouds and meshes (ascii or binary), read with plyfile: the
element named ``vertex``, wherever it comes, with its x, y and z properties."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from plyfile import PlyData, PlyListProperty

from ..errors import DataError
from ..files import PLY, read_bytes

ASCII_ROW_BYTES = 2  # the least an ascii PLY value takes: a digit and a space or newline


def read_ply_points(path: str | Path) -> np.ndarray:
    """The (N, 3) float64 vertex positions of a PLY file; a damaged one (its header, counts
    beyond what the file holds, a vertex element without x, y, z) is one DataError."""
    path = Path(path)
    data = read_bytes(path, PLY)  # a regular file within the size limit, or one line
    try:
        with io.BytesIO(data) as stream:
            if stream.read(3) != b"ply":
                raise DataError("not a PLY file")
            stream.seek(0)
            header = PlyData._parse_header(stream)
            _check_counts(header, len(data) - stream.tell())
            points = _binary_vertices(header, data, stream.tell())
            if points is None:  # text, or list elements before the vertices: plyfile reads
                stream.seek(0)
                points = _points(PlyData.read(stream))
    except DataError as error:
        raise DataError(f"{path}: {error}") from None
    except OSError as error:
        raise DataError(f"cannot read point cloud {path}: {error.strerror}") from None
    except Exception as error:  # a damaged PLY raises almost anything (plyfile, numpy, text)
        raise DataError(f"{path} is not a readable PLY file ({_reason(error)})") from None
    if not np.all(np.isfinite(points)):
        raise DataError(f"{path}: vertex positions must be finite numbers")
    return points


def _binary_vertices(header: PlyData, data: bytes, offset: int) -> np.ndarray | None:
    """x, y, z straight from a binary file's bytes where only fixed-size elements come before
    the vertices (plyfile's own reading of an in-memory file goes row by row: 100x slower)."""
    if header.text:
        return None
    order = ">" if header.byte_order == ">" else "<"
    for element in header.elements:
        if any(isinstance(prop, PlyListProperty) for prop in element.properties):
            return None
        dtype = element.dtype(order)
        if element.name == "vertex":
            if not {"x", "y", "z"} <= set(dtype.names or ()) or element.count == 0:
                raise DataError("need a vertex element with x, y, z and at least one vertex")
            table = np.frombuffer(data, dtype=dtype, count=element.count, offset=offset)
            return np.stack([table[axis].astype(np.float64) for axis in "xyz"], axis=1)
        offset += element.count * dtype.itemsize
    raise DataError(
        f"no vertex element (its elements: {', '.join(e.name for e in header.elements)})"
    )


def _points(ply: PlyData) -> np.ndarray:
    """The vertex element's x, y, z as (N, 3) float64 (a copy)."""
    names = [element.name for element in ply.elements]
    if "vertex" not in names:
        raise DataError(f"no vertex element (its elements: {', '.join(names)})")
    vertices = ply["vertex"].data
    if not {"x", "y", "z"} <= set(vertices.dtype.names or ()) or len(vertices) == 0:
        raise DataError("need a vertex element with x, y, z and at least one vertex")
    return np.stack([np.array(vertices[axis], np.float64) for axis in "xyz"], axis=1)


def _check_counts(header: PlyData, body_bytes: int) -> None:
    """Refuse element counts the file's body cannot hold (before anything is allocated)."""
    least = 0
    for element in header.elements:
        if element.count < 0:
            raise DataError(f"element {element.name} has a negative count")
        if header.text:
            row = ASCII_ROW_BYTES * len(element.properties)
        else:
            row = sum(
                np.dtype(
                    prop.len_dtype if isinstance(prop, PlyListProperty) else prop.val_dtype
                ).itemsize
                for prop in element.properties
            )
        least += element.count * row
    if least > body_bytes:
        raise DataError(
            f"its header claims at least {least} bytes of elements; the file holds {body_bytes}"
        )


def _reason(error: Exception) -> str:
    """A damaged file's problem in a few words (plyfile's message where it gives one)."""
    text = str(error).splitlines()[0][:80] if str(error) else ""
    text = text.encode("ascii", "backslashreplace").decode()  # the file's bytes, escaped
    return f"{type(error).__name__}: {text}" if text else type(error).__name__
