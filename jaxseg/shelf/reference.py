"""What a bin pose is refined against: the shelf's front frame and the faces of its box, in the
bin frame (from an exact box, or from a bin model point cloud)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from ..errors import DataError
from ..geometry import SHELF_FACES, BinBox
from .box import box_from_model

BOX_FACES = SHELF_FACES[:5]  # floor, ceiling, right, left, back
ICP_FACES = (*BOX_FACES, "front")
FACING = np.cos(np.radians(25))  # a surface faces an axis when its normal is this close to it


class ShelfReference(NamedTuple):
    """What a bin pose is refined against, in the bin frame.

    Attributes:
      box: the centre of its side walls fixes y; its width and depth are starting values
        (re-estimated); its floor and ceiling fix z where they are matched.
      front_points: (M, 3) points of the shelf's front frame (surfaces facing x, or z).
      front_normals: (M, 3) their unit normals.
      faces: the faces of the box that are matched (a subset of ``BOX_FACES``; leave out those
        mostly unseen or mirrored: then the front frame must fix z).
    """

    box: BinBox
    front_points: np.ndarray
    front_normals: np.ndarray
    faces: tuple[str, ...]


def reference_from_box(box: BinBox, *, border: float = 0.05, spacing: float = 0.005):
    """A reference for a bin whose box is exact and whose faces are all seen (synthetic data):
    the front frame is the plane x = 0 in a ``border`` around the opening, sampled every
    ``spacing`` metres; the floor and the ceiling fix z.

    >>> reference_from_box(BinBox(0.4, -0.1, 0.1, 0.0, 0.2)).front_points.shape
    (2121, 3)
    """
    y, z = np.meshgrid(
        np.arange(box.right - border, box.left + border + 1e-9, spacing),
        np.arange(box.floor - border, box.ceiling + border + 1e-9, spacing),
    )
    y, z = y.ravel(), z.ravel()
    outside = (y < box.right) | (y > box.left) | (z < box.floor) | (z > box.ceiling)
    points = np.stack([np.zeros(outside.sum()), y[outside], z[outside]], axis=1)
    normals = np.tile([1.0, 0.0, 0.0], (len(points), 1))
    return ShelfReference(box, points, normals, faces=BOX_FACES)


def reference_from_model(
    model_points: np.ndarray, *, front: float = 0.06, neighbours: int = 16
) -> ShelfReference:
    """A reference from a bin model point cloud (side walls and lips, as the MIT-Princeton
    models): the box of ``box_from_model``, and as the front frame the model's points in its
    front ``front`` metres on surfaces facing x or z (normals from the covariance of each
    point's ``neighbours``). Only the side walls and the back of the box are matched (the floor
    and the ceiling are shiny in these bins)."""
    points = np.asarray(model_points, dtype=np.float64)
    box = box_from_model(points)._replace(floor=0.0)  # the models put z = 0 at the floor lip
    points = points[np.all(np.isfinite(points), axis=1)]
    _, index = cKDTree(points).query(points, neighbours)
    around = points[index] - points[index].mean(axis=1, keepdims=True)
    _, vectors = np.linalg.eigh(np.einsum("nki,nkj->nij", around, around))
    normals = vectors[:, :, 0]
    facing = (np.abs(normals[:, 0]) > FACING) | (np.abs(normals[:, 2]) > FACING)
    kept = facing & (points[:, 0] < front)
    for axis, name in ((0, "x"), (2, "z")):
        count = int(np.sum(kept & (np.abs(normals[:, axis]) > FACING)))
        if count < 50:
            raise DataError(
                f"the bin model has only {count} points on front surfaces facing {name}: "
                "its front frame cannot fix the pose"
            )
    return ShelfReference(box, points[kept], normals[kept], faces=("right", "left", "back"))
