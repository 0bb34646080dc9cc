"""geometry's one point transform and one set of shelf distances against direct NumPy
transcriptions, on random points and poses."""

import cv2
import numpy as np
import pytest

from jaxseg.geometry import (
    SHELF_FACES,
    BinBox,
    distance_to_shelf,
    face_distances,
    transform_coordinates,
    transform_points,
)

BOX = BinBox(depth=0.42, right=-0.15, left=0.15, floor=0.0, ceiling=0.24)


def _random_pose(rng) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = cv2.Rodrigues(rng.normal(size=3))[0]
    pose[:3, 3] = rng.normal(size=3)
    return pose


def _face_distance_direct(box: BinBox, point: np.ndarray, face: str) -> float:
    """One point's distance to one face, written from the definition: to the nearest point of
    the face's rectangle (each coordinate clamped to the rectangle), or for the front face, to
    the plane x = 0 outside the opening (inside it, the nearest point lies on its border)."""
    x, y, z = point
    low = np.array([0.0, box.right, box.floor])
    high = np.array([box.depth, box.left, box.ceiling])
    fixed = {
        "floor": (2, box.floor),
        "ceiling": (2, box.ceiling),
        "right": (1, box.right),
        "left": (1, box.left),
        "back": (0, box.depth),
    }
    if face in fixed:
        axis, level = fixed[face]
        nearest = np.clip(point, low, high)
        nearest[axis] = level
        return float(np.linalg.norm(point - nearest))
    inside = box.right < y < box.left and box.floor < z < box.ceiling
    to_border = min(y - box.right, box.left - y, z - box.floor, box.ceiling - z) if inside else 0
    return float(np.hypot(x, to_border))


@pytest.mark.parametrize("seed", range(3))
def test_transform_equals_the_matrix_product(seed):
    """Within 1e-14 (a few units in the last place of the coordinates, of order 1 here: the
    product sums in another order); the (..., 3) and the coordinate forms agree exactly."""
    rng = np.random.default_rng(seed)
    pose = _random_pose(rng)
    points = rng.normal(size=(2000, 3))
    direct = np.array([pose[:3, :3] @ p + pose[:3, 3] for p in points])
    moved = transform_points(pose, points)
    np.testing.assert_allclose(moved, direct, rtol=0, atol=1e-14)
    np.testing.assert_allclose(moved, points @ pose[:3, :3].T + pose[:3, 3], rtol=0, atol=1e-14)
    columns = transform_coordinates(pose, tuple(points.T))
    np.testing.assert_array_equal(moved, np.stack(columns, axis=1))
    image = points.reshape(40, 50, 3)  # any leading shape
    np.testing.assert_array_equal(transform_points(pose, image), moved.reshape(40, 50, 3))


@pytest.mark.parametrize("seed", range(3))
def test_shelf_distances_equal_the_definition(seed):
    """Each face's distance within 1e-12 m of the transcription (another formula, the same
    geometry); the nearest face's distance is ``distance_to_shelf``, exactly."""
    rng = np.random.default_rng(seed)
    points = rng.uniform([-0.2, -0.35, -0.15], [0.65, 0.35, 0.4], size=(400, 3))
    points[:50, 0] = 0.0  # on the front plane, in the opening and around it
    points[50:60, 1:] = [0.0, 0.1]  # in the middle of the opening
    direct = np.array([[_face_distance_direct(BOX, p, f) for f in SHELF_FACES] for p in points])
    per_face = face_distances(BOX, points)
    assert per_face.shape == (400, len(SHELF_FACES))
    np.testing.assert_allclose(per_face, direct, rtol=0, atol=1e-12)
    nearest = distance_to_shelf(BOX, points)
    np.testing.assert_array_equal(nearest, per_face.min(axis=1))
    np.testing.assert_array_equal(distance_to_shelf(BOX, tuple(points.T)), nearest)
    np.testing.assert_array_equal(face_distances(BOX, tuple(points.T)), per_face)


def test_shelf_distances_take_float32_points_as_float64():
    points = np.random.default_rng(4).uniform(-0.2, 0.6, size=(100, 3)).astype(np.float32)
    nearest = distance_to_shelf(BOX, points)
    assert nearest.dtype == np.float64
    np.testing.assert_array_equal(nearest, distance_to_shelf(BOX, points.astype(np.float64)))
    assert np.isnan(distance_to_shelf(BOX, np.array([[np.nan, 0.0, 0.1]])))[0]
