"""The dense JAX stages, each checked three ways in the manner of dm_pix's tests: eagerly against
its NumPy / OpenCV transcription in tests/reference.py (tolerances stated per stage), under
``jax.jit`` equal to eager, and under ``jax.vmap`` equal to a Python loop over the examples.

A stage is one abstract body (``StageChecks.test_*``) that builds the stage's examples; the three
subclasses say how it is run. Examples of one stage share their shapes, so each stage compiles
once per way; eager runs compile each primitive once, and the later classes reuse them.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg import constrain, make_params
from jaxseg.core.blur import RADIUS, blur_valid, gaussian_kernel, reflect_pad
from jaxseg.core.params import SMOOTHED, Params, paper_params
from jaxseg.core.posterior import Canvas, log_priors, posteriors_from_tables
from jaxseg.core.tables import MAX_BINS, _normalise_and_mix, likelihood_tables
from jaxseg.features import FEATURES, N_BINS
from jaxseg.pipeline import build_canvas

from . import reference
from .test_posterior import random_features

TRANSFORM_TOLERANCE = 1e-6  # jit against eager, vmap against a loop: float32 reassociation only


class Stage(NamedTuple):
    """One JAX stage and its examples.

    function: the stage on one example's arguments.
    examples: argument tuples, all of the same shapes.
    in_axes: per argument, 0 if the examples differ in it (vmap maps over it), None if shared.
    expected: returns the reference outputs, one per example (float64 NumPy).
    atol, rtol: the tolerance against the reference.
    """

    function: Callable[..., jax.Array]
    examples: Sequence[tuple[Any, ...]]
    in_axes: tuple[int | None, ...]
    expected: Callable[[], list[np.ndarray]]
    atol: float
    rtol: float = 0.0


def stacked(examples, in_axes):
    """The examples as one batch: mapped arguments stacked, shared ones taken once."""
    batch = []
    for position, axis in enumerate(in_axes):
        values = [example[position] for example in examples]
        if axis is None:
            assert all(value is values[0] for value in values), "a shared argument differs"
            batch.append(values[0])
        else:
            batch.append(jax.tree.map(lambda *leaves: jnp.stack(leaves), *values))
    return batch


def natural(params: Params) -> tuple[dict[str, float], dict[str, float]]:
    """The table sigmas and p_uni of a parameter set, as the transcription takes them."""
    values = constrain(params)
    sigma = {name: float(v) for name, v in zip(SMOOTHED, values.table_sigma)}
    return sigma, {name: float(v) for name, v in zip(FEATURES, values.p_uni)}


def random_counts(rng, objects=4):
    """Sparse pooled histograms (objects, 6, MAX_BINS); the last object has no depth pixels."""
    counts = np.zeros((objects, len(FEATURES), MAX_BINS), np.float32)
    for f, name in enumerate(FEATURES):
        n = N_BINS[name]
        counts[:, f, :n] = rng.poisson(3.0, (objects, n)) * (rng.random((objects, n)) < 0.3)
    counts[-1, FEATURES.index("height3d")] = 0  # must fall back to the uniform, not NaN
    return counts


PARAMS = (
    paper_params(),
    make_params(table_sigma={"hue": 7.0, "height3d": 1.5}, p_uni={"color": 0.05, "height2d": 0.3}),
    make_params(trust={"color": 0.5, "height3d": 2.0}, shelf_prior=1.5),
)
IS_SHELF = jnp.array([True, False, False, False])


@functools.cache
def tables_stage() -> Stage:
    """Smoothing, normalisation and uniform mixture of pooled counts, per parameter set."""
    rng = np.random.default_rng(0)
    examples = [(params, jnp.asarray(random_counts(rng)), IS_SHELF) for params in PARAMS]

    @functools.cache
    def expected():
        return [
            reference.likelihood_tables(np.asarray(counts), np.asarray(shelf), *natural(params))
            for params, counts, shelf in examples
        ]

    # float32 against float64: 2e-5 absolute on log likelihoods, i.e. relative on likelihoods
    return Stage(likelihood_tables, examples, (0, 0, None), expected, atol=2e-5)


@functools.cache
def mixture_stage() -> Stage:
    """Rows of smoothed histograms to distributions mixed with the uniform; one row empty."""
    rng = np.random.default_rng(1)
    examples = []
    for p_uni in (0.2, 0.05, 0.8):
        histogram = rng.random((3, 20)) * (rng.random((3, 20)) < 0.5)
        histogram[1] = 0.0
        examples.append((jnp.asarray(histogram, jnp.float32), jnp.float32(p_uni)))

    @functools.cache
    def expected():
        return [
            np.stack([reference.uniform_mixture(row, float(p)) for row in np.asarray(h, float)])
            for h, p in examples
        ]

    return Stage(_normalise_and_mix, examples, (0, 0), expected, atol=0.0, rtol=1e-6)


@functools.cache
def prior_stage() -> Stage:
    """The shelf's prior in slot 0, objects' 1, padding slots excluded (log 0)."""
    valid = ([True, True, True, False], [True, True, True, True], [True, False, False, False])
    examples = [(params, jnp.array(v)) for params, v in zip(PARAMS, valid)]

    @functools.cache
    def expected():
        return [
            reference.log_prior(float(constrain(params).shelf_prior), np.asarray(v))
            for params, v in examples
        ]

    return Stage(log_priors, examples, (0, 0), expected, atol=0.0, rtol=1e-6)


@functools.cache
def posterior_stage() -> Stage:
    """Bayes over a frame's candidates from their log tables and the frame's codes, per
    parameter set and feature subset; the crop (9 x 14) lies on a larger canvas, whose margin
    must not leak in."""
    rng = np.random.default_rng(2)
    rows = [0, 1, 3]  # the shelf, then two of the three objects
    is_shelf = np.arange(4) == 0
    subsets = (FEATURES, FEATURES, ("color", "edge"))
    frames = [random_features(rng, (9, 14)) for _ in PARAMS]
    examples = []
    for params, features, frame in zip(PARAMS, subsets, frames):
        tables = reference.likelihood_tables(random_counts(rng), is_shelf, *natural(params))[rows]
        canvas = build_canvas([frame], [rows], (12, 16))
        weights = jnp.asarray([name in features for name in FEATURES], jnp.float32)
        pixels = (canvas.appearance[0], canvas.geometry[0], canvas.bin_mask[0])
        examples.append((params, weights, jnp.asarray(tables, jnp.float32), *pixels))

    def posterior(params, weights, tables, appearance, geometry, bin_mask):
        valid = jnp.ones((1, len(rows)), bool)
        canvas = Canvas(appearance[None], geometry[None], bin_mask[None], None, valid)
        full = posteriors_from_tables(params, tables[None], weights, canvas)[0]
        return full[:, RADIUS : RADIUS + 9, RADIUS : RADIUS + 14]

    @functools.cache
    def expected():
        out = []
        for (params, weights, tables, *_), frame in zip(examples, frames):
            values = constrain(params)
            prior = [float(values.shelf_prior)] + [1.0] * (len(rows) - 1)
            exponents = np.asarray(weights) * np.asarray(values.trust)
            likelihoods = np.exp(np.asarray(tables, np.float64))
            out.append(
                reference.posterior(frame.codes, frame.bin_mask, likelihoods, prior, exponents)
            )
        return out

    # float32 JAX against float64 NumPy: 1e-5 absolute on posteriors in [0, 1]
    return Stage(posterior, examples, (0, 0, 0, 0, 0, 0), expected, atol=1e-5)


BLUR_RADIUS = 4  # the stage is the same for any radius; a short kernel keeps eager runs cheap


@functools.cache
def blur_stage() -> Stage:
    """The shift-add Gaussian of a REFLECT_101-padded image, sigma traced; cv2 as reference."""
    rng = np.random.default_rng(3)
    examples = []
    for sigma in (1.5, 2.5, 0.8):
        image = rng.random((2, 13, 17)).astype(np.float32)
        examples.append((jnp.asarray(reflect_pad(image, BLUR_RADIUS)), jnp.float32(sigma)))

    def blur(padded, sigma):  # gaussian_blur without its jit
        return blur_valid(padded, gaussian_kernel(sigma, BLUR_RADIUS))

    @functools.cache
    def expected():
        out = []
        for padded, sigma in examples:
            image = np.asarray(padded)[:, BLUR_RADIUS:-BLUR_RADIUS, BLUR_RADIUS:-BLUR_RADIUS]
            out.append(np.stack([reference.blur(c, float(sigma), BLUR_RADIUS) for c in image]))
        return out

    # float32 on values in [0, 1], REFLECT_101 borders: 1e-5 absolute
    return Stage(blur, examples, (0, 0), expected, atol=1e-5)


class StageChecks:
    """One test per stage; a subclass's ``check`` says how the stage is run and compared."""

    def check(self, stage: Stage) -> None:
        raise NotImplementedError

    @pytest.mark.slow
    def test_likelihood_tables(self):
        self.check(tables_stage())

    @pytest.mark.slow
    def test_uniform_mixture(self):
        self.check(mixture_stage())

    def test_shelf_prior(self):
        self.check(prior_stage())

    @pytest.mark.slow
    def test_posteriors(self):
        self.check(posterior_stage())

    @pytest.mark.slow
    def test_gaussian_blur(self):
        self.check(blur_stage())


def eager(stage: Stage, args) -> np.ndarray:
    """The stage run op by op (it holds no jit of its own)."""
    return np.asarray(stage.function(*args))


class TestAgainstReference(StageChecks):
    """Eager (no jit), each example against its transcription, with the stage's tolerance."""

    def check(self, stage):
        for args, expected in zip(stage.examples, stage.expected(), strict=True):
            got = eager(stage, args)
            assert got.shape == expected.shape
            np.testing.assert_allclose(got, expected, atol=stage.atol, rtol=stage.rtol)


class TestJitEqualsEager(StageChecks):
    """Under ``jax.jit``, each example equal to its eager run."""

    def check(self, stage):
        jitted = jax.jit(stage.function)
        for args in stage.examples:
            np.testing.assert_allclose(
                np.asarray(jitted(*args)),
                eager(stage, args),
                atol=TRANSFORM_TOLERANCE,
                rtol=TRANSFORM_TOLERANCE,
            )


class TestVmapEqualsLoop(StageChecks):
    """Under ``jax.jit(jax.vmap(...))`` over all examples, equal to eager runs one by one."""

    def check(self, stage):
        mapped = jax.jit(jax.vmap(stage.function, in_axes=stage.in_axes))
        got = np.asarray(mapped(*stacked(stage.examples, stage.in_axes)))
        looped = np.stack([eager(stage, args) for args in stage.examples])
        np.testing.assert_allclose(got, looped, atol=TRANSFORM_TOLERANCE, rtol=TRANSFORM_TOLERANCE)


@pytest.mark.slow
def test_the_examples_of_each_stage_differ():
    """A vmap over identical examples would hide a mapped axis taken as shared."""
    for stage in (tables_stage(), mixture_stage(), prior_stage(), posterior_stage(), blur_stage()):
        outputs = stage.expected()
        assert not any(np.allclose(outputs[0], other) for other in outputs[1:])
