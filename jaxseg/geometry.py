"""Camera and shelf geometry on the host: rigid transforms, back-projection, the bin's box model.

Conventions. A pose ``T_a_from_b`` is a 4x4 matrix mapping points of frame b into frame a. The bin
frame has x into the bin (the front opening at x = 0), y to the left seen from the front, z up,
in metres (as the MIT-Princeton bin models). Cameras follow OpenCV: x right, y down, z forward.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np


class BinBox(NamedTuple):
    """A shelf bin modelled as a box in the bin frame (metres); its front face (x = 0) is open.

    >>> box = BinBox(depth=0.42, right=-0.15, left=0.15, floor=0.0, ceiling=0.24)
    >>> round(box.height, 2)
    0.24
    """

    depth: float
    right: float
    left: float
    floor: float
    ceiling: float

    @property
    def height(self) -> float:
        return self.ceiling - self.floor

    @property
    def width(self) -> float:
        return self.left - self.right


def transform_coordinates(pose: np.ndarray, coordinates) -> tuple[np.ndarray, ...]:
    """The (x, y, z) of points given as three coordinate arrays (any one shape), moved by the
    4x4 rigid ``pose``. Written out per coordinate, without BLAS: OpenBLAS runs an (N, 3) x
    (3, 3) product on all its threads, whose hand-offs cost 20-50 times the work on a busy
    machine.

    >>> shift = np.eye(4); shift[:3, 3] = [1, 2, 3]
    >>> [c.tolist() for c in transform_coordinates(shift, (np.zeros(1), np.ones(1), np.zeros(1)))]
    [[1.0], [3.0], [3.0]]
    """
    rotation, origin = pose[:3, :3], pose[:3, 3]
    x, y, z = coordinates
    return tuple(
        x * rotation[a, 0] + y * rotation[a, 1] + z * rotation[a, 2] + origin[a] for a in range(3)
    )


def transform_points(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply a 4x4 rigid transform to points of shape (..., 3): ``transform_coordinates`` on
    their columns.

    >>> shift = np.eye(4); shift[:3, 3] = [1, 2, 3]
    >>> transform_points(shift, np.zeros((1, 3))).tolist()
    [[1.0, 2.0, 3.0]]
    """
    points = np.asarray(points)
    return np.stack(transform_coordinates(pose, np.moveaxis(points, -1, 0)), axis=-1)


def ray_steps(intrinsics: np.ndarray, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """``(across, down)``: the x of the camera-frame rays (z = 1) through each column's pixel
    centres, shape (W,), and their y through each row's, shape (H,).

    >>> K = np.array([[100.0, 0, 1], [0, 50.0, 1], [0, 0, 1]])
    >>> [steps.tolist() for steps in ray_steps(K, (3, 2))]
    [[-0.01, 0.0], [-0.02, 0.0, 0.02]]
    """
    height, width = shape
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    return (np.arange(width) - cx) / fx, (np.arange(height) - cy) / fy


def pixel_rays(intrinsics: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Camera-frame ray directions (z = 1) of every pixel centre, shape (H, W, 3), read-only
    (the frames of a camera share one array)."""
    fx, fy, cx, cy = intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2]
    return _pixel_rays(float(fx), float(fy), float(cx), float(cy), tuple(shape))


@functools.lru_cache(maxsize=8)
def _pixel_rays(fx: float, fy: float, cx: float, cy: float, shape: tuple[int, int]):
    across, down = ray_steps(np.array([[fx, 0, cx], [0, fy, cy], [0, 0, 1]]), shape)
    u, v = np.meshgrid(across, down)
    rays = np.stack([u, v, np.ones_like(u)], axis=-1)
    rays.flags.writeable = False
    return rays


def backproject(depth: np.ndarray, intrinsics: np.ndarray) -> np.ndarray:
    """Camera-frame 3D points (H, W, 3) of a depth image in metres; NaN where depth is NaN.

    >>> K = np.array([[100.0, 0, 1], [0, 100.0, 1], [0, 0, 1]])
    >>> backproject(np.full((3, 3), 2.0), K)[1, 1].tolist()
    [0.0, 0.0, 2.0]
    """
    return pixel_rays(intrinsics, depth.shape) * depth[..., None]


def backproject_where(depth: np.ndarray, intrinsics: np.ndarray, where: np.ndarray) -> np.ndarray:
    """The camera-frame points (N, 3) of the pixels ``where`` (bool (H, W)) only, in row-major
    order: ``backproject(depth, intrinsics)[where]`` without the whole image's points.

    >>> K = np.array([[100.0, 0, 1], [0, 100.0, 1], [0, 0, 1]])
    >>> backproject_where(np.full((3, 3), 2.0), K, np.eye(3, dtype=bool))[1].tolist()
    [0.0, 0.0, 2.0]
    """
    rows, columns = np.nonzero(where)
    across, down = ray_steps(intrinsics, depth.shape)
    z = depth[rows, columns]
    return np.stack([across[columns] * z, down[rows] * z, z], axis=1)


def sampled_points(depth: np.ndarray, intrinsics: np.ndarray, pose: np.ndarray, step: int):
    """(N, 3) points of the valid depth (finite, > 0) on every ``step``-th row and column, in
    row-major order, moved by the 4x4 ``pose`` (camera frame -> e.g. the bin's).

    >>> K = np.array([[100.0, 0, 1], [0, 100.0, 1], [0, 0, 1]])
    >>> sampled_points(np.full((3, 3), 2.0), K, np.eye(4), 2)[-1].tolist()
    [0.02, 0.02, 2.0]
    """
    where = np.zeros(depth.shape, bool)
    sampled = depth[::step, ::step]
    where[::step, ::step] = np.isfinite(sampled) & (sampled > 0)
    points = backproject_where(depth, intrinsics, where).astype(np.float64)
    return transform_points(np.asarray(pose, np.float64), points)


SHELF_FACES = ("floor", "ceiling", "right", "left", "back", "front")


def face_distances(box: BinBox, points) -> np.ndarray:
    """Distance (m) from bin-frame points to each face of the shelf, shape (N, 6), in the
    order of ``SHELF_FACES``: the box's five inner faces (rectangles) and the shelf's front face
    around the opening (the plane x = 0 outside the opening rectangle). ``points``: (N, 3), or
    its columns as a tuple (x, y, z) of (N,) arrays.

    >>> box = BinBox(depth=0.4, right=-0.1, left=0.1, floor=0.0, ceiling=0.2)
    >>> face_distances(box, np.array([[0.2, 0.0, 0.05]])).round(3).tolist()
    [[0.05, 0.15, 0.1, 0.1, 0.2, 0.206]]
    """
    return np.sqrt(np.stack(list(_face_squared_distances(box, _columns(points))), axis=1))


def distance_to_shelf(box: BinBox, points) -> np.ndarray:
    """Distance (m) from bin-frame points to the shelf: the nearest of ``face_distances``
    (the same numbers, one square root per point). ``points`` as for ``face_distances``.

    >>> box = BinBox(depth=0.4, right=-0.1, left=0.1, floor=0.0, ceiling=0.2)
    >>> distance_to_shelf(box, np.array([[0.2, 0.0, 0.05], [0.39, 0.0, 0.1]])).round(3).tolist()
    [0.05, 0.01]
    """
    faces = _face_squared_distances(box, _columns(points))
    nearest = next(faces)
    for squared in faces:
        np.minimum(nearest, squared, out=nearest)
    return np.sqrt(nearest, out=nearest)


def _columns(points) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The float64 (x, y, z) of points (N, 3) or of a tuple of coordinate arrays."""
    if not isinstance(points, tuple):
        points = np.moveaxis(np.asarray(points), -1, 0)
    x, y, z = (np.asarray(values, np.float64) for values in points)
    return x, y, z


def _face_squared_distances(box: BinBox, coordinates):
    """The squared distances from points (x, y, z) to each face of ``SHELF_FACES``, in order,
    each a new (N,) array: a box face's is the squared distance along its normal plus the
    squared overshoot beyond the rectangle's extent along each of the two other axes."""
    x, y, z = coordinates
    along, across, vertical = (0.0, box.depth), (box.right, box.left), (box.floor, box.ceiling)
    faces = [
        (z, box.floor, ((x, along), (y, across))),
        (z, box.ceiling, ((x, along), (y, across))),
        (y, box.right, ((x, along), (z, vertical))),
        (y, box.left, ((x, along), (z, vertical))),
        (x, box.depth, ((y, across), (z, vertical))),
    ]
    for normal_values, level, extents in faces:
        squared = normal_values - level
        np.multiply(squared, squared, out=squared)
        for values, (low, high) in extents:
            outside = low - values
            np.maximum(outside, values - high, out=outside)
            np.maximum(outside, 0.0, out=outside)
            np.multiply(outside, outside, out=outside)
            squared += outside
        yield squared
    inside_opening = (y > box.right) & (y < box.left) & (z > box.floor) & (z < box.ceiling)
    to_edge = np.minimum.reduce([y - box.right, box.left - y, z - box.floor, box.ceiling - z])
    yield x**2 + np.where(inside_opening, np.maximum(to_edge, 0.0) ** 2, 0.0)


def opening_window(
    box: BinBox,
    intrinsics: np.ndarray,
    bin_from_camera: np.ndarray,
    shape: tuple[int, int],
    margin: int = 2,
) -> tuple[int, int, int, int]:
    """(top, left, bottom, right) of the pixels whose rays may pass through the bin's opening:
    the bounding box of its four projected corners grown by ``margin`` pixels, clipped to the
    frame; the whole frame when a corner is not in front of the camera.

    >>> box = BinBox(depth=0.4, right=-0.1, left=0.1, floor=-0.1, ceiling=0.1)
    >>> pose = np.array([[0, 0, 1, -1.0], [-1, 0, 0, 0], [0, -1, 0, 0], [0, 0, 0, 1]])
    >>> K = np.array([[100.0, 0, 50], [0, 100.0, 40], [0, 0, 1]])
    >>> opening_window(box, K, pose, (80, 100))
    (28, 38, 53, 63)
    """
    height, width = shape
    corners = np.array(
        [(0.0, y, z) for y in (box.right, box.left) for z in (box.floor, box.ceiling)]
    )
    rotation, origin = bin_from_camera[:3, :3], bin_from_camera[:3, 3]
    camera = (corners - origin) @ rotation  # the inverse rigid transform, rows as points
    if not np.all(camera[:, 2] > 1e-9):
        return 0, 0, height, width
    u = intrinsics[0, 0] * camera[:, 0] / camera[:, 2] + intrinsics[0, 2]
    v = intrinsics[1, 1] * camera[:, 1] / camera[:, 2] + intrinsics[1, 2]
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(v))):
        return 0, 0, height, width
    top = int(np.clip(np.floor(v.min()) - margin, 0, height))
    left = int(np.clip(np.floor(u.min()) - margin, 0, width))
    bottom = int(np.clip(np.ceil(v.max()) + margin + 1, top, height))
    right = int(np.clip(np.ceil(u.max()) + margin + 1, left, width))
    return top, left, bottom, right


def front_plane_hits(
    box: BinBox,
    intrinsics: np.ndarray,
    bin_from_camera: np.ndarray,
    shape: tuple[int, int],
    window: tuple[int, int, int, int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Where each pixel's ray meets the bin's front plane x = 0.

    Returns ``(inside, height)``: ``inside`` (H, W) is True where the ray passes through the
    opening rectangle in front of the camera (this is the bin mask); ``height`` (H, W) is the
    height of the crossing above the bin floor in metres (NaN where the ray never meets the plane).
    A rotated ray's components are sums of a row and a column term, so no (H, W, 3) array is
    built (a fifth of the time of ``pixel_rays(...) @ rotation.T``). With ``window`` (top,
    left, bottom, right) both cover that part of the frame only (the same numbers there).
    """
    across, down = ray_steps(intrinsics, shape)
    if window is not None:
        top, left, bottom, right = window
        across, down = across[left:right], down[top:bottom]
    rotation, origin = bin_from_camera[:3, :3], bin_from_camera[:3, 3]

    def ray(axis: int) -> np.ndarray:  # component ``axis`` of the rotated rays, (H, W)
        return (rotation[axis, 1] * down + rotation[axis, 2])[:, None] + rotation[axis, 0] * across

    with np.errstate(divide="ignore", invalid="ignore"):
        t = -origin[0] / ray(0)
    t[~(np.isfinite(t) & (t > 0))] = np.nan
    y = origin[1] + t * ray(1)
    z = origin[2] + t * ray(2)
    with np.errstate(invalid="ignore"):
        inside = (y >= box.right) & (y <= box.left) & (z >= box.floor) & (z <= box.ceiling)
    return inside, z - box.floor
