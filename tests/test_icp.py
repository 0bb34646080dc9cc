"""Shelf tracking (jaxseg.shelf): the JAX residuals against a NumPy transcription, recovery of
perturbed poses on synthetic and real frames, the automatic trigger, and errors on bad input."""

import dataclasses

import cv2
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg import DataError, open_dataset
from jaxseg.cli import main
from jaxseg.geometry import BinBox
from jaxseg.io import read_dataset
from jaxseg.io.ply import read_ply_points
from jaxseg.shelf import (
    fit_shelf,
    pose_looks_estimated,
    reference_from_box,
    reference_from_model,
    refine_bin_pose,
    refine_frames,
)
from jaxseg.shelf.icp import Correspondences, correction_matrix, residuals, rotation_matrix
from jaxseg.synthetic import BOX

from .conftest import BIN_B, PENCILCUP, shared_path


def perturbation(seed: int, *, metres: float = 0.03, degrees: float = 5.0) -> np.ndarray:
    """A rigid transform rotating by ``degrees`` about a random axis and shifting by ``metres``
    in a random direction."""
    rng = np.random.default_rng(seed)
    axis, direction = rng.normal(size=(2, 3))
    transform = np.eye(4)
    transform[:3, :3] = cv2.Rodrigues(axis / np.linalg.norm(axis) * np.radians(degrees))[0]
    transform[:3, 3] = metres * direction / np.linalg.norm(direction)
    return transform


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """(mm, deg) between two poses."""
    difference = np.linalg.inv(a) @ b
    angle = np.linalg.norm(cv2.Rodrigues(difference[:3, :3])[0])
    return 1000 * float(np.linalg.norm(difference[:3, 3])), float(np.degrees(angle))


def numpy_residuals(params, points, plane):
    """Direct transcription: normal . (R p + t) - offset - selector . (half width, depth)."""
    moved = points @ cv2.Rodrigues(params[:3])[0].T + params[3:6]
    levels = plane.offsets + plane.selectors @ params[6:]
    return np.sqrt(plane.weights) * (np.sum(plane.normals * moved, axis=1) - levels)


@pytest.fixture(scope="module")
def planes():
    rng = np.random.default_rng(0)
    n = 50
    normals = rng.normal(size=(n, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    plane = Correspondences(
        normals, rng.normal(size=n) * 0.1, rng.integers(-1, 2, (n, 2)).astype(float), rng.random(n)
    )
    return rng.uniform(-0.3, 0.5, (n, 3)), plane


@pytest.mark.slow
def test_rotation_matches_opencv_rodrigues():
    for vector in ([0.0, 0.0, 0.0], [0.1, -0.2, 0.05], [1.0, 2.0, -0.5], [0, 0, 1e-6]):
        expected = cv2.Rodrigues(np.array(vector))[0]
        actual = np.asarray(rotation_matrix(jnp.array(vector, jnp.float32)))
        np.testing.assert_allclose(actual, expected, atol=2e-6)
    np.testing.assert_allclose(correction_matrix(np.r_[0.1, 0.2, 0.3, 1, 2, 3])[:3, 3], [1, 2, 3])


@pytest.mark.slow
def test_residuals_and_jacobian_match_numpy(planes):
    points, plane = planes
    params = np.array([0.05, -0.03, 0.08, 0.01, -0.02, 0.03, 0.15, 0.42])
    dimensions, prior = np.array([0.14, 0.44]), np.array([1e6, 10.0])
    args = (points.astype(np.float32), plane, dimensions.astype(np.float32), prior)
    values = np.asarray(residuals(jnp.asarray(params, jnp.float32), args))
    np.testing.assert_allclose(values[:-2], numpy_residuals(params, points, plane), atol=2e-6)
    pull = np.sqrt(prior) * (params[6:] - dimensions)  # toward the model's sizes
    np.testing.assert_allclose(values[-2:], pull, rtol=1e-5)
    jacobian = jax.jit(jax.jacfwd(residuals))(jnp.asarray(params, jnp.float32), args)
    jacobian = np.asarray(jacobian)[:-2]
    step = 1e-6
    numeric = np.stack(
        [
            (
                numpy_residuals(params + step * np.eye(8)[i], points, plane)
                - numpy_residuals(params - step * np.eye(8)[i], points, plane)
            )
            / (2 * step)
            for i in range(8)
        ],
        axis=1,
    )
    np.testing.assert_allclose(jacobian, numeric, atol=2e-5)


@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.slow
def test_recovers_a_perturbed_synthetic_pose(synthetic_frames, seed):
    """A 3 cm / 5 degree error of the shared bin pose of four rendered frames (objects in the
    bin, depth dropping out) is undone to within 0.5 mm and 0.1 degree; one frame suffices."""
    truth = synthetic_frames[0].bin_pose
    wrong = truth @ perturbation(seed)
    frames = [dataclasses.replace(frame, bin_pose=wrong) for frame in synthetic_frames[:4]]
    reference = reference_from_box(BOX)
    refined, refinement = refine_frames(frames, reference)
    millimetres, degrees = pose_error(truth, refined[0].bin_pose)
    assert millimetres < 0.5 and degrees < 0.1, refinement.report
    assert all(np.array_equal(frame.bin_pose, refined[0].bin_pose) for frame in refined)
    report = refinement.report
    assert report.residual_after_mm < 1.0 < 5 < report.residual_before_mm
    assert 25 < report.translation_mm < 35 and 4 < report.rotation_deg < 6
    assert abs(refinement.box.depth - BOX.depth) < 0.002
    assert abs(refinement.box.width - BOX.width) < 0.002
    single, _ = refine_frames(frames[seed : seed + 1], reference)
    millimetres, degrees = pose_error(truth, single[0].bin_pose)
    assert millimetres < 1.0 and degrees < 0.2


@pytest.mark.slow
def test_recovers_a_perturbed_bin_b_pose(bin_b):
    """Real frames (every 4th of apc2016-mit-binB): from 3 cm / 5 degrees off, ICP lands within
    2 mm and 0.5 degree of where it lands from the given pose."""
    frames = [bin_b[index] for index in range(0, len(bin_b), 4)]
    reference = reference_from_model(read_ply_points(bin_b.bin_model_path))
    from_given, refinement = refine_frames(frames, reference, stride=6)
    assert refinement.report.residual_after_mm < refinement.report.residual_before_mm
    wrong = frames[0].bin_pose @ perturbation(7)
    perturbed = [dataclasses.replace(frame, bin_pose=wrong) for frame in frames]
    from_wrong, _ = refine_frames(perturbed, reference, stride=6)
    millimetres, degrees = pose_error(from_given[0].bin_pose, from_wrong[0].bin_pose)
    assert millimetres < 2.0 and degrees < 0.5


@pytest.mark.slow
def test_an_estimated_pose_is_refined_automatically(bin_b, pencilcup):
    """apc2016-mit-pencilcup's pose is an estimate: its walls lie 2.3 cm off the model's, so
    opening it refines the pose; apc2016-mit-binB's is kept unless refinement is asked for."""
    assert bin_b.shelf_report is None
    assert np.array_equal(bin_b[0].bin_pose, bin_b.info["bin_pose"])
    refinement = pencilcup.shelf_report
    assert refinement is not None
    report = refinement.report
    assert report.residual_after_mm < 0.6 * report.residual_before_mm
    assert 10 < report.translation_mm < 40 and report.rotation_deg < 5
    frame = pencilcup[0]
    given = pencilcup.info["bin_pose"]
    np.testing.assert_allclose(frame.bin_pose, refinement.world_from_bin(given))
    assert frame.bin_box == refinement.box == pencilcup.bin_box
    assert open_dataset(shared_path(PENCILCUP), refine_shelf=False).shelf_report is None


@pytest.mark.slow
def test_the_shelf_stage_runs_on_what_the_reader_read(pencilcup):
    """The reader gives the pose as the scene does, no box and no verdict on the pose; the stage
    (``fit_shelf``) returns the frames with box and pose and its report, as ``open_dataset``."""
    scene = read_dataset(shared_path(PENCILCUP))
    assert scene.pose_is_estimate is None and np.array_equal(scene.bin_pose, scene.info["bin_pose"])
    with pytest.raises(DataError, match="gives no bin box: fit it with jaxseg.shelf.fit_shelf"):
        scene[0]
    fitted, refinement = fit_shelf(scene)
    assert fitted.shelf_report is refinement and refinement is not None
    opened = pencilcup  # open_dataset(PENCILCUP)
    assert refinement.report == opened.shelf_report.report
    np.testing.assert_array_equal(fitted[2].bin_pose, opened[2].bin_pose)
    assert fitted[2].bin_box == opened[2].bin_box
    kept, none = fit_shelf(scene, refine=False)
    assert none is None and np.array_equal(kept.bin_pose, scene.bin_pose)
    with pytest.raises(IndexError):
        kept[len(kept)]


@pytest.mark.real_data
@pytest.mark.slow
def test_the_cli_refines_on_request(tmp_path, capsys):
    data = str(shared_path(BIN_B))
    model = tmp_path / "model.json"
    assert main(["-q", "fit", data, "--frames", "0", "--refine-shelf", "-o", str(model)]) == 0
    printed = capsys.readouterr().out
    assert printed.startswith("shelf pose refined by ICP: median distance to the shelf")
    assert main(["-q", "fit", data, "--frames", "0", "-o", str(model), "--force"]) == 0
    assert "ICP" not in capsys.readouterr().out


def test_the_trigger_looks_at_the_walls():
    model = BinBox(depth=0.42, right=-0.15, left=0.15, floor=0.0, ceiling=0.25)
    assert not pose_looks_estimated(model._replace(depth=0.40, floor=0.02, right=-0.145), model)
    assert pose_looks_estimated(model._replace(right=-0.13, left=0.17), model)


def _walls_and_back(rng, n=400):
    along, up = rng.uniform(0.05, 0.4, 2 * n), rng.uniform(0, 0.25, 2 * n)
    walls = np.c_[along, np.repeat([-0.15, 0.15], n), up]
    back = np.c_[np.full(n, 0.42), rng.uniform(-0.14, 0.14, n), rng.uniform(0.02, 0.23, n)]
    return np.concatenate([walls, back])


@pytest.mark.slow
def test_bad_input_gives_clear_errors(synthetic_frames):
    reference = reference_from_box(BOX)
    rng = np.random.default_rng(0)
    with pytest.raises(DataError, match=r"points of shape \(N, 3\)"):
        refine_bin_pose(np.zeros((10, 2)), reference)
    with pytest.raises(DataError, match="only 0 lie within 8 cm"):
        refine_bin_pose(np.full((5000, 3), np.nan), reference)
    # walls and back only: no front frame, so the model's depth alone would place the bin in x
    with pytest.raises(DataError, match="cannot fix the bin's position along x"):
        refine_bin_pose(_walls_and_back(rng), reference)
    frames = synthetic_frames[:2]
    with pytest.raises(DataError, match="did not converge in 1 iterations"):
        refine_frames(frames, reference, max_iterations=1)
    shifted = [dataclasses.replace(f, bin_pose=f.bin_pose @ perturbation(3)) for f in frames]
    with pytest.raises(DataError, match=r"moved the bin \d+ mm .* more than the 10 mm"):
        refine_frames(shifted, reference, max_translation=0.01)
    with pytest.raises(DataError, match="share one bin pose"):
        refine_frames([frames[0], shifted[1]], reference)
    with pytest.raises(DataError, match="at least one frame"):
        refine_frames([], reference)
    with pytest.raises(DataError, match="needs depth"):
        refine_frames([dataclasses.replace(frames[0], depth=None)], reference)
    with pytest.raises(DataError, match="front surfaces facing x"):
        reference_from_model(_walls_and_back(rng))
