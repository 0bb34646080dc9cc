"""The soft pipeline's two image-sized linear maps with their transposes given to JAX
(``jax.custom_vjp``), where XLA:CPU's own are slow: the table lookup (each pixel's joint factor,
the product of its entries in a frame's two joint tables), whose transpose is a segment sum (a
scatter-add) per table of the cotangent times the other table's entry; and the Gaussian blur,
whose transpose is the same blur with the flipped kernel over the zero-padded cotangent, sigma's
cotangent coming through the kernel's derivative.

Both work on tuples over frames of tuples over candidate slots of (h, w) planes, one jit-compiled
call for all frames (docs/performance.md says why); ``joint_planes`` and ``blur_planes`` are the
same maps written plainly, for JAX's own autodiff (the tests compare the two).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from ..core.blur import RADIUS, correlate, gaussian_kernel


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


def shift_add_jit(fun, **jit_options):
    """``jax.jit`` with ``shift_add_options()``, decided at the first call (importing jaxseg
    must not start JAX's backend); a plain ``jax.jit`` inside another jit (whose options hold)."""
    compiled = None
    nested = jax.jit(fun, **jit_options)

    @functools.wraps(fun)
    def call(*args, **kwargs):
        nonlocal compiled
        if compiled is None:
            compiled = jax.jit(fun, compiler_options=shift_add_options(), **jit_options)
        try:
            return compiled(*args, **kwargs)
        except ValueError as error:  # raised while tracing, before anything runs
            if "compiler_options" not in str(error):
                raise
            return nested(*args, **kwargs)

    return call


# The table lookup. tables: per frame its two joint tables (O, n_a) and (O, n_g); codes: per
# frame its two (h, w) int32 code images. Result: per frame the O planes
# appearance[slot][appearance codes] * geometry[slot][geometry codes], the joint factors.


def joint_planes(tables, codes):
    """Per frame, each slot's joint factor at each pixel: the product of its entries in the
    two tables (plain JAX)."""
    return tuple(
        _factors(frame_tables, frame_codes)[0]
        for frame_tables, frame_codes in zip(tables, codes, strict=True)
    )


def _factors(frame_tables, frame_codes):
    """One frame's joint factors, and each table's entries by slot."""
    (appearance, geometry), (appearance_codes, geometry_codes) = frame_tables, frame_codes
    by_appearance = [row[appearance_codes] for row in appearance]
    by_geometry = [row[geometry_codes] for row in geometry]
    return tuple(a * g for a, g in zip(by_appearance, by_geometry)), by_appearance, by_geometry


@jax.custom_vjp
def lookup(tables, codes):
    """``joint_planes``, transposed by segment sums: the cotangent of a table's entry is the
    sum, over the pixels with its code, of the factor's cotangent times the other table's
    entry."""
    return _joint_planes(tables, codes)


_joint_planes = shift_add_jit(joint_planes)


@shift_add_jit
def _lookup_forward_stage(tables, codes):
    return tuple(_factors(t, c) for t, c in zip(tables, codes, strict=True))


def _lookup_forward(tables, codes):
    per_frame = _lookup_forward_stage(tables, codes)
    return tuple(f[0] for f in per_frame), (tables, codes, tuple(f[1:] for f in per_frame))


@shift_add_jit
def _segment_sums(tables, codes, entries, cotangents):
    """Per frame and table, (O, n): each entry's sum of cotangent x other entry at its code's
    pixels."""

    def sums(table, c, cts, others):
        flat, size = c.ravel(), table.shape[-1]
        pairs = zip(cts, others, strict=True)
        return jnp.stack([jax.ops.segment_sum((d * o).ravel(), flat, size) for d, o in pairs])

    return tuple(
        (sums(t[0], c[0], ct, e[1]), sums(t[1], c[1], ct, e[0]))
        for t, c, e, ct in zip(tables, codes, entries, cotangents, strict=True)
    )


def _lookup_backward(residuals, cotangents):
    tables, codes, entries = residuals
    return _segment_sums(tables, codes, entries, cotangents), None  # codes are integers


lookup.defvjp(_lookup_forward, _lookup_backward)


# The blur. planes: per frame a tuple of (h + 2r, w + 2r) planes; sigma: the Gaussian's standard
# deviation in pixels, on the 2r + 1 taps. Result: per frame, the (h, w) blurred planes.


def blur_planes(planes, sigma):
    """Each plane's separable Gaussian blur, "valid" (plain JAX)."""
    taps = gaussian_kernel(sigma, RADIUS)
    return tuple(tuple(correlate(correlate(x, taps, -1), taps, -2) for x in p) for p in planes)


def kernels(sigma: jax.Array) -> tuple[jax.Array, jax.Array]:
    """The blur's taps and their derivative in sigma."""
    return jax.jvp(lambda s: gaussian_kernel(s, RADIUS), (sigma,), (jnp.ones_like(sigma),))


@jax.custom_vjp
def blur(planes, sigma):
    """``blur_planes``, transposed by blurs with the flipped kernel."""
    return _vertical(_horizontal_only(planes, sigma), sigma)


@shift_add_jit
def _horizontal_only(planes, sigma):
    taps = kernels(sigma)[0]
    return tuple(tuple(correlate(x, taps, -1) for x in p) for p in planes)


@shift_add_jit
def _horizontal(planes, sigma):
    """u = H x and u' = H' x (the horizontal pass and its derivative in sigma), per plane."""
    taps, derivative = kernels(sigma)
    return (
        tuple(tuple(correlate(x, taps, -1) for x in p) for p in planes),
        tuple(tuple(correlate(x, derivative, -1) for x in p) for p in planes),
    )


@shift_add_jit
def _vertical(horizontal, sigma):
    taps = kernels(sigma)[0]
    return tuple(tuple(correlate(u, taps, -2) for u in p) for p in horizontal)


def _blur_forward(planes, sigma):
    horizontal, derivative = _horizontal(planes, sigma)
    return _vertical(horizontal, sigma), (horizontal, derivative, sigma)


@shift_add_jit
def _vertical_transpose(cotangents, sigma):
    """V^T c over the width padded by 2r (so that it arrives padded for H^T) and V'^T c over
    the crop's width, per plane."""
    taps, derivative = kernels(sigma)
    width = 2 * RADIUS

    def both(c):
        padded = jnp.pad(c, width)
        return (
            correlate(padded, taps[::-1], -2),
            correlate(padded[:, width:-width], derivative[::-1], -2),
        )

    return tuple(tuple(both(c) for c in p) for p in cotangents)


@jax.jit
def _sigma_cotangent(transposed, horizontal, derivative):
    """<V'^T c, u> + <V^T c, u'>, summed over frames and planes."""
    width = 2 * RADIUS
    terms = []
    for frame_transposed, frame_u, frame_du in zip(transposed, horizontal, derivative):
        for (plain, by_sigma), u, du in zip(frame_transposed, frame_u, frame_du):
            terms += [jnp.sum(by_sigma * u), jnp.sum(plain[:, width:-width] * du)]
    return sum(terms)


@shift_add_jit
def _horizontal_transpose(transposed, sigma):
    taps = kernels(sigma)[0][::-1]
    return tuple(tuple(correlate(v, taps, -1) for v, _ in p) for p in transposed)


def _blur_backward(residuals, cotangents):
    horizontal, derivative, sigma = residuals
    transposed = _vertical_transpose(cotangents, sigma)
    d_sigma = _sigma_cotangent(transposed, horizontal, derivative)
    return _horizontal_transpose(transposed, sigma), d_sigma.astype(sigma.dtype)


blur.defvjp(_blur_forward, _blur_backward)
