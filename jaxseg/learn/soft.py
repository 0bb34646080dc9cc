"""The soft pipeline that ``jaxseg learn`` differentiates: tables -> posteriors -> smoothing -> a
softmax labelling over the candidates, and the soft F0.5 of the pairs' mean precision and mean
recall (``soft_loss``; docs/learning.md). Its gradient is JAX's autodiff of it
(``loss_and_grad``), the lookup's and the blur's transposes given to JAX in ``vjp``.

The image-sized stages are jit-compiled one by one, each one call for all frames, every frame
and every candidate slot a separate (h, w) plane: docs/performance.md says why.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..core.params import Params, constrain
from ..core.posterior import Canvas, batch_joint_tables, plane_sum
from ..core.tables import likelihood_tables
from . import vjp


class LearnBatch(NamedTuple):
    """Training frames on one canvas, with what the soft loss needs.

    Attributes:
      canvas: the frames' codes (see ``jaxseg.core.posterior.Canvas``).
      counts: (B, N, 6, MAX_BINS) leave-one-frame-out histograms of the model's N objects.
      targets: (B, O, h, w) float32 true masks by candidate slot, on the canvas (0 = not).
      bin_mask: (B, h, w) float32, the pixels that can be labelled.
      true_counts: (B, O) true mask sizes in the full frame; 0 where a slot is not a pair.
    """

    canvas: Canvas
    counts: jax.Array
    targets: jax.Array
    bin_mask: jax.Array
    true_counts: jax.Array


class FrameData(NamedTuple):
    """One frame of a ``LearnBatch``, each slot's target a plane of its own. ``inside`` is the
    canvas's bin mask, ``bin_mask`` the crop's."""

    appearance: jax.Array  # (Ph, Pw) int32
    geometry: jax.Array  # (Ph, Pw) int32
    inside: jax.Array  # (Ph, Pw) bool
    valid: jax.Array  # (O,) bool
    targets: tuple[jax.Array, ...]  # O x (h, w)
    bin_mask: jax.Array  # (h, w)


class StepData(NamedTuple):
    """A ``LearnBatch`` as the soft loss runs on it: the small arrays of the table stage and the
    loss, and the frames (``step_data`` makes it, once per batch)."""

    counts: jax.Array
    candidates: jax.Array
    valid: jax.Array
    true_counts: jax.Array
    frames: tuple[FrameData, ...]


def step_data(batch: LearnBatch) -> StepData:
    """Split a batch into the arrays ``soft_loss`` runs on (on the device; traceable)."""
    canvas = batch.canvas
    targets = jnp.asarray(batch.targets)
    frames = tuple(
        FrameData(
            jnp.asarray(canvas.appearance[b]),
            jnp.asarray(canvas.geometry[b]),
            jnp.asarray(canvas.bin_mask[b]),
            jnp.asarray(canvas.candidate_valid[b]),
            tuple(targets[b, s] for s in range(targets.shape[1])),
            jnp.asarray(batch.bin_mask[b]),
        )
        for b in range(targets.shape[0])
    )
    small = (batch.counts, canvas.candidates, canvas.candidate_valid, batch.true_counts)
    return StepData(*map(jnp.asarray, small), frames)


def candidate_tables(
    params: Params, counts: jax.Array, candidates: jax.Array, shelf_row: int
) -> jax.Array:
    """Each frame's log tables (B, O, 6, MAX_BINS) of its candidates, from its own
    (leave-one-frame-out) counts (B, N, 6, MAX_BINS)."""
    is_shelf = jnp.arange(counts.shape[1]) == shelf_row
    tables = jax.vmap(likelihood_tables, in_axes=(None, 0, None))(params, counts, is_shelf)
    return jax.vmap(lambda t, rows: t[rows])(tables, candidates)


@functools.partial(jax.jit, static_argnames="shelf_row")
def _joint_tables(params, data: StepData, feature_weights, *, shelf_row: int):
    """Per frame, the two joint tables (O, n) of its candidates; and the posterior sigma."""
    tables = candidate_tables(params, data.counts, data.candidates, shelf_row)
    appearance, geometry = batch_joint_tables(params, tables, feature_weights, data.valid)
    by_frame = tuple((a.T, g.T) for a, g in zip(appearance, geometry))
    return by_frame, constrain(params).posterior_sigma


def _stage(*, shift_add: bool = False):
    """Make a stage written for one frame, ``fun(*frame_args, **shared)``, into one jit-compiled
    call over all frames: each positional argument is a tuple with an entry per frame, keywords
    are shared by the frames; returns a tuple with an entry per frame. A stage of its own stops
    XLA from fusing it into, and computing it again in, every consumer."""

    def decorate(fun):
        @functools.wraps(fun)  # the compiled module is named after the stage
        def over_frames(*per_frame, **shared):
            return tuple(fun(*args, **shared) for args in zip(*per_frame, strict=True))

        return (vjp.shift_add_jit if shift_add else jax.jit)(over_frames)

    return decorate


# Each stage's results are used by the next stage alone, so that JAX's backward pass adds no
# cotangents between stages, and a stage's reduction over the slots (a normaliser) is an output
# of one compiled stage, and its cotangent an input of another: inside one, XLA:CPU would
# compute it again for every slot.


@_stage(shift_add=True)
def _joint_and_normaliser(joint):
    """The object slots' joint factors, and 1 / the sum of every slot's (Bayes' denominator)."""
    return joint[1:], 1.0 / plane_sum(joint)


@_stage(shift_add=True)
def _object_posteriors(joint, inverse_total, frame: FrameData):
    """Bayes' rule: each object slot's posterior on the padded canvas (the shelf's is not
    smoothed: it is 1 minus the objects' after smoothing)."""
    return tuple(jnp.where(frame.inside, p * inverse_total, 0.0) for p in joint)


@_stage()
def _softmax_parts(smoothed_objects, frame: FrameData, *, temperature):
    """The labelling softmax's exponentials by slot (0 for invalid slots; shifted by the
    largest logit, which needs no gradient: the softmax does not depend on it) and 1 / their
    sum. The logits: smoothed posteriors / temperature, the shelf's 1 - the objects'."""
    shelf = 1.0 - plane_sum(smoothed_objects)
    logits = [plane / temperature for plane in (shelf, *smoothed_objects)]
    largest = jax.lax.stop_gradient(functools.reduce(jnp.maximum, logits))
    exps = [jnp.where(frame.valid[s], jnp.exp(z - largest), 0.0) for s, z in enumerate(logits)]
    return tuple(exps), 1.0 / plane_sum(exps)


@_stage()
def _labelling_sums(exps, inverse_sum, frame: FrameData):
    """The soft segments by slot (inside the bin), and per slot (O,) their overlap with the
    truth and their size."""
    scale = inverse_sum * frame.bin_mask
    segments = [e * scale for e in exps]
    overlap = jnp.stack([jnp.sum(seg * t) for seg, t in zip(segments, frame.targets)])
    return overlap, jnp.stack([jnp.sum(seg) for seg in segments])


@jax.jit
def _loss_from_sums(overlaps, sizes, true_counts):
    precision, recall = precision_recall_from_sums(
        jnp.stack(overlaps), jnp.stack(sizes), true_counts
    )
    return 1.0 - soft_f05(precision, recall)


def soft_loss(params, batch, *, shelf_row, feature_weights, temperature, linear=None) -> jax.Array:
    """1 - soft F0.5 of a batch (a ``LearnBatch`` or its ``step_data``): the whole soft pipeline
    as one function of the parameters. ``linear`` = (lookup, blur) replaces the two linear maps
    (default ``vjp.lookup, vjp.blur``; ``vjp.joint_planes, vjp.blur_planes`` leave their
    transposes to JAX)."""
    lookup, blur = linear or (vjp.lookup, vjp.blur)
    data = batch if isinstance(batch, StepData) else step_data(batch)
    small = data._replace(frames=())  # the table stage needs none of the images
    tables, sigma = _joint_tables(params, small, feature_weights, shelf_row=shelf_row)
    frames = data.frames
    codes = tuple((frame.appearance, frame.geometry) for frame in frames)
    joint, inverse_total = zip(*_joint_and_normaliser(lookup(tables, codes)), strict=True)
    smoothed = blur(_object_posteriors(joint, inverse_total, frames), sigma)
    exps, inverse_sum = zip(*_softmax_parts(smoothed, frames, temperature=temperature), strict=True)
    sums = _labelling_sums(exps, inverse_sum, frames)
    overlaps, sizes = zip(*sums, strict=True)
    return _loss_from_sums(overlaps, sizes, data.true_counts)


def loss_and_grad(
    params: Params, batch, *, shelf_row: int, feature_weights, temperature: float
) -> tuple[jax.Array, Params]:
    """``jax.value_and_grad(soft_loss)``: (loss, gradient as ``Params``) of a batch (its
    ``step_data``, made once, or the ``LearnBatch``). Not itself jit-compiled (its stages are:
    so they stay apart); it may be."""
    return jax.value_and_grad(soft_loss)(
        params,
        batch,
        shelf_row=shelf_row,
        feature_weights=feature_weights,
        temperature=temperature,
    )


def pair_sums(segments: jax.Array, targets: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Per (frame, slot) of segments (B, O, h, w): the soft overlap with the truth and the soft
    size, each (B, O)."""
    return jnp.sum(segments * targets, axis=(2, 3)), jnp.sum(segments, axis=(2, 3))


def precision_recall_from_sums(
    overlap: jax.Array, predicted: jax.Array, true_counts: jax.Array
) -> tuple[jax.Array, jax.Array]:
    """Mean soft precision and recall over the pairs (slots with ``true_counts > 0``)."""
    is_pair = true_counts > 0
    precision = overlap / jnp.maximum(predicted, 1e-6)
    recall = overlap / jnp.maximum(true_counts, 1.0)
    pairs = jnp.maximum(jnp.sum(is_pair), 1)

    def mean(values):
        return jnp.sum(jnp.where(is_pair, values, 0.0)) / pairs

    return mean(precision), mean(recall)


def soft_precision_recall(segments: jax.Array, batch: LearnBatch) -> tuple[jax.Array, jax.Array]:
    """Mean soft precision and recall over the batch's (frame, target) pairs, from soft
    segments (B, O, h, w)."""
    return precision_recall_from_sums(*pair_sums(segments, batch.targets), batch.true_counts)


def soft_f05(precision: jax.Array, recall: jax.Array) -> jax.Array:
    """F0.5 of a mean precision and a mean recall (differentiable)."""
    return 1.25 * precision * recall / jnp.maximum(0.25 * precision + recall, 1e-9)
