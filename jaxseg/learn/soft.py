"""The soft pipeline that ``jaxseg learn`` differentiates: tables -> posteriors -> smoothing -> a
softmax labelling over the candidates, and the soft F0.5 of the pairs' mean precision and mean
recall (``soft_loss``; docs/learning.md). ``gradient.loss_and_grad`` computes the same faster.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp

from ..blur import blur_valid, gaussian_kernel
from ..params import Params, constrain
from ..posterior import Canvas, plane_sum, posteriors_from_tables
from ..tables import likelihood_tables


class LearnBatch(NamedTuple):
    """Training frames on one canvas, with what the soft loss needs.

    Attributes:
      canvas: the frames' codes (see ``jaxseg.posterior.Canvas``).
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


def candidate_tables(
    params: Params, counts: jax.Array, candidates: jax.Array, shelf_row: int
) -> jax.Array:
    """Each frame's log tables (B, O, 6, MAX_BINS) of its candidates, from its own
    (leave-one-frame-out) counts (B, N, 6, MAX_BINS)."""
    is_shelf = jnp.arange(counts.shape[1]) == shelf_row
    tables = jax.vmap(likelihood_tables, in_axes=(None, 0, None))(params, counts, is_shelf)
    return jax.vmap(lambda t, rows: t[rows])(tables, candidates)


def batch_posteriors(
    params: Params, batch: LearnBatch, *, shelf_row: int, feature_weights: jax.Array
) -> jax.Array:
    """Posteriors (B, O, Ph, Pw), each frame with its leave-one-frame-out tables."""
    tables = candidate_tables(params, batch.counts, batch.canvas.candidates, shelf_row)
    return posteriors_from_tables(params, tables, feature_weights, batch.canvas)


def segments_from_smoothed(smoothed_objects: jax.Array, batch: LearnBatch, temperature: float):
    """Soft labelling (B, O, h, w) from the objects' smoothed posteriors (B, O - 1, h, w)."""
    shelf = 1.0 - plane_sum([smoothed_objects[:, s] for s in range(smoothed_objects.shape[1])])
    smoothed = jnp.concatenate([shelf[:, None], smoothed_objects], axis=1)
    valid = batch.canvas.candidate_valid
    return masked_softmax(smoothed / temperature, valid) * batch.bin_mask[:, None]


def soft_loss(params, batch, *, shelf_row, feature_weights, temperature) -> jax.Array:
    """1 - soft F0.5 of the batch: the whole soft pipeline as one function of the parameters."""
    posterior = batch_posteriors(
        params, batch, shelf_row=shelf_row, feature_weights=feature_weights
    )
    taps = gaussian_kernel(constrain(params).posterior_sigma)
    segments = segments_from_smoothed(blur_valid(posterior[:, 1:], taps), batch, temperature)
    return 1.0 - soft_f05(*soft_precision_recall(segments, batch))


def masked_softmax(logits: jax.Array, valid: jax.Array) -> jax.Array:
    """Softmax over the candidate axis of (B, O, h, w), invalid slots (B, O) excluded; written
    plane by plane (XLA:CPU reduces over a leading axis several times slower)."""
    planes = [logits[:, slot] for slot in range(logits.shape[1])]
    largest = functools.reduce(jnp.maximum, planes)
    exps = [
        jnp.where(valid[:, slot, None, None], jnp.exp(plane - largest), 0.0)
        for slot, plane in enumerate(planes)
    ]
    inverse_total = 1.0 / plane_sum(exps)
    return jnp.stack([e * inverse_total for e in exps], axis=1)


def pair_sums(segments: jax.Array, targets: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Per (frame, slot): the soft overlap with the truth and the soft size, each (B, O)."""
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
    """Mean soft precision and recall over the batch's (frame, target) pairs."""
    return precision_recall_from_sums(*pair_sums(segments, batch.targets), batch.true_counts)


def soft_f05(precision: jax.Array, recall: jax.Array) -> jax.Array:
    """F0.5 of a mean precision and a mean recall (differentiable)."""
    return 1.25 * precision * recall / jnp.maximum(0.25 * precision + recall, 1e-9)
