"""Backprojection, Bayes and smoothing as jit-compiled pure functions, batched over frames.

Per frame the candidates' log-likelihood tables are folded into two joint tables (appearance and
geometry), so a pixel's posterior is one product and one division. ``Canvas`` holds a batch of
frames' codes with a REFLECT_101 margin, so the blur's border is OpenCV's (docs/method.md).
"""

from __future__ import annotations

import functools
import operator
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..features import N_BINS
from .blur import folded_blur, gaussian_blur
from .params import Params, constrain
from .tables import likelihood_tables

LOG_RANGE = 40.0
COLOR, EDGE, MISS3D, DIST2SHELF, HEIGHT3D, HEIGHT2D = range(6)
HEIGHT3D_CODES = N_BINS["height3d"] + 1
HEIGHT2D_OFFSET = (N_BINS["dist2shelf"] + 1) * HEIGHT3D_CODES  # geometry codes of height2D


class Canvas(NamedTuple):
    """A batch of frames padded to one canvas size; P = canvas + 2 * RADIUS in each dimension.

    Attributes:
      appearance: (B, Ph, Pw) int32, (color + 1) * 9 + (edge + 1) * 3 + (miss3d + 1).
      geometry: (B, Ph, Pw) int32, (dist2shelf + 1) * 257 + (height3d + 1) where a pixel has
        depth, else HEIGHT2D_OFFSET + height2d + 1.
      bin_mask: (B, Ph, Pw) bool.
      candidates: (B, O) int32 rows of the model's tables; slot 0 is the shelf.
      candidate_valid: (B, O) bool, False for padding slots.
    (A code of 0 in a joint factor means "no value": that feature adds nothing there.)
    """

    appearance: jax.Array
    geometry: jax.Array
    bin_mask: jax.Array
    candidates: jax.Array
    candidate_valid: jax.Array


def _with_no_value(table: jax.Array, n: int) -> jax.Array:
    """(O, n) -> (O, n + 1): column 0 (code NO_VALUE + 1) contributes log 1 = 0."""
    return jnp.pad(table[:, :n], ((0, 0), (1, 0)))


def _stabilised_exp(log_table: jax.Array, valid: jax.Array) -> jax.Array:
    """(O, n) log values -> (n, O) linear values in (e^-LOG_RANGE, 1], 0 for invalid slots."""
    best = jnp.max(jnp.where(valid[:, None], log_table, -jnp.inf), axis=0, keepdims=True)
    linear = jnp.exp(jnp.maximum(log_table - best, -LOG_RANGE))
    return jnp.where(valid[:, None], linear, 0.0).T


def joint_tables(
    log_tables: jax.Array, log_prior: jax.Array, weights: jax.Array, valid: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Fold one frame's candidate tables (O, 6, MAX_BINS) into the two joint tables (n, O)."""
    weighted = log_tables * weights[None, :, None]
    color = _with_no_value(weighted[:, COLOR], N_BINS["color"])
    edge = _with_no_value(weighted[:, EDGE], 2)
    miss = _with_no_value(weighted[:, MISS3D], 2)
    appearance = color[:, :, None, None] + edge[:, None, :, None] + miss[:, None, None, :]
    appearance = appearance.reshape(len(log_prior), -1) + log_prior[:, None]
    dist = _with_no_value(weighted[:, DIST2SHELF], N_BINS["dist2shelf"])
    height3d = _with_no_value(weighted[:, HEIGHT3D], N_BINS["height3d"])
    shape3d = (dist[:, :, None] + height3d[:, None, :]).reshape(len(log_prior), -1)
    height2d = _with_no_value(weighted[:, HEIGHT2D], N_BINS["height2d"])
    geometry = jnp.concatenate([shape3d, height2d], axis=1)
    return _stabilised_exp(appearance, valid), _stabilised_exp(geometry, valid)


def frame_posterior(
    tables: tuple[jax.Array, jax.Array],
    appearance: jax.Array,
    geometry: jax.Array,
    bin_mask: jax.Array,
) -> jax.Array:
    """Posterior (O, Ph, Pw) of one frame from its joint tables; outside the bin mask shelf = 1."""
    appearance_table, geometry_table = tables
    slots = appearance_table.shape[1]

    # One scalar gather per table and slot, and sums written plane by plane: XLA:CPU runs row
    # gathers and reductions over the (leading) candidate axis several times slower.
    planes = [
        appearance_table[:, s][appearance] * geometry_table[:, s][geometry] for s in range(slots)
    ]
    inverse_total = 1.0 / plane_sum(planes)
    shelf = jnp.where(bin_mask, planes[0] * inverse_total, 1.0)
    objects = [jnp.where(bin_mask, plane * inverse_total, 0.0) for plane in planes[1:]]
    return jnp.stack([shelf, *objects])


def frame_posterior_rows(
    tables: tuple[jax.Array, jax.Array],
    appearance: jax.Array,
    geometry: jax.Array,
    bin_mask: jax.Array,
) -> jax.Array:
    """``frame_posterior`` with one row gather per joint table (every slot's value of a code
    at once, 4x faster on XLA:CPU here): the same products, sums and quotients, so the same
    numbers."""
    appearance_table, geometry_table = tables
    products = appearance_table[appearance] * geometry_table[geometry]  # (Ph, Pw, O)
    planes = list(jnp.moveaxis(products, -1, 0))
    inverse_total = 1.0 / plane_sum(planes)
    shelf = jnp.where(bin_mask, planes[0] * inverse_total, 1.0)
    objects = [jnp.where(bin_mask, plane * inverse_total, 0.0) for plane in planes[1:]]
    return jnp.stack([shelf, *objects])


def plane_sum(planes) -> jax.Array:
    """The sum of a sequence of equally shaped arrays (e.g. ``list(x)`` over a candidate axis),
    as elementwise additions."""
    return functools.reduce(operator.add, planes)


def log_priors(params: Params, valid: jax.Array) -> jax.Array:
    """(O,) log prior: log shelf_prior for slot 0, 0 for objects, -inf for padding slots."""
    shelf = jnp.zeros(valid.shape[-1]).at[0].set(params.log_shelf_prior)
    return jnp.where(valid, shelf, -jnp.inf)


def batch_joint_tables(
    params: Params, candidate_tables: jax.Array, feature_weights: jax.Array, valid: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Each frame's two joint tables (B, n, O) from its candidate log tables (B, O, 6, MAX_BINS),
    with the trust exponents, the per-feature weights and the log prior folded in."""
    weights = feature_weights * constrain(params).trust
    priors = jax.vmap(log_priors, in_axes=(None, 0))(params, valid)
    per_frame = jax.vmap(joint_tables, in_axes=(0, 0, None, 0))
    return per_frame(candidate_tables, priors, weights, valid)


def posteriors_from_tables(
    params: Params, candidate_tables: jax.Array, feature_weights: jax.Array, canvas: Canvas
) -> jax.Array:
    """Posteriors (B, O, Ph, Pw) from each frame's candidate log tables (B, O, 6, MAX_BINS).

    Joint tables are vmapped over frames; the per-pixel lookups run frame after frame
    (``lax.map``), because XLA:CPU executes a batched gather 4-5x slower per frame.
    """
    joint = batch_joint_tables(params, candidate_tables, feature_weights, canvas.candidate_valid)
    pixels = (canvas.appearance, canvas.geometry, canvas.bin_mask)
    return jax.lax.map(lambda frame: frame_posterior(*frame), (joint, *pixels))


def canvas_posteriors(
    params: Params, counts: jax.Array, shelf_row: int, feature_weights: jax.Array, canvas: Canvas
) -> jax.Array:
    """Posteriors (B, O, Ph, Pw) of a canvas batch under a model's counts and parameters."""
    is_shelf = jnp.arange(counts.shape[0]) == shelf_row
    tables = likelihood_tables(params, counts, is_shelf)
    return posteriors_from_tables(params, tables[canvas.candidates], feature_weights, canvas)


def smooth(posterior: jax.Array, sigma: jax.Array) -> jax.Array:
    """Gaussian smoothing of posteriors (B, O, Ph, Pw) -> (B, O, Ph - 2r, Pw - 2r).

    Only the object slots are blurred: the posteriors sum to 1 at every pixel and the kernel
    sums to 1, so the shelf's smoothed posterior is 1 minus the objects' (20 % less work for
    four objects).
    """
    objects = gaussian_blur(posterior[:, 1:], sigma)
    shelf = 1.0 - plane_sum([objects[:, slot] for slot in range(objects.shape[1])])
    return jnp.concatenate([shelf[:, None], objects], axis=1)


@jax.jit
def smoothed_posteriors(
    params: Params, counts: jax.Array, shelf_row: int, feature_weights: jax.Array, canvas: Canvas
) -> tuple[jax.Array, jax.Array]:
    """Posteriors (B, O, Ph, Pw) and their Gaussian smoothing (B, O, Ph - 2r, Pw - 2r)."""
    posterior = canvas_posteriors(params, counts, shelf_row, feature_weights, canvas)
    return posterior, smooth(posterior, constrain(params).posterior_sigma)


def fast_posteriors(
    params: Params, counts: jax.Array, shelf_row: int, feature_weights: jax.Array, canvas: Canvas
) -> jax.Array:
    """``canvas_posteriors`` by row gathers (``frame_posterior_rows``), frame after frame in an
    unrolled loop (15 % faster than ``lax.map`` here): the same numbers."""
    is_shelf = jnp.arange(counts.shape[0]) == shelf_row
    tables = likelihood_tables(params, counts, is_shelf)[canvas.candidates]
    appearance, geometry = batch_joint_tables(
        params, tables, feature_weights, canvas.candidate_valid
    )
    frames = range(canvas.bin_mask.shape[0])
    pixels = (canvas.appearance, canvas.geometry, canvas.bin_mask)
    return jnp.stack(
        [
            frame_posterior_rows((appearance[b], geometry[b]), *(x[b] for x in pixels))
            for b in frames
        ]
    )


def fast_smooth(posterior: jax.Array, sigma: jax.Array) -> jax.Array:
    """``smooth`` by ``folded_blur`` (equal within float rounding)."""
    objects = folded_blur(posterior[:, 1:], sigma)
    shelf = 1.0 - plane_sum([objects[:, slot] for slot in range(objects.shape[1])])
    return jnp.concatenate([shelf[:, None], objects], axis=1)


@jax.jit
def fast_smoothed_posteriors(
    params: Params, counts: jax.Array, shelf_row: int, feature_weights: jax.Array, canvas: Canvas
) -> tuple[jax.Array, jax.Array]:
    """The fast dense path: ``smoothed_posteriors``' posteriors (the same numbers, by row
    gathers) and their smoothing by ``folded_blur`` (equal within float rounding; the masks
    within the tolerance of docs/performance.md)."""
    posterior = fast_posteriors(params, counts, shelf_row, feature_weights, canvas)
    return posterior, fast_smooth(posterior, constrain(params).posterior_sigma)
