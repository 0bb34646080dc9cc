"""Posteriors end to end (counts to smoothed posteriors) on canvases: extreme likelihoods,
batches of mixed crops, the smoothing of the crop, and compiles per canvas shape.

Each stage alone, against its transcription and under jit and vmap: tests/test_core.py."""

import logging

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxseg import FeatureImages, SegmentConfig, Segmenter, constrain, make_params
from jaxseg.core.blur import RADIUS
from jaxseg.core.params import SMOOTHED
from jaxseg.core.posterior import fast_smoothed_posteriors, smoothed_posteriors
from jaxseg.core.tables import MAX_BINS
from jaxseg.features import FEATURES, N_BINS, NO_VALUE
from jaxseg.model import Model
from jaxseg.pipeline import build_canvas

from . import reference


def random_features(rng, shape, depth_fraction=0.4):
    h, w = shape
    has_depth = rng.random(shape) < depth_fraction
    codes = np.stack([rng.integers(0, N_BINS[name], shape) for name in FEATURES]).astype(np.int16)
    codes[2] = ~has_depth
    codes[3:5, ~has_depth] = NO_VALUE
    codes[5, has_depth] = NO_VALUE
    bin_mask = np.ones(shape, bool)
    bin_mask[: h // 4, : w // 3] = False
    return FeatureImages(codes, bin_mask, (0, 0, h, w), shape)


def random_model(rng, objects=("shelf", "a", "b", "c"), params=None, features=FEATURES):
    counts = np.zeros((len(objects), len(FEATURES), MAX_BINS))
    for f, name in enumerate(FEATURES):
        counts[:, f, : N_BINS[name]] = rng.poisson(2.0, (len(objects), N_BINS[name]))
    sizes = {name: [40, 60] for name in objects if name != "shelf"}
    return Model(tuple(objects), counts, sizes, params or make_params(), tuple(features))


def reference_posterior(model, features, candidates):
    """The NumPy transcription of tables and Bayes for one frame, float64."""
    rows = model.rows(candidates)
    is_shelf = np.arange(len(model.objects)) == model.shelf_row
    natural = constrain(model.params)
    sigma = {name: float(v) for name, v in zip(SMOOTHED, natural.table_sigma)}
    p_uni = {name: float(v) for name, v in zip(FEATURES, natural.p_uni)}
    tables = np.exp(reference.likelihood_tables(model.counts, is_shelf, sigma, p_uni))
    prior = [float(natural.shelf_prior)] + [1.0] * len(candidates)
    weights = model.feature_weights * np.asarray(natural.trust)
    return reference.posterior(
        features.codes, features.bin_mask, [tables[r] for r in rows], prior, weights
    )


CANVAS = (24, 24)  # small canvases, and few shapes: each (frames, slots) compiles once


def smoothed(model, features, candidates):
    """The posteriors (B, O, Ph, Pw) of frames on one canvas and their smoothing."""
    canvas = build_canvas(features, [model.rows(c) for c in candidates], CANVAS)
    counts = jnp.asarray(model.counts, jnp.float32)
    weights = jnp.asarray(model.feature_weights)
    return smoothed_posteriors(model.params, counts, model.shelf_row, weights, canvas)


def run(model, features, candidates):
    return smoothed(model, features, candidates)[0]


@pytest.mark.slow
def test_extreme_likelihoods_neither_underflow_nor_nan():
    """Sharp tables and tiny p_uni: a product of six such likelihoods is ~1e-60 in linear space."""
    rng = np.random.default_rng(1)
    tiny = dict.fromkeys(FEATURES, 1e-6)
    model = random_model(
        rng,
        params=make_params(
            p_uni=tiny,
            table_sigma=dict.fromkeys(["hue", "achromatic", "height3d", "height2d"], 0.05),
        ),
    )
    frame = random_features(rng, (8, 8))
    got = np.asarray(run(model, [frame], [("a", "c")]))[
        0, :, RADIUS : RADIUS + 8, RADIUS : RADIUS + 8
    ]
    assert np.all(np.isfinite(got))
    np.testing.assert_allclose(got.sum(axis=0), 1.0, atol=1e-6)
    np.testing.assert_allclose(got, reference_posterior(model, frame, ("a", "c")), atol=1e-5)


@pytest.mark.slow
def test_a_batch_of_mixed_crops_equals_frame_by_frame():
    """Two crops of different sizes and candidates on one canvas give what each gives alone."""
    rng = np.random.default_rng(2)
    model = random_model(rng)
    frames = [random_features(rng, (11, 13)), random_features(rng, (7, 20))]
    candidates = [("a", "b"), ("c", "a")]
    batch = np.asarray(run(model, frames, candidates))
    for index in range(2):
        alone = np.asarray(run(model, frames[index : index + 1], candidates[index : index + 1]))
        np.testing.assert_allclose(batch[index], alone[0], atol=1e-7)
    assert not np.allclose(batch[0], batch[1])


@pytest.mark.slow
def test_smoothed_output_is_the_blur_of_the_crop():
    """The blur of the canvas equals OpenCV's of the crop alone: the margin is its reflection."""
    import cv2

    rng = np.random.default_rng(3)
    model = random_model(rng, params=make_params(posterior_sigma=3.0))
    frame = random_features(rng, (20, 23))
    posterior, blurred = smoothed(model, [frame], [("b", "c")])
    crop = np.asarray(posterior)[0, :, RADIUS : RADIUS + 20, RADIUS : RADIUS + 23]
    expected = np.stack([cv2.GaussianBlur(channel, (31, 31), 3.0) for channel in crop])
    np.testing.assert_allclose(np.asarray(blurred)[0, :, :20, :23], expected, atol=1e-5)


@pytest.mark.slow  # two compiles of the whole pipeline, batches of 2
def test_no_recompilation_for_a_second_batch_with_other_crop_sizes(caplog, synthetic_model):
    rng = np.random.default_rng(4)
    segmenter = Segmenter(synthetic_model, SegmentConfig(), batch_size=2)
    names = [name for name in synthetic_model.objects if name != "shelf"][:2]
    first = [random_features(rng, (100, 130)), random_features(rng, (120, 90))]
    second = [  # on the canvases of the first (multiples of SEGMENT_CANVAS_STEP, 64), one
        random_features(rng, (70, 65)),  # frame per canvas, as there: batches of one frame
        random_features(rng, (128, 150)),
    ]
    segmenter.segment(first, [names] * 2)
    with caplog.at_level(logging.WARNING), jax.log_compiles():
        results = segmenter.segment(second, [names] * 2)
    assert compiles(caplog) == []
    assert [r.segments["shelf"].shape for r in results] == [(70, 65), (128, 150)]
    caplog.clear()
    with caplog.at_level(logging.WARNING), jax.log_compiles():  # the check sees compiles at all
        segmenter.segment([random_features(rng, (170, 20))], [names])
    assert len(compiles(caplog)) == 1


def compiles(caplog):
    return [
        r
        for r in caplog.records
        if "Compiling" in r.getMessage() and "smoothed_posteriors" in r.getMessage()
    ]


@pytest.mark.slow
def test_the_fast_path_has_the_exact_posteriors_and_their_smoothing_within_rounding():
    """Row gathers give the same numbers as the exact path's scalar gathers (bit for bit); the
    fast smoothing (mirrored taps summed first) equals the exact one within 1e-6."""
    rng = np.random.default_rng(5)
    model = random_model(rng)
    frames = [random_features(rng, (11, 13)), random_features(rng, (7, 20))]
    candidates = [("a", "b"), ("c", "a")]
    canvas = build_canvas(frames, [model.rows(c) for c in candidates], CANVAS)
    counts = jnp.asarray(model.counts, jnp.float32)
    weights = jnp.asarray(model.feature_weights)
    arguments = (model.params, counts, model.shelf_row, weights, canvas)
    exact, exact_blurred = smoothed_posteriors(*arguments)
    fast, fast_blurred = fast_smoothed_posteriors(*arguments)
    np.testing.assert_array_equal(np.asarray(fast), np.asarray(exact))
    np.testing.assert_allclose(np.asarray(fast_blurred), np.asarray(exact_blurred), atol=1e-6)


@pytest.mark.slow
def test_a_batch_computes_no_copies_beyond_a_power_of_two_and_equals_single_frames(
    synthetic_prepared, synthetic_model, monkeypatch
):
    """A short batch is padded to the next power of two, not to the batch size (a batch of 7
    once computed three groups of 7 for 7 frames); its masks are those of one frame a call."""
    features = synthetic_prepared.features[:5]
    candidates = [frame.candidates for frame in synthetic_prepared.frames[:5]]
    batched = Segmenter(synthetic_model, batch_size=4)
    computed = []
    original = batched._dispatch
    monkeypatch.setattr(
        batched,
        "_dispatch",
        lambda canvas: computed.append(len(canvas.bin_mask)) or original(canvas),
    )
    results = batched.segment(features, candidates)
    assert len(features) <= sum(computed) < 2 * len(features)
    assert all(size & (size - 1) == 0 for size in computed)  # powers of two
    single = Segmenter(synthetic_model).segment(features, candidates)
    for one, many in zip(single, results, strict=True):
        assert one.segments.keys() == many.segments.keys()
        for name in one.segments:
            np.testing.assert_array_equal(one.segments[name], many.segments[name])
