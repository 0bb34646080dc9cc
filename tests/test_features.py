"""Features and geometry against direct transcriptions of the feature definitions."""

import cv2
import numpy as np
import pytest

from jaxseg import DataError, Frame, compute_features
from jaxseg.features import (
    FEATURES,
    N_BINS,
    NO_VALUE,
    bin_mask_crop,
    color_code,
    dist2shelf_code,
    edge_code,
    height_code,
)
from jaxseg.geometry import (
    BinBox,
    backproject,
    backproject_where,
    distance_to_shelf,
    face_distances,
    front_plane_hits,
    opening_window,
    pixel_rays,
)
from jaxseg.shelf import fit_bin_box
from jaxseg.synthetic import BOX, intrinsics_for, look_at


def test_color_code_matches_the_spec_pixel_by_pixel():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    rgb[0, :4] = [[255, 255, 255], [0, 0, 0], [120, 120, 120], [255, 0, 0]]
    hsv = cv2.cvtColor(rgb, cv2.COLOR_RGB2HSV)
    expected = np.zeros(rgb.shape[:2], int)
    for (row, column), _ in np.ndenumerate(expected):
        h, s, v = (int(x) for x in hsv[row, column])
        if s < 90 or v < 20:
            expected[row, column] = 180 if v > 200 else (181 if v >= 50 else 182)
        else:
            expected[row, column] = h
    np.testing.assert_array_equal(color_code(rgb), expected)
    assert color_code(rgb)[0, :4].tolist() == [180, 182, 181, 0]


def test_edges_are_a_dilated_band_around_a_step():
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:, 30:] = 255
    edges = edge_code(rgb)
    columns = np.nonzero(edges.any(axis=0))[0]
    assert edges.dtype == np.int16 and set(np.unique(edges)) == {0, 1}
    assert 23 <= columns.min() and columns.max() <= 36 and edges[:, 29].all()
    assert not edge_code(np.full((20, 20, 3), 90, np.uint8)).any()


def test_height_and_distance_binning():
    heights = np.array([-0.2, -0.1, -0.0999, 0.0, 0.001, 0.41, 0.5, np.nan])
    assert height_code(heights).tolist() == [0, 0, 0, 50, 50, 255, 255, NO_VALUE]
    # clip before the integer cast: 300 mm must not wrap around to 44 (the authors' uint8 defect)
    assert dist2shelf_code(np.array([0.0, 7.4, 7.6, 100.0, 300.0, np.nan])).tolist() == [
        0,
        7,
        8,
        100,
        100,
        NO_VALUE,
    ]


def _sample_shelf(box: BinBox, step: float = 0.002) -> np.ndarray:
    """Dense points on the box's five inner faces and on a front frame 0.1 m around the opening."""
    xs = np.arange(0, box.depth + step / 2, step)
    ys = np.arange(box.right, box.left + step / 2, step)
    zs = np.arange(box.floor, box.ceiling + step / 2, step)
    faces = []
    for z in (box.floor, box.ceiling):
        x, y = np.meshgrid(xs, ys)
        faces.append(np.stack([x, y, np.full_like(x, z)], -1).reshape(-1, 3))
    for y in (box.right, box.left):
        x, z = np.meshgrid(xs, zs)
        faces.append(np.stack([x, np.full_like(x, y), z], -1).reshape(-1, 3))
    y, z = np.meshgrid(ys, zs)
    faces.append(np.stack([np.full_like(y, box.depth), y, z], -1).reshape(-1, 3))
    y, z = np.meshgrid(
        np.arange(box.right - 0.1, box.left + 0.1, step),
        np.arange(box.floor - 0.1, box.ceiling + 0.1, step),
    )
    outside = (y < box.right) | (y > box.left) | (z < box.floor) | (z > box.ceiling)
    faces.append(np.stack([np.zeros(outside.sum()), y[outside], z[outside]], -1))
    return np.concatenate(faces)


def test_distance_to_shelf_matches_brute_force():
    box = BinBox(depth=0.2, right=-0.08, left=0.07, floor=-0.01, ceiling=0.12)
    surface = _sample_shelf(box)
    rng = np.random.default_rng(1)
    points = rng.uniform([-0.05, -0.12, -0.05], [0.25, 0.11, 0.16], (300, 3))
    brute = np.array([np.min(np.linalg.norm(surface - p, axis=1)) for p in points])
    np.testing.assert_allclose(distance_to_shelf(box, points), brute, atol=0.0015)
    nearest_face = face_distances(box, points).min(axis=1)  # the same faces, one sqrt each
    np.testing.assert_allclose(distance_to_shelf(box, points), nearest_face, rtol=1e-12)


def test_back_projection_of_some_pixels_equals_that_of_all():
    intrinsics = intrinsics_for((48, 64))
    rng = np.random.default_rng(2)
    depth = rng.uniform(0.3, 1.0, (48, 64))
    depth[rng.random((48, 64)) < 0.6] = np.nan
    valid = np.isfinite(depth)
    expected = backproject(depth, intrinsics)[valid]
    np.testing.assert_array_equal(backproject_where(depth, intrinsics, valid), expected)
    rays = pixel_rays(intrinsics, (48, 64))
    assert rays is pixel_rays(intrinsics.copy(), (48, 64)) and not rays.flags.writeable


def test_front_plane_hits_give_the_opening_and_the_crossing_height():
    intrinsics = intrinsics_for((120, 160))
    pose = look_at(np.array([-0.5, 0.0, 0.12]), np.array([0.2, 0.0, 0.12]))
    inside, height = front_plane_hits(BOX, intrinsics, pose, (120, 160))
    assert inside[60, 80] and not inside[0, 0] and 0.2 < inside.mean() < 0.9
    ray = np.linalg.inv(intrinsics) @ np.array([80.0, 30.0, 1.0])
    ray = pose[:3, :3] @ ray
    t = -pose[0, 3] / ray[0]
    assert height[30, 80] == pytest.approx(pose[2, 3] + t * ray[2] - BOX.floor, abs=1e-9)
    rays = pixel_rays(intrinsics, (120, 160)) @ pose[:3, :3].T  # every pixel, the direct way
    with np.errstate(divide="ignore"):
        t = np.where(rays[..., 0] * -pose[0, 3] > 0, -pose[0, 3] / rays[..., 0], np.nan)
    y, z = pose[1, 3] + t * rays[..., 1], pose[2, 3] + t * rays[..., 2]
    np.testing.assert_allclose(height, z - BOX.floor, rtol=0, atol=1e-12)
    with np.errstate(invalid="ignore"):
        opening = (y >= BOX.right) & (y <= BOX.left) & (z >= BOX.floor) & (z <= BOX.ceiling)
    np.testing.assert_array_equal(inside, opening)


def test_the_opening_window_holds_every_pixel_of_the_opening_with_the_same_numbers():
    """compute_features traces rays only in ``opening_window``: on random views (some with
    the opening partly out of the frame or behind the camera) it holds every pixel of the
    whole frame's bin mask, and the hits there are the whole frame's, bit for bit."""
    rng = np.random.default_rng(7)
    shape = (120, 160)
    intrinsics = intrinsics_for(shape)
    windows = []
    for _ in range(40):
        eye = np.array([rng.uniform(-0.9, -0.2), rng.uniform(-0.3, 0.3), rng.uniform(-0.1, 0.4)])
        target = np.array([rng.uniform(0.0, 0.4), rng.uniform(-0.2, 0.2), rng.uniform(0, 0.24)])
        pose = look_at(eye, target)
        inside, height = front_plane_hits(BOX, intrinsics, pose, shape)
        window = opening_window(BOX, intrinsics, pose, shape)
        top, left, bottom, right = window
        outside = inside.copy()
        outside[top:bottom, left:right] = False
        assert not outside.any()
        part_inside, part_height = front_plane_hits(BOX, intrinsics, pose, shape, window)
        np.testing.assert_array_equal(part_inside, inside[top:bottom, left:right])
        np.testing.assert_array_equal(part_height, height[top:bottom, left:right])
        windows.append((bottom - top) * (right - left))
    assert min(windows) < shape[0] * shape[1] // 2  # the windows do cut work


def test_box_fit_recovers_a_box_from_walls_and_scene_points():
    rng = np.random.default_rng(2)
    true = BinBox(depth=0.40, right=-0.14, left=0.15, floor=-0.01, ceiling=0.23)
    walls = []
    for y in (true.right, true.left):  # side walls only, 2 cm longer than the box, as the models
        walls.append(
            np.stack(
                [
                    rng.uniform(0, 0.42, 4000),
                    rng.normal(y, 0.002, 4000),
                    rng.uniform(-0.03, 0.25, 4000),
                ],
                1,
            )
        )
    surface = _sample_shelf(true, step=0.01)
    inner = surface[surface[:, 0] > 0.005]
    scene = inner + rng.normal(0, 0.002, inner.shape)
    clutter = rng.uniform([0.05, -0.1, 0.0], [0.3, 0.1, 0.15], (2000, 3))  # objects in the bin
    fitted = fit_bin_box(np.concatenate(walls), np.concatenate([scene, clutter]))
    np.testing.assert_allclose(fitted, true, atol=0.004)


def test_crop_takes_the_largest_region_not_the_first():
    mask = np.zeros((50, 50), bool)
    mask[1:4, 1:4] = True  # a speck found first in scan order
    mask[10:40, 20:45] = True
    assert bin_mask_crop(mask) == (10, 20, 40, 45)
    with pytest.raises(DataError, match="empty"):
        bin_mask_crop(np.zeros((5, 5), bool))


def test_features_of_a_frame_are_cropped_and_in_range(synthetic_frames):
    frame = synthetic_frames[0]
    features = compute_features(frame)
    top, left, bottom, right = features.crop
    assert features.codes.shape == (6, bottom - top, right - left)
    for index, name in enumerate(FEATURES):
        codes = features.codes[index]
        assert codes.min() >= NO_VALUE and codes.max() < N_BINS[name]
    has_depth = features.feature("miss3d") == 0
    assert np.all((features.feature("height3d") >= 0) == has_depth)
    assert np.all((features.feature("height2d") >= 0) == ~has_depth)


def test_frames_without_depth_or_geometry_use_what_they_have():
    color = np.full((20, 30, 3), 128, np.uint8)
    frame = Frame("flat", color, ("a",), bin_mask=np.ones((20, 30), bool))
    codes = compute_features(frame).codes
    assert np.all(codes[2:] == NO_VALUE) and np.all(codes[0] == 181)
    precomputed = {"dist2shelf": np.full((20, 30), 12.0), "height3d": np.full((20, 30), 0.02)}
    depth = np.full((20, 30), 0.5, np.float32)
    frame = Frame(
        "rbo", color, ("a",), depth=depth, bin_mask=np.ones((20, 30), bool), precomputed=precomputed
    )
    codes = compute_features(frame).codes
    assert np.all(codes[3] == 12) and np.all(codes[4] == 60) and np.all(codes[5] == NO_VALUE)


@pytest.mark.parametrize(
    "change, message",
    [
        ({"color": np.zeros((4, 4), np.uint8)}, "colour must be"),
        ({"depth": np.full((4, 5), 1.0)}, "depth has shape"),
        ({"depth": np.full((4, 4), -1.0)}, "positive metres"),
        ({"depth": np.full((4, 4), np.inf)}, "positive metres"),
        ({"candidates": ()}, "no candidate"),
        ({"candidates": ("shelf",)}, "without 'shelf'"),
        ({"candidates": ("Shelf",)}, "without 'shelf', ignoring case .+: 'shelf' and 'Shelf'"),
        ({"candidates": ("book", "Book")}, "ignoring case .+: 'book' and 'Book'"),
        ({"masks": {"b": np.ones((4, 4), bool)}}, "not a candidate"),
        ({"bin_mask": None}, "needs either a bin mask"),
        ({"camera_pose": np.ones((4, 4)), "bin_mask": None}, "not a rigid transform"),
        ({"color": np.zeros((0, 4, 3), np.uint8)}, "the colour image is empty \\(0 x 4\\)"),
        ({"depth": "abc"}, "depth must be an array of metres"),
        ({"masks": [np.ones((4, 4), bool)]}, "masks must map object names to masks"),
        ({"candidates": "duck"}, "candidates must be a list of names, not 'duck'"),
        ({"candidates": ("a b",)}, "object name 'a b' is not usable as a file name"),
        ({"candidates": ("a" * 201,)}, "object name a{20}... has 201 characters; file names"),
        ({"bin_box": (0.4, -0.1, 0.1, 0.0, 0.2)}, "bin_box must be a BinBox, not tuple"),
        ({"bin_box": BinBox(0.4, 0.1, -0.1, 0.0, 0.2)}, "bin_box right \\(0.1\\) must be less"),
    ],
)
def test_bad_frames_are_refused_with_a_reason(change, message):
    arguments = {
        "name": "f",
        "color": np.zeros((4, 4, 3), np.uint8),
        "candidates": ("a",),
        "bin_mask": np.ones((4, 4), bool),
    } | change
    with pytest.raises(DataError, match=message):
        Frame(**arguments)


def test_bin_mask_crop_equals_the_largest_region_by_labelling():
    """The shortcut for one-region masks (a projected opening) and the labelling of the others
    give the bounding box of the largest 8-connected region, as cv2 labels it."""
    rng = np.random.default_rng(11)
    for trial in range(60):
        mask = np.zeros((60, 80), np.uint8)
        points = rng.integers(0, [80, 60], (rng.integers(3, 7), 2)).astype(np.int32)
        cv2.fillConvexPoly(mask, cv2.convexHull(points), 1)
        if trial % 2:  # specks and a second shape elsewhere
            mask[rng.random(mask.shape) < 0.01] = 1
            mask[rng.integers(0, 50) :][:5, rng.integers(0, 70) :][:, :6] = 1
        if not mask.any():
            continue
        _, _, stats, _ = cv2.connectedComponentsWithStats(mask, 8)
        left, top, width, height = stats[1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA])), :4]
        assert bin_mask_crop(mask.astype(bool)) == (top, left, top + height, left + width)
