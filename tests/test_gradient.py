"""The soft loss's gradient is JAX's autodiff of it: right against finite differences, the
custom transposes right against JAX's own, and the same under jit."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg.learn import make_batches
from jaxseg.learn.gradient import loss_and_grad, step_data
from jaxseg.learn.soft import soft_loss
from jaxseg.learn.vjp import blur, blur_planes, joint_planes, lookup
from jaxseg.model import fit_model

from .conftest import TRAIN

OPTIONS = dict(feature_weights=np.ones(6), temperature=0.05)  # all six features, as trained
PLAIN = (joint_planes, blur_planes)  # the two linear maps with JAX's own transposes


@pytest.fixture(scope="module")
def small(synthetic_prepared):
    """The two synthetic training frames ``TRAIN`` (every object, 7 pairs) in one batch, as
    tests/test_learn.py trains on them (the same compiled shapes)."""
    train = synthetic_prepared._replace(
        frames=[synthetic_prepared.frames[i] for i in TRAIN],
        features=[synthetic_prepared.features[i] for i in TRAIN],
    )
    model = fit_model(train.frames, train.features)
    return model, make_batches(train, model, batch_size=2)[0]


@pytest.fixture
def x64():
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", False)


def _float64(tree):
    def convert(x):
        floating = jnp.issubdtype(jnp.asarray(x).dtype, jnp.floating)
        return jnp.asarray(x, jnp.float64) if floating else x

    return jax.tree.map(convert, tree)


def _start(model):
    """The model's parameters with a narrower blur than the paper's (sigma gets a gradient)."""
    return model.params._replace(log_posterior_sigma=jnp.log(jnp.float32(3.3)))


def _dot(gradient, direction):
    pairs = zip(jax.tree.leaves(gradient), jax.tree.leaves(direction))
    return sum(jnp.vdot(g, d) for g, d in pairs)


def test_the_gradient_equals_central_finite_differences_in_float64(small, x64):
    """Three random directions: the gradient's projection to 1e-5 of central differences of
    the loss; and every entry to 1e-9 of plain autodiff (JAX's own transposes)."""
    model, batch = small
    params, data = _float64(_start(model)), step_data(_float64(batch))
    options = dict(shelf_row=model.shelf_row, **OPTIONS)
    loss, gradient = loss_and_grad(params, data, **options)
    plain = jax.jit(jax.value_and_grad(functools.partial(soft_loss, linear=PLAIN, **options)))
    plain_loss, plain_gradient = plain(params, data)
    assert float(loss) == pytest.approx(float(plain_loss), rel=1e-12)
    for got, expected in zip(gradient, plain_gradient):
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-13)
    rng = np.random.default_rng(1)
    for _ in range(3):
        direction = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), params)
        step = 1e-5
        plus = jax.tree.map(lambda p, d: p + step * d, params, direction)
        minus = jax.tree.map(lambda p, d: p - step * d, params, direction)
        finite = (soft_loss(plus, data, **options) - soft_loss(minus, data, **options)) / (2 * step)
        assert float(_dot(gradient, direction)) == pytest.approx(float(finite), rel=1e-5, abs=1e-9)
    assert abs(float(gradient.log_posterior_sigma)) > 1e-6  # the blur's sigma gets a gradient
    assert float(jnp.abs(gradient.log_trust).max()) > 1e-6  # and the tables' parameters


def test_float32_gradient_is_float64_autodiffs_to_1e_4_of_the_largest_entry(small):
    model, batch = small
    options = dict(shelf_row=model.shelf_row, **OPTIONS)
    loss, gradient = loss_and_grad(_start(model), step_data(batch), **options)
    assert gradient.log_trust.dtype == jnp.float32
    jax.config.update("jax_enable_x64", True)
    try:
        plain = jax.value_and_grad(functools.partial(soft_loss, linear=PLAIN, **options))
        want_loss, want = jax.jit(plain)(_float64(_start(model)), step_data(_float64(batch)))
        want_loss, want = float(want_loss), jax.tree.map(np.asarray, want)
    finally:
        jax.config.update("jax_enable_x64", False)
    assert float(loss) == pytest.approx(want_loss, abs=1e-6)
    scale = max(float(np.abs(leaf).max()) for leaf in jax.tree.leaves(want))
    for got, expected in zip(gradient, want):
        np.testing.assert_allclose(got, expected, atol=1e-4 * scale)


def test_jit_compiled_loss_and_gradient_equal_the_staged_ones(small):
    model, batch = small
    options = dict(shelf_row=model.shelf_row, **OPTIONS)
    data = step_data(batch)
    staged = loss_and_grad(_start(model), data, **options)
    compiled = jax.jit(functools.partial(loss_and_grad, **options))(_start(model), data)
    for got, expected in zip(jax.tree.leaves(compiled), jax.tree.leaves(staged)):
        np.testing.assert_allclose(got, expected, rtol=1e-5, atol=1e-7)
    whole = loss_and_grad(_start(model), batch, **options)  # a LearnBatch, split inside
    for got, expected in zip(jax.tree.leaves(whole), jax.tree.leaves(staged)):
        np.testing.assert_array_equal(got, expected)


def _vjps(function, primals, cotangents):
    return jax.vjp(function, *primals)[1](cotangents)


def test_lookup_transpose_is_jaxs_scatter_add(x64):
    rng = np.random.default_rng(0)
    sizes = (7, 5)
    tables = tuple(tuple(jnp.asarray(rng.random((3, n))) for n in sizes) for _ in range(2))
    codes = tuple(
        tuple(jnp.asarray(rng.integers(0, n, (6, 9)), jnp.int32) for n in sizes) for _ in range(2)
    )
    looked_up = lookup(tables, codes)
    assert all(
        jax.tree.leaves(jax.tree.map(np.array_equal, looked_up, joint_planes(tables, codes)))
    )
    cotangents = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), looked_up)
    got = _vjps(lambda t: lookup(t, codes), (tables,), cotangents)
    want = _vjps(lambda t: joint_planes(t, codes), (tables,), cotangents)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert float(jnp.abs(got[0][0][0]).max()) > 0


@pytest.mark.parametrize("sigma", [1.5, 4.0])
def test_blur_transpose_and_sigma_cotangent_are_jaxs(sigma, x64):
    rng = np.random.default_rng(2)
    radius = 15  # the blur's fixed 31 taps
    planes = tuple(
        tuple(jnp.asarray(rng.random((12 + 2 * radius, 17 + 2 * radius))) for _ in range(2))
        for _ in range(2)
    )
    sigma = jnp.float64(sigma)
    np.testing.assert_allclose(
        jnp.stack(jax.tree.leaves(blur(planes, sigma))),
        jnp.stack(jax.tree.leaves(blur_planes(planes, sigma))),
        rtol=1e-12,
    )
    cotangents = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), blur(planes, sigma))
    got = _vjps(blur, (planes, sigma), cotangents)
    want = _vjps(blur_planes, (planes, sigma), cotangents)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
    assert abs(float(got[1])) > 1e-6
