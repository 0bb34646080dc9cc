"""The gradient of the soft loss (``soft.soft_loss``), written out by hand for CPU speed.

``loss_and_grad(params, step_data(batch), ...)`` returns what
``jax.value_and_grad(soft_loss)(params, batch, ...)`` returns (tested against it and against
finite differences), as a sequence of small jit-compiled stages, one call each for all frames.
How and why: docs/learning.md and docs/performance.md.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..blur import RADIUS, correlate, gaussian_kernel
from ..params import Params, constrain
from ..posterior import batch_joint_tables, plane_sum
from .soft import LearnBatch, candidate_tables, precision_recall_from_sums, soft_f05


@functools.cache
def shift_add_options() -> dict:
    """Compiler options for the shift-and-add stages: XLA's YNNPACK fusions off, where this
    jaxlib has the option (older ones refuse it, and do not fuse that way)."""
    options = {"xla_cpu_experimental_ynn_fusion_type": ""}
    try:
        jax.jit(lambda x: x + 1, compiler_options=options).lower(1.0).compile()
    except Exception:  # an option this XLA does not know is refused when compiling
        return {}
    return options


def _shift_add_jit(fun, **jit_options):
    """``jax.jit`` with ``shift_add_options()``, decided at the first call (importing jaxseg
    must not start JAX's backend)."""
    compiled = None

    @functools.wraps(fun)
    def call(*args, **kwargs):
        nonlocal compiled
        if compiled is None:
            compiled = jax.jit(fun, compiler_options=shift_add_options(), **jit_options)
        return compiled(*args, **kwargs)

    return call


class FrameData(NamedTuple):
    """One frame of a ``LearnBatch``, with each slot's target as its own plane (see the note
    above ``_gathers``). ``inside`` is the canvas's bin mask, ``bin_mask`` the crop's."""

    appearance: jax.Array  # (Ph, Pw) int32
    geometry: jax.Array  # (Ph, Pw) int32
    inside: jax.Array  # (Ph, Pw) bool
    valid: jax.Array  # (O,) bool
    targets: tuple[jax.Array, ...]  # O x (h, w)
    bin_mask: jax.Array  # (h, w)


class StepData(NamedTuple):
    """What ``loss_and_grad`` needs of a ``LearnBatch``: the small per-batch arrays of the table
    stage and the loss, and the frames (on the device; made once per batch by ``step_data``)."""

    counts: jax.Array
    candidates: jax.Array
    valid: jax.Array
    true_counts: jax.Array
    frames: tuple[FrameData, ...]


def step_data(batch: LearnBatch) -> StepData:
    """Split a batch into the arrays ``loss_and_grad`` runs on."""
    canvas = batch.canvas
    frames = tuple(
        FrameData(
            jnp.asarray(canvas.appearance[b]),
            jnp.asarray(canvas.geometry[b]),
            jnp.asarray(canvas.bin_mask[b]),
            jnp.asarray(canvas.candidate_valid[b]),
            tuple(jnp.asarray(plane) for plane in np.asarray(batch.targets[b])),
            jnp.asarray(batch.bin_mask[b]),
        )
        for b in range(len(batch.targets))
    )
    small = (batch.counts, canvas.candidates, canvas.candidate_valid, batch.true_counts)
    return StepData(*map(jnp.asarray, small), frames)


def _kernels(sigma: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The blur's taps and their derivative in sigma."""
    return jax.jvp(lambda s: gaussian_kernel(s, RADIUS), (sigma,), (jnp.ones_like(sigma),))


def _tables(params: Params, data: StepData, feature_weights, shelf_row: int):
    """Per frame, the two joint tables (O, n) of its candidates; and the posterior sigma."""
    tables = candidate_tables(params, data.counts, data.candidates, shelf_row)
    appearance, geometry = batch_joint_tables(params, tables, feature_weights, data.valid)
    by_frame = tuple((a.T, g.T) for a, g in zip(appearance, geometry))
    return by_frame, constrain(params).posterior_sigma


@functools.partial(jax.jit, static_argnames="shelf_row")
def _joint_tables(params, data: StepData, feature_weights, *, shelf_row: int):
    return _tables(params, data, feature_weights, shelf_row)


@functools.partial(jax.jit, static_argnames="shelf_row")
def _joint_tables_backward(params, data: StepData, feature_weights, cotangents, *, shelf_row: int):
    def tables(p):
        return _tables(p, data, feature_weights, shelf_row)

    return jax.vjp(tables, params)[1](cotangents)[0]


def _stage(*, shift_add: bool = False, static: tuple[str, ...] = ()):
    """Make a stage written for one frame, ``fun(*frame_args, **shared)``, into one jit-compiled
    call over all frames: each positional argument is a tuple with an entry per frame, keywords
    are shared by the frames (``static`` names the Python-valued ones); returns a tuple with an
    entry per frame. The frames stay separate arrays inside: their stages cannot fuse."""

    def decorate(fun):
        @functools.wraps(fun)  # the compiled module is named after the stage
        def over_frames(*per_frame, **shared):
            return tuple(fun(*args, **shared) for args in zip(*per_frame, strict=True))

        compile_ = _shift_add_jit if shift_add else jax.jit
        return compile_(over_frames, static_argnames=static)

    return decorate


def _unzip(per_frame):
    """A tuple over frames of k-tuples -> k tuples over frames."""
    return tuple(zip(*per_frame, strict=True))


# The image-sized stages work frame by frame, each slot a separate (h, w) plane in a tuple:
# XLA:CPU compiles an elementwise stage that stacks, concatenates or dynamically slices an
# (O, h, w) array into scalar code (2-5x slower); plane by plane, on arrays of their own, it
# vectorises.


@_stage(shift_add=True)
def _gathers(tables, frame: FrameData):
    """Each slot's appearance and geometry table entries at each pixel: two tuples of planes."""
    codes = (frame.appearance, frame.geometry)
    return tuple(tuple(row[c] for row in table) for table, c in zip(tables, codes))


@_stage(shift_add=True)
def _inverse_total(by_appearance, by_geometry):
    return 1.0 / plane_sum([a * g for a, g in zip(by_appearance, by_geometry)])


@_stage(shift_add=True)
def _object_posteriors(by_appearance, by_geometry, inverse_total, frame: FrameData):
    pairs = zip(by_appearance[1:], by_geometry[1:])
    return tuple(jnp.where(frame.inside, a * g * inverse_total, 0.0) for a, g in pairs)


@_stage(shift_add=True)
def _horizontal(objects, *, sigma):
    taps, derivative = _kernels(sigma)
    return (
        tuple(correlate(x, taps, -1) for x in objects),
        tuple(correlate(x, derivative, -1) for x in objects),
    )


@_stage(shift_add=True)
def _vertical(horizontal, *, sigma):
    taps = _kernels(sigma)[0]
    return tuple(correlate(u, taps, -2) for u in horizontal)


def _logits(smoothed_objects, temperature):
    """The labelling's logits by slot: the shelf's smoothed posterior is 1 - the objects'."""
    shelf = 1.0 - plane_sum(smoothed_objects)
    return [plane / temperature for plane in (shelf, *smoothed_objects)]


@_stage(static=("temperature",))
def _softmax_normaliser(smoothed_objects, frame: FrameData, *, temperature):
    """The softmax's shift (the largest logit) and 1 / its sum of exponentials: a stage of their
    own, else XLA computes them again for every slot."""
    logits = _logits(smoothed_objects, temperature)
    largest = functools.reduce(jnp.maximum, logits)
    exps = [jnp.where(frame.valid[s], jnp.exp(z - largest), 0.0) for s, z in enumerate(logits)]
    return largest, 1.0 / plane_sum(exps)


@_stage(static=("temperature",))
def _soft_labelling(smoothed_objects, normaliser, frame: FrameData, *, temperature):
    """Soft segments by slot, as ``soft.segments_from_smoothed``, and per slot (O,) their
    overlap with the truth and their size (``soft.pair_sums``)."""
    largest, inverse_total = normaliser
    scale = inverse_total * frame.bin_mask
    logits = _logits(smoothed_objects, temperature)
    segments = tuple(
        jnp.where(frame.valid[s], jnp.exp(z - largest), 0.0) * scale for s, z in enumerate(logits)
    )
    overlap = jnp.stack([jnp.sum(seg * t) for seg, t in zip(segments, frame.targets)])
    return segments, overlap, jnp.stack([jnp.sum(seg) for seg in segments])


@jax.jit
def _loss_from_sums(overlaps, sizes, true_counts):
    """The loss from every frame's sums, and its cotangents for each frame's sums."""

    def loss(overlap, predicted):
        return 1.0 - soft_f05(*precision_recall_from_sums(overlap, predicted, true_counts))

    value, cotangents = jax.value_and_grad(loss, argnums=(0, 1))(
        jnp.stack(overlaps), jnp.stack(sizes)
    )
    return value, tuple(zip(*cotangents))


@_stage()
def _weighted_mean(segments, d_sums, frame: FrameData):
    """sum_s segment_s * d_segment_s, the softmax backward's mean (a stage of its own: see
    ``_softmax_normaliser``)."""
    d_overlap, d_predicted = d_sums
    slots = zip(segments, frame.targets, d_overlap, d_predicted)
    return plane_sum([seg * (o * t + p) for seg, t, o, p in slots])


@_stage(static=("temperature",))
def _soft_labelling_backward(segments, mean, d_sums, frame: FrameData, *, temperature):
    """The cotangents of the smoothed objects, zero-padded by 2r on every side (the transposed
    passes are full correlations)."""
    d_overlap, d_predicted = d_sums
    d_logits = [
        seg * (o * t + p - mean) / temperature
        for seg, t, o, p in zip(segments, frame.targets, d_overlap, d_predicted)
    ]
    width = 2 * RADIUS
    return tuple(jnp.pad(d - d_logits[0], width) for d in d_logits[1:])  # shelf = 1 - objects


@_stage(shift_add=True)
def _vertical_transpose(padded_cotangents, *, sigma):
    """V^T c over the padded width (so it arrives padded for H^T) and V'^T c over the crop's."""
    taps, derivative = _kernels(sigma)
    width = 2 * RADIUS
    return (
        tuple(correlate(c, taps[::-1], -2) for c in padded_cotangents),
        tuple(correlate(c[:, width:-width], derivative[::-1], -2) for c in padded_cotangents),
    )


@jax.jit
def _sigma_cotangent(transposed, horizontal):
    """<V'^T c, u> + <V^T c, u'> summed over frames and slots."""
    width = 2 * RADIUS
    terms = []
    for (plain, derivative), (u, u_derivative) in zip(transposed, horizontal, strict=True):
        terms += [jnp.sum(vd * x) for vd, x in zip(derivative, u)]
        terms += [jnp.sum(v[:, width:-width] * x) for v, x in zip(plain, u_derivative)]
    return sum(terms)


@_stage(shift_add=True)
def _horizontal_transpose(transposed, *, sigma):
    taps = _kernels(sigma)[0][::-1]
    return tuple(correlate(v, taps, -1) for v in transposed[0])


@_stage(shift_add=True)
def _posterior_mean(objects, d_objects):
    return plane_sum([x * d for x, d in zip(objects, d_objects)])


@_stage(shift_add=True)
def _joint_cotangent(d_objects, mean, inverse_total, frame: FrameData):
    """Bayes' rule backwards: the cotangents of each slot's unnormalised joint factor."""
    d_all = (0.0, *d_objects)  # the shelf's posterior is not smoothed
    return tuple(jnp.where(frame.inside, (d - mean) * inverse_total, 0.0) for d in d_all)


@_stage(shift_add=True, static=("sizes",))
def _table_cotangents(d_joint, factors, frame: FrameData, *, sizes):
    """Per slot, the cotangent of each joint table entry: the sums, over the pixels with that
    code, of the pixel's joint cotangent times the other table's factor. (O, n) twice."""
    by_appearance, by_geometry = factors

    def sums(other_factors, codes, size):
        flat = codes.ravel()
        pairs = zip(d_joint, other_factors)
        return jnp.stack([jax.ops.segment_sum((d * f).ravel(), flat, size) for d, f in pairs])

    return (
        sums(by_geometry, frame.appearance, sizes[0]),
        sums(by_appearance, frame.geometry, sizes[1]),
    )


def loss_and_grad(
    params: Params, data: StepData, *, shelf_row: int, feature_weights, temperature: float
):
    """``jax.value_and_grad(jaxseg.learn.soft.soft_loss)(params, batch, ...)`` for
    ``data = step_data(batch)``, stage by stage.

    Not itself jit-compiled (its stages are); returns (loss, gradient as ``Params``).
    """
    small = data._replace(frames=())  # the table stages need none of the images
    tables, sigma = _joint_tables(params, small, feature_weights, shelf_row=shelf_row)
    frames = data.frames
    factors = _gathers(tables, frames)
    inverse_total = _inverse_total(*_unzip(factors))
    objects = _object_posteriors(*_unzip(factors), inverse_total, frames)
    horizontal = _horizontal(objects, sigma=sigma)
    smoothed = _vertical(_unzip(horizontal)[0], sigma=sigma)
    normaliser = _softmax_normaliser(smoothed, frames, temperature=temperature)
    labelled = _soft_labelling(smoothed, normaliser, frames, temperature=temperature)
    segments, overlaps, sizes = _unzip(labelled)
    loss, d_sums = _loss_from_sums(overlaps, sizes, data.true_counts)

    mean = _weighted_mean(segments, d_sums, frames)
    padded = _soft_labelling_backward(segments, mean, d_sums, frames, temperature=temperature)
    transposed = _vertical_transpose(padded, sigma=sigma)
    d_sigma = _sigma_cotangent(transposed, horizontal)
    d_objects = _horizontal_transpose(transposed, sigma=sigma)
    mean = _posterior_mean(objects, d_objects)
    d_joint = _joint_cotangent(d_objects, mean, inverse_total, frames)
    table_sizes = tuple(table.shape[-1] for table in tables[0])
    d_tables = _table_cotangents(d_joint, factors, frames, sizes=table_sizes)
    grads = _joint_tables_backward(
        params, small, feature_weights, (d_tables, d_sigma), shelf_row=shelf_row
    )
    return loss, grads
