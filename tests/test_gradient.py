"""The soft loss's gradient is JAX's autodiff of it: right against finite differences, the
custom transposes right against JAX's own, and the same under jit.

Compiles, not runs, take the time here: the checks share one small batch (two frames of two
candidates each) and its float64 gradients, computed once."""

import contextlib
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg.learn import make_batches
from jaxseg.learn.gradient import loss_and_grad, step_data
from jaxseg.learn.soft import soft_loss
from jaxseg.learn.vjp import blur, blur_planes, joint_planes, lookup

OPTIONS = dict(feature_weights=np.ones(6), temperature=0.05)  # all six features, as trained
# The two linear maps with JAX's own transposes, each compiled alone (one compile of its
# forward and of its transpose; inside one jit of the whole loss, XLA takes far longer).
PLAIN = (jax.jit(joint_planes), jax.jit(blur_planes))
TINY = (3, 8)  # of the synthetic frames: two candidates each, no object in common


@contextlib.contextmanager
def float64():
    jax.config.update("jax_enable_x64", True)
    try:
        yield
    finally:
        jax.config.update("jax_enable_x64", False)


@pytest.fixture
def x64():
    with float64():
        yield


@pytest.fixture(scope="module")
def tiny(synthetic_prepared, synthetic_model):
    """The synthetic frames ``TINY`` in one batch (2 frames x 3 slots), scored with the session
    model's tables: several frames and objects, as in training, in few planes to compile."""
    train = synthetic_prepared._replace(
        frames=[synthetic_prepared.frames[i] for i in TINY],
        features=[synthetic_prepared.features[i] for i in TINY],
    )
    model = synthetic_model
    (batch,) = make_batches(train, model, batch_size=2, leave_one_out=False)
    return model, batch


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


@pytest.fixture(scope="module")
def in_float64(tiny):
    """The batch and start in float64, the staged loss and gradient (the custom transposes)
    and the plain one (JAX's own transposes) of them, and the plain loss and gradient as a
    function (call it inside ``float64()``)."""
    model, batch = tiny
    options = dict(shelf_row=model.shelf_row, **OPTIONS)
    plain = jax.value_and_grad(functools.partial(soft_loss, linear=PLAIN, **options))
    with float64():
        params, data = _float64(_start(model)), step_data(_float64(batch))
        staged = loss_and_grad(params, data, **options)
        return params, data, staged, plain(params, data), plain


@pytest.mark.slow
def test_the_gradient_equals_central_finite_differences_in_float64(in_float64, x64):
    """Three random directions: the gradient's projection to 1e-5 of central differences of
    the loss; and every entry to 1e-9 of plain autodiff (JAX's own transposes)."""
    params, data, (loss, gradient), (plain_loss, plain_gradient), plain = in_float64
    assert gradient.log_trust.dtype == jnp.float64
    assert float(loss) == pytest.approx(float(plain_loss), rel=1e-12)
    for got, expected in zip(gradient, plain_gradient):
        np.testing.assert_allclose(got, expected, rtol=1e-9, atol=1e-13)
    rng = np.random.default_rng(1)
    for _ in range(3):
        direction = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), params)
        step = 1e-5
        plus = jax.tree.map(lambda p, d: p + step * d, params, direction)
        minus = jax.tree.map(lambda p, d: p - step * d, params, direction)
        # the loss of the plain pipeline (its value and gradient are compiled already)
        finite = (plain(plus, data)[0] - plain(minus, data)[0]) / (2 * step)
        assert float(_dot(gradient, direction)) == pytest.approx(float(finite), rel=1e-5, abs=1e-9)
    assert abs(float(gradient.log_posterior_sigma)) > 1e-6  # the blur's sigma gets a gradient
    assert float(jnp.abs(gradient.log_trust).max()) > 1e-6  # and the tables' parameters


@pytest.mark.slow
def test_float32_gradient_is_float64_autodiffs_to_1e_4_of_the_largest_entry(tiny, in_float64):
    model, batch = tiny
    options = dict(shelf_row=model.shelf_row, **OPTIONS)
    loss, gradient = loss_and_grad(_start(model), step_data(batch), **options)
    assert gradient.log_trust.dtype == jnp.float32
    want_loss, want = in_float64[3]  # plain autodiff in float64
    want_loss, want = float(want_loss), jax.tree.map(np.asarray, want)
    assert float(loss) == pytest.approx(want_loss, abs=1e-6)
    scale = max(float(np.abs(leaf).max()) for leaf in jax.tree.leaves(want))
    for got, expected in zip(gradient, want):
        np.testing.assert_allclose(got, expected, atol=1e-4 * scale)


@pytest.mark.slow
def test_jit_compiled_loss_and_gradient_equal_the_staged_ones(tiny):
    model, batch = tiny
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


@pytest.mark.slow
def test_lookup_transpose_is_jaxs_scatter_add(x64):
    rng = np.random.default_rng(0)
    sizes = (7, 5)
    tables = tuple(tuple(jnp.asarray(rng.random((3, n))) for n in sizes) for _ in range(2))
    codes = tuple(
        tuple(jnp.asarray(rng.integers(0, n, (6, 9)), jnp.int32) for n in sizes) for _ in range(2)
    )
    looked_up = lookup(tables, codes)
    assert all(jax.tree.leaves(jax.tree.map(np.array_equal, looked_up, PLAIN[0](tables, codes))))
    cotangents = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), looked_up)
    got = _vjps(lambda t: lookup(t, codes), (tables,), cotangents)
    want = _vjps(lambda t: PLAIN[0](t, codes), (tables,), cotangents)
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    assert float(jnp.abs(got[0][0][0]).max()) > 0


@jax.jit
def _plain_blur_vjp(planes, sigma, cotangents):
    """JAX's cotangents of ``blur_planes``: the planes' by its own transposes, sigma's as the
    pairing of the cotangents with its forward derivative in sigma (one compile, where
    ``jax.vjp`` of the plain blur's 62 products per plane takes seconds)."""
    (transposed,) = jax.linear_transpose(lambda p: blur_planes(p, sigma), planes)(cotangents)
    one = jnp.ones_like(sigma)
    _, tangents = jax.jvp(lambda s: blur_planes(planes, s), (sigma,), (one,))
    return transposed, _dot(tangents, cotangents)


@pytest.mark.slow
def test_blur_transpose_and_sigma_cotangent_are_jaxs(x64):
    """Two sigmas on the same planes (one compile each way)."""
    rng = np.random.default_rng(2)
    radius = 15  # the blur's fixed 31 taps
    planes = tuple(
        tuple(jnp.asarray(rng.random((12 + 2 * radius, 17 + 2 * radius))) for _ in range(2))
        for _ in range(2)
    )
    for sigma in (1.5, 4.0):
        sigma = jnp.float64(sigma)
        blurred = blur(planes, sigma)
        np.testing.assert_allclose(
            jnp.stack(jax.tree.leaves(blurred)),
            jnp.stack(jax.tree.leaves(PLAIN[1](planes, sigma))),
            rtol=1e-12,
        )
        cotangents = jax.tree.map(lambda x: jnp.asarray(rng.normal(size=x.shape)), blurred)
        got = _vjps(blur, (planes, sigma), cotangents)
        want = _plain_blur_vjp(planes, sigma, cotangents)
        for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(want), strict=True):
            np.testing.assert_allclose(a, b, rtol=1e-10, atol=1e-12)
        assert abs(float(got[1])) > 1e-6
