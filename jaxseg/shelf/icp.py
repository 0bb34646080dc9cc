"""Refining a bin pose by robust point-to-plane ICP: depth points in the bin frame of an initial
pose are matched to the shelf's surfaces (``ShelfReference``), weighted by Tukey's biweight, and
the rigid correction (with the box's width and depth) solved by Levenberg-Marquardt in JAX.
A refinement that does not converge, is not pinned down, or moves too far raises ``IcpError``
(a ``DataError``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import NamedTuple

import cv2
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from scipy.spatial import cKDTree

from ..errors import DataError
from ..geometry import BinBox, distance_to_shelf, face_distances, transform_points
from .reference import BOX_FACES, FACING, ICP_FACES, ShelfReference

_FRONT = ICP_FACES.index("front")
# per face: its plane's normal and selector of the free dimensions (half width, depth):
# normal . p = offset + selector . dimensions (offsets: floor, ceiling, wall centre; front: per
# point)
_NORMALS = np.array([[0, 0, 1], [0, 0, 1], [0, 1, 0], [0, 1, 0], [1, 0, 0], [0, 0, 0]], float)
_SELECTORS = np.array([[0, 0], [0, 0], [-1, 0], [1, 0], [0, 1], [0, 0]], float)
_SHRINK = 0.7  # the gate's factor per whole step
_MAX_STEP = ((slice(0, 3), np.radians(1.0)), (slice(3, 6), 0.01))  # rad, m per iteration
_TUKEY = 4.685  # the biweight's constant: 95 % efficiency under Gaussian noise
_MAD_TO_SIGMA = 1.4826
# a box dimension no point sees keeps the model's value: a pull toward it with the weight of this
# many points (negligible against the thousands on a visible face)
_PRIOR_POINTS = 10.0
_FIXED_POINTS = 1e6  # ... and a dimension held (nearly) fixed


class IcpError(DataError):
    """The ICP refinement failed: too few points near the shelf, no convergence, a pose the
    points do not pin down, or a move too far. The shelf stage catches it around the
    refinement alone and keeps the given pose."""


class IcpReport(NamedTuple):
    """What a refinement did. Residuals are the median distance (mm) to the shelf
    (``distance_to_shelf``) of the points considered (within ``gate`` of the initial box:
    objects and clutter included), before with the initial pose and box, after with the refined
    ones; inliers are the points within 1 cm. ``face_points`` counts the final inliers of each
    face of ``ICP_FACES``."""

    residual_before_mm: float
    residual_after_mm: float
    inliers_before: int
    inliers_after: int
    points: int
    iterations: int
    solver_steps: int
    translation_mm: float
    rotation_deg: float
    face_points: dict[str, int]

    def line(self) -> str:
        """One line for the user.

        >>> IcpReport(7.3, 4.1, 900, 1200, 1500, 14, 40, 21.0, 2.3, {}).line()[26:]
        ' median distance to the shelf 7.3 -> 4.1 mm, moved 21.0 mm 2.30 deg (1500 points)'
        """
        return (
            f"shelf pose refined by ICP: median distance to the shelf {self.residual_before_mm:.1f}"
            f" -> {self.residual_after_mm:.1f} mm, moved {self.translation_mm:.1f} mm "
            f"{self.rotation_deg:.2f} deg ({self.points} points)"
        )


class Refinement(NamedTuple):
    """``correction`` (4x4) maps the initial bin frame to the refined one: refined
    ``bin_from_camera = correction @ bin_from_camera`` and ``world_from_bin = world_from_bin @
    inv(correction)``. ``box`` is the box in the refined bin frame (see ``fit_box`` of
    ``refine_bin_pose``)."""

    correction: np.ndarray
    box: BinBox
    report: IcpReport

    def world_from_bin(self, initial: np.ndarray) -> np.ndarray:
        return initial @ np.linalg.inv(self.correction)


def rotation_matrix(rotation_vector):
    """The rotation matrix of a rotation vector (axis times angle, radians) by Rodrigues'
    formula, ``I + sin(t)/t K + (1 - cos(t))/t^2 K^2`` (K its cross-product matrix, t its length),
    with the Taylor series of both factors near t = 0 so that values and derivatives stay exact
    there.

    >>> np.round(np.asarray(rotation_matrix(jnp.array([0.0, 0.0, np.pi / 2]))), 6).tolist()
    [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
    """
    x, y, z = rotation_vector[0], rotation_vector[1], rotation_vector[2]
    zero = jnp.zeros_like(x)
    cross = jnp.stack(
        [jnp.stack([zero, -z, y]), jnp.stack([z, zero, -x]), jnp.stack([-y, x, zero])]
    )
    squared = jnp.sum(rotation_vector**2)
    small = squared < 1e-8
    angle = jnp.sqrt(jnp.where(small, 1.0, squared))
    first = jnp.where(small, 1 - squared / 6, jnp.sin(angle) / angle)
    second = jnp.where(small, 0.5 - squared / 24, (1 - jnp.cos(angle)) / angle**2)
    return jnp.eye(3) + first * cross + second * (cross @ cross)


class Correspondences(NamedTuple):
    """Per point, its plane: ``normal . p = offset + selector . (half width, depth)``, and its
    weight (0 for padding and rejected points)."""

    normals: np.ndarray  # (N, 3)
    offsets: np.ndarray  # (N,)
    selectors: np.ndarray  # (N, 2)
    weights: np.ndarray  # (N,)


def residuals(params, args):
    """Weighted point-to-plane residuals (m) of points (N, 3) under ``params`` = (rotation
    vector, translation, half width, depth), then the pull of the two box dimensions toward the
    reference's (``dimensions``), each with the weight of ``prior`` points."""
    points, plane, dimensions, prior = args
    moved = points @ rotation_matrix(params[:3]).T + params[None, 3:6]
    levels = plane.offsets + plane.selectors @ params[6:]
    on_planes = jnp.sqrt(plane.weights) * (jnp.sum(plane.normals * moved, axis=1) - levels)
    return jnp.concatenate([on_planes, jnp.sqrt(prior) * (params[6:] - dimensions)])


@partial(jax.jit, static_argnames=("max_steps",))
def _solve(params, args, *, max_steps: int):
    # normal equations by Cholesky: 8 unknowns, so 10-20x faster than a QR of the Jacobian
    solver = optx.LevenbergMarquardt(rtol=1e-5, atol=1e-6, linear_solver=lx.Normal(lx.Cholesky()))
    solution = optx.least_squares(residuals, solver, params, args, max_steps=max_steps, throw=False)
    return solution.value, solution.stats["num_steps"]


def correction_matrix(params: np.ndarray) -> np.ndarray:
    """The 4x4 rigid transform (float64) of the first six parameters (rotation vector,
    translation), by OpenCV's Rodrigues formula."""
    correction = np.eye(4)
    correction[:3, :3] = cv2.Rodrigues(np.asarray(params[:3], np.float64))[0]
    correction[:3, 3] = params[3:6]
    return correction


def _box(params: np.ndarray, reference: BinBox) -> BinBox:
    centre = (reference.left + reference.right) / 2
    half, depth = float(params[6]), float(params[7])
    return reference._replace(depth=depth, right=centre - half, left=centre + half)


def _planes(moved, box: BinBox, reference: ShelfReference, tree: cKDTree, gate: float):
    """Per point: its nearest matched surface (an ``ICP_FACES`` index), the distance to it, and
    its plane as ``Correspondences`` of unit weight. The front frame is searched within ``gate``
    only (inf beyond)."""
    front_distance, nearest = tree.query(moved, distance_upper_bound=gate)
    distances = np.column_stack([face_distances(box, moved)[:, :5], front_distance])
    unmatched = [i for i, name in enumerate(BOX_FACES) if name not in reference.faces]
    distances[:, unmatched] = np.inf
    faces = np.argmin(distances, axis=1)
    distance = distances[np.arange(len(moved)), faces]
    front = faces == _FRONT
    normals = _NORMALS[faces]
    normals[front] = reference.front_normals[nearest[front]]
    centre = (box.left + box.right) / 2
    offsets = np.array([box.floor, box.ceiling, centre, centre, 0.0, 0.0])[faces]
    offsets[front] = np.sum(normals[front] * reference.front_points[nearest[front]], axis=1)
    unit = np.ones(len(moved))
    return faces, distance, Correspondences(normals, offsets, _SELECTORS[faces], unit)


def _tukey_weights(residual: np.ndarray, inlier: np.ndarray, min_scale: float) -> np.ndarray:
    spread = np.median(np.abs(residual[inlier])) if inlier.any() else min_scale
    cutoff = _TUKEY * max(_MAD_TO_SIGMA * spread, min_scale)
    return np.where(inlier, np.clip(1 - (residual / cutoff) ** 2, 0, None) ** 2, 0.0)


def _rotation_angle_deg(rotation: np.ndarray) -> float:
    cosine = np.clip((np.trace(rotation) - 1) / 2, -1.0, 1.0)
    return float(np.degrees(np.arccos(cosine)))


def _padded(values: np.ndarray, size: int) -> np.ndarray:
    out = np.zeros((size, *values.shape[1:]), np.float32)
    out[: len(values)] = values
    return out


def refine_bin_pose(
    points: np.ndarray,
    reference: ShelfReference,
    *,
    box: BinBox | None = None,
    fit_box: Callable[[np.ndarray], BinBox] | None = None,
    gate: float = 0.08,
    min_gate: float = 0.02,
    min_scale: float = 0.001,
    max_points: int = 20000,
    max_iterations: int = 60,
    tolerance: float = 5e-5,
    max_translation: float = 0.08,
    max_rotation_deg: float = 10.0,
    min_axis_points: int = 100,
    seed: int = 0,
) -> Refinement:
    """Refine a bin pose from depth points given in the bin frame of that (initial) pose.

    Args:
      points: (N, 3) depth points in the initial bin frame, from any number of frames.
      reference: what the pose is refined against (``reference_from_model`` / ``_from_box``).
      box: the box used with the initial pose (for the residual before); default the
        reference's box.
      fit_box: fits the final box to all the (finite) points in the refined bin frame (e.g.
        ``fit_bin_box`` with the bin model); default the box of the ICP (width and depth
        estimated, the rest the reference's).
      gate: initial distance (m) beyond which points are ignored; it shrinks to ``min_gate``
        (by 0.7 per whole step).
      min_scale: the smallest robust scale (m) of the residuals (sensor noise).
      max_points: points kept (a fixed random subset; padded to this size, so that one
        compilation serves every call).
      max_iterations: correspondence updates at most; ``DataError`` unless the parameters
        change by less than ``tolerance`` (m or rad) by then, at the narrowest gate, with the
        width estimated.
      max_translation, max_rotation_deg: the largest correction accepted; else ``DataError``.
      min_axis_points: final inliers needed on each side wall, on the front frame facing x and
        on surfaces facing z.

    >>> from jaxseg.shelf import reference_from_box
    >>> from jaxseg.synthetic import BOX
    >>> rng = np.random.default_rng(0)
    >>> floor = np.c_[rng.uniform(0, 0.4, 500), rng.uniform(-0.14, 0.14, 500), np.zeros(500)]
    >>> walls = np.c_[rng.uniform(0, 0.4, 1000), np.repeat([-0.15, 0.15], 500),
    ...               rng.uniform(0, 0.25, 1000)]
    >>> front = np.c_[np.zeros(500), rng.uniform(-0.14, 0.14, 500), rng.uniform(-0.04, -0.01, 500)]
    >>> back = np.c_[np.full(500, 0.42), rng.uniform(-0.14, 0.14, 500), rng.uniform(0, 0.25, 500)]
    >>> scene = np.concatenate([floor, walls, front, back]) + [0.004, 0.01, -0.005]
    >>> refined = refine_bin_pose(scene, reference_from_box(BOX))
    >>> (np.round(refined.correction[:3, 3], 4) + 0.0).tolist()
    [-0.004, -0.01, 0.005]
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise DataError(f"shelf refinement needs points of shape (N, 3), got {points.shape}")
    given = points[np.all(np.isfinite(points), axis=1)]
    initial_box = reference.box if box is None else box
    points = given[distance_to_shelf(initial_box, given) < gate]
    if len(points) < 4 * min_axis_points:
        raise IcpError(
            f"shelf refinement needs depth points on the bin's walls and front frame: only "
            f"{len(points)} lie within {gate * 100:.0f} cm of the shelf"
        )
    if len(points) > max_points:
        points = points[np.random.default_rng(seed).choice(len(points), max_points, replace=False)]
    tree = cKDTree(reference.front_points)
    dimensions = np.array([reference.box.width / 2, reference.box.depth])
    params = np.concatenate([np.zeros(6), dimensions])
    padded_points = _padded(points, max_points)
    dimensions = dimensions.astype(np.float32)
    # first the pose with the model's width (a narrower box could rest on objects leaning on the
    # walls), then the width too, once the pose has settled
    prior = np.array([_FIXED_POINTS, _PRIOR_POINTS], np.float32)
    steps, converged, this_gate = 0, False, gate
    for iteration in range(1, max_iterations + 1):
        moved = transform_points(correction_matrix(params), points)
        box_now = _box(params, reference.box)
        faces, distance, plane = _planes(moved, box_now, reference, tree, this_gate)
        plane = Correspondences(*(_padded(values, max_points) for values in plane))
        args = (padded_points, plane, dimensions, prior)
        residual = np.asarray(residuals(params, args))[: len(points)]
        inlier = distance < this_gate
        weights = _tukey_weights(residual, inlier, min_scale)
        args = (
            padded_points,
            plane._replace(weights=_padded(weights, max_points)),
            dimensions,
            prior,
        )
        solved, solver_steps = _solve(jnp.asarray(params, jnp.float32), args, max_steps=10)
        steps += int(solver_steps)
        step = np.asarray(solved, np.float64) - params
        # with the correspondences of a pose far off, the optimum is too: step towards it by at
        # most _MAX_STEP and match again; the gate narrows once a whole step is taken
        scale = min(
            1.0, *(bound / max(np.linalg.norm(step[part]), 1e-12) for part, bound in _MAX_STEP)
        )
        params = params + scale * step
        if scale == 1.0 and this_gate == min_gate and np.abs(step).max() < tolerance:
            if prior[0] == _PRIOR_POINTS:
                converged = True
                break
            prior[0] = _PRIOR_POINTS
        if scale == 1.0:
            this_gate = max(min_gate, this_gate * _SHRINK)
    if not converged:
        raise IcpError(
            f"shelf refinement did not converge in {max_iterations} iterations "
            "(the depth points may not show this bin)"
        )
    correction = correction_matrix(params)
    icp_box = _box(params, reference.box)
    moved = transform_points(correction, points)
    faces, distance, plane = _planes(moved, icp_box, reference, tree, min_gate)
    inlier = distance < 0.01
    face_points = {name: int(np.sum(inlier & (faces == i))) for i, name in enumerate(ICP_FACES)}
    _check_constrained(faces[inlier], plane.normals[inlier], min_axis_points)
    translation = float(np.linalg.norm(correction[:3, 3]))
    rotation = _rotation_angle_deg(correction[:3, :3])
    if translation > max_translation or rotation > max_rotation_deg:
        raise IcpError(
            f"shelf refinement moved the bin {translation * 1000:.0f} mm and {rotation:.1f} deg, "
            f"more than the {max_translation * 1000:.0f} mm / {max_rotation_deg:.0f} deg allowed: "
            "the initial pose is too far off or the points do not show this bin"
        )
    refined_box = icp_box if fit_box is None else fit_box(transform_points(correction, given))
    before = distance_to_shelf(initial_box, points)
    after = distance_to_shelf(refined_box, moved)
    report = IcpReport(
        residual_before_mm=float(1000 * np.median(before)),
        residual_after_mm=float(1000 * np.median(after)),
        inliers_before=int(np.sum(before < 0.01)),
        inliers_after=int(np.sum(after < 0.01)),
        points=len(points),
        iterations=iteration,
        solver_steps=steps,
        translation_mm=1000 * translation,
        rotation_deg=rotation,
        face_points=face_points,
    )
    return Refinement(correction, refined_box, report)


def _check_constrained(faces: np.ndarray, normals: np.ndarray, least: int) -> None:
    """Raise DataError unless the final inliers (their faces and plane normals) pin the pose down:
    both side walls (y), the front frame facing x (x: without it the depth would decide), and
    surfaces facing z."""
    for wall in ("right", "left"):
        count = int(np.sum(faces == ICP_FACES.index(wall)))
        if count < least:
            raise IcpError(
                f"shelf refinement needs both side walls in view: only {count} depth points lie "
                f"on the {wall} wall"
            )
    facing = np.abs(normals) > FACING
    for axis, count, where in (
        ("x", np.sum((faces == _FRONT) & facing[:, 0]), "the shelf's front frame facing x"),
        ("z", np.sum(facing[:, 2]), "shelf surfaces facing z"),
    ):
        if count < least:
            raise IcpError(
                f"shelf refinement cannot fix the bin's position along {axis}: only {int(count)} "
                f"depth points lie on {where}"
            )
