"""Separable Gaussian blur for CPU: shifted slices multiplied and added.

The input comes padded by ``radius`` pixels (the caller fills the margin with the REFLECT_101
continuation), so the blur is a "valid" correlation of static slices, equal to
``cv2.GaussianBlur(image, (2r+1, 2r+1), sigma)`` and far faster on CPU than ``lax.conv``.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

RADIUS = 15  # kernel 31 x 31, as cv2.GaussianBlur(p, (31, 31), 4.0) in the authors' code


def gaussian_kernel(sigma: jax.Array, radius: int = RADIUS) -> jax.Array:
    """Normalised 1D Gaussian taps (2 * radius + 1,), as cv2.getGaussianKernel for sigma > 0.

    >>> import cv2
    >>> np.allclose(gaussian_kernel(4.0), cv2.getGaussianKernel(31, 4.0).ravel())
    True
    """
    offsets = jnp.arange(-radius, radius + 1).astype(jnp.result_type(sigma, jnp.float32))
    taps = jnp.exp(-0.5 * jnp.square(offsets / sigma))
    return taps / taps.sum()


def correlate(x: jax.Array, taps: jax.Array, axis: int) -> jax.Array:
    """Valid correlation along ``axis``: out[i] = sum_k taps[k] * x[i + k]; ``taps[k]`` may be
    a scalar or an array that broadcasts against ``x``."""
    size = x.shape[axis] - taps.shape[0] + 1
    total = None
    for k in range(taps.shape[0]):
        term = taps[k] * jax.lax.slice_in_dim(x, k, k + size, axis=axis)
        total = term if total is None else total + term
    return total


def blur_valid(padded: jax.Array, taps: jax.Array) -> jax.Array:
    """Blur (..., H + 2r, W + 2r) -> (..., H, W) with the separable kernel ``taps`` (2r + 1,).

    >>> image = np.random.default_rng(0).random((20, 30)).astype(np.float32)
    >>> padded = np.pad(image, 3, mode="reflect")  # numpy "reflect" is REFLECT_101
    >>> import cv2
    >>> reference = cv2.GaussianBlur(image, (7, 7), 1.0)
    >>> blurred = jax.jit(blur_valid)(padded, gaussian_kernel(1.0, radius=3))
    >>> bool(np.abs(blurred - reference).max() < 1e-5)
    True
    """
    return correlate(correlate(padded, taps, -1), taps, -2)


@functools.partial(jax.jit, static_argnames="radius")
def gaussian_blur(padded: jax.Array, sigma: jax.Array, radius: int = RADIUS) -> jax.Array:
    """``blur_valid`` with a Gaussian of standard deviation ``sigma`` (traced: one compile serves
    every sigma). The learning differentiates it through ``jaxseg.learn.vjp.blur``."""
    sigma = jnp.asarray(sigma, jnp.result_type(padded.dtype, jnp.float32))
    return blur_valid(padded, gaussian_kernel(sigma, radius))


def correlate_folded(x: jax.Array, taps: jax.Array, axis: int) -> jax.Array:
    """``correlate`` with symmetric ``taps`` (2r + 1,): each pair of mirrored samples is added
    before its one multiplication (r + 1 products instead of 2r + 1; the sums' rounding
    differs from ``correlate``'s by a few units in the last place)."""
    radius = taps.shape[0] // 2
    size = x.shape[axis] - 2 * radius

    def shifted(k):
        return jax.lax.slice_in_dim(x, k, k + size, axis=axis)

    total = taps[radius] * shifted(radius)
    for k in range(radius):
        total = total + taps[k] * (shifted(k) + shifted(2 * radius - k))
    return total


@functools.partial(jax.jit, static_argnames="radius")
def folded_blur(padded: jax.Array, sigma: jax.Array, radius: int = RADIUS) -> jax.Array:
    """``gaussian_blur`` by ``correlate_folded``: the fast dense path's blur, equal to it
    within float rounding (about 3e-7 on values in [0, 1]).

    >>> padded = jnp.ones((1, 40, 50))
    >>> bool(jnp.allclose(folded_blur(padded, 4.0), 1.0))
    True
    """
    sigma = jnp.asarray(sigma, jnp.result_type(padded.dtype, jnp.float32))
    taps = gaussian_kernel(sigma, radius)
    return correlate_folded(correlate_folded(padded, taps, -1), taps, -2)


def reflect_pad(
    image: np.ndarray, radius: int, canvas: tuple[int, int] | None = None
) -> np.ndarray:
    """Pad the last two axes by ``radius`` with REFLECT_101, growing to ``canvas`` + 2 * radius.

    >>> reflect_pad(np.arange(4).reshape(1, 4), 2)[0].tolist()
    [2, 1, 0, 1, 2, 3, 2, 1]
    """
    height, width = image.shape[-2:]
    target = canvas or (height, width)
    if min(height, width) > 1 and image.dtype.name in _CV_TYPES:
        return _border_cv2(image, radius, target)
    for axis, size in zip((-2, -1), target):
        size_now = image.shape[axis]
        widths = [(0, 0)] * image.ndim
        widths[axis] = (radius, size - size_now + radius)
        image = np.pad(image, widths, mode="reflect" if size_now > 1 else "edge")
    return image


_CV_TYPES = ("bool", "uint8", "int8", "uint16", "int16", "int32", "float32", "float64")


def _border_cv2(image: np.ndarray, radius: int, target: tuple[int, int]) -> np.ndarray:
    """``reflect_pad`` by ``cv2.copyMakeBorder`` (the same values, a few times faster)."""
    import cv2

    height, width = image.shape[-2:]
    planes = np.ascontiguousarray(image).reshape(-1, height, width)
    as_cv = planes.view(np.uint8) if image.dtype == bool else planes
    below, right = target[0] - height + radius, target[1] - width + radius
    padded = np.stack(
        [
            cv2.copyMakeBorder(plane, radius, below, radius, right, cv2.BORDER_REFLECT_101)
            for plane in as_cv
        ]
    )
    padded = padded.view(bool) if image.dtype == bool else padded
    return padded.reshape(*image.shape[:-2], *padded.shape[-2:])
