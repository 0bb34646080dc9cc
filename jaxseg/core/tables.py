"""From labelled pixels to likelihood tables.

``count_histograms`` pools the feature codes of every object's labelled pixels over the training
frames (host, NumPy); ``likelihood_tables`` turns the counts into log-likelihood tables as a pure
JAX function of the parameters: smoothing, normalisation, the uniform mixture (docs/method.md).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import jax
import jax.numpy as jnp
import numpy as np

from ..features import FEATURES, N_BINS, FeatureImages
from .params import SMOOTHED, Params, constrain

MAX_BINS = max(N_BINS.values())
HUE_BINS = 180


def count_histograms(
    features: Sequence[FeatureImages],
    masks: Sequence[Mapping[str, np.ndarray]],
    objects: Sequence[str],
) -> np.ndarray:
    """Pooled feature histograms, shape (len(objects), 6, MAX_BINS), float64 counts.

    Args:
      features: the feature images of the training frames.
      masks: per frame, crop-sized boolean masks of the labelled objects (the shelf included).
      objects: the row order of the result; objects absent from every frame keep zero counts.
    """
    counts = np.zeros((len(objects), len(FEATURES), MAX_BINS))
    row = {name: index for index, name in enumerate(objects)}
    for frame_features, frame_masks in zip(features, masks, strict=True):
        for name, mask in frame_masks.items():
            pixels = mask & frame_features.bin_mask
            for f in range(len(FEATURES)):
                codes = frame_features.codes[f][pixels]
                codes = codes[codes >= 0]
                counts[row[name], f] += np.bincount(codes, minlength=MAX_BINS)[:MAX_BINS]
    return counts


def gaussian(offsets: jax.Array, sigma: jax.Array) -> jax.Array:
    return jnp.exp(-0.5 * jnp.square(offsets / sigma))


def circular_smoothing(n: int, sigma: jax.Array) -> jax.Array:
    """(n, n) matrix M with (M @ h)[i] = sum_k w_k h[(i + k) mod n], w a normalised Gaussian."""
    index = jnp.arange(n)
    offset = (index[None, :] - index[:, None]) % n
    weights = sum(gaussian(offset + shift, sigma) for shift in (-n, 0, n))
    return weights / weights.sum(axis=1, keepdims=True)


def clamped_smoothing(n: int, sigma: jax.Array) -> jax.Array:
    """(n, n) matrix M with (M @ h)[i] = sum_k w_k h[clip(i + k, 0, n - 1)] (edge-clamped)."""
    offsets = jnp.arange(-n, n + 1)
    weights = gaussian(offsets, sigma)
    weights = weights / weights.sum()
    cumulative = jnp.cumsum(weights)  # cumulative[m] = sum of weights with offset <= m - n
    index = jnp.arange(n)
    matrix = weights[index[None, :] - index[:, None] + n]
    below = cumulative[n - index]  # all offsets k <= -i land on bin 0
    above = 1.0 - cumulative[2 * n - 2 - index]  # all offsets k >= n - 1 - i land on bin n - 1
    return matrix.at[:, 0].set(below).at[:, n - 1].set(above)


def _normalise_and_mix(smoothed: jax.Array, p_uni: jax.Array) -> jax.Array:
    """Rows to distributions (uniform where a row is empty), mixed with the uniform."""
    n = smoothed.shape[-1]
    total = smoothed.sum(axis=-1, keepdims=True)
    has_data = total > 0
    distribution = jnp.where(has_data, smoothed / jnp.where(has_data, total, 1.0), 1.0 / n)
    return p_uni / n + (1.0 - p_uni) * distribution


def likelihood_tables(params: Params, counts: jax.Array, is_shelf: jax.Array) -> jax.Array:
    """Log-likelihood tables (O, 6, MAX_BINS); bins beyond a feature's range hold 0.

    Args:
      params: the parameter pytree.
      counts: (O, 6, MAX_BINS) pooled histograms from ``count_histograms``.
      is_shelf: (O,) bool, True for the shelf row (its dist2shelf is a half-Gaussian; every
        object's is flat).
    """
    natural = constrain(params)
    sigma = dict(zip(SMOOTHED, natural.table_sigma))
    p_uni = dict(zip(FEATURES, natural.p_uni))
    tables = []
    for f, name in enumerate(FEATURES):
        n = N_BINS[name]
        histogram = counts[:, f, :n]
        if name == "color":
            hue = histogram[:, :HUE_BINS] @ circular_smoothing(HUE_BINS, sigma["hue"]).T
            rest = histogram[:, HUE_BINS:] @ clamped_smoothing(n - HUE_BINS, sigma["achromatic"]).T
            histogram = jnp.concatenate([hue, rest], axis=1)
        elif name == "dist2shelf":
            shelf = gaussian(jnp.arange(n, dtype=jnp.float32), sigma["dist2shelf"])
            histogram = jnp.where(is_shelf[:, None], shelf[None, :], 1.0)
        elif name in ("height3d", "height2d"):
            histogram = histogram @ clamped_smoothing(n, sigma[name]).T
        log_table = jnp.log(_normalise_and_mix(histogram, p_uni[name]))
        tables.append(jnp.pad(log_table, ((0, 0), (0, MAX_BINS - n))))
    return jnp.stack(tables, axis=1)
