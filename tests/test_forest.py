"""Random-forest posteriors: inputs, sampling, shapes, normalisation, seeding, and the
smoothing the rest of the pipeline sees. Tests that train a forest skip without scikit-learn."""

import dataclasses

import numpy as np
import pytest

from jaxseg import SegmentConfig
from jaxseg.core.blur import RADIUS, gaussian_blur, reflect_pad
from jaxseg.errors import DataError, UnknownObjectError
from jaxseg.model import training_masks
from jaxseg.variants.forest import KINDS, Forests, ForestSegmenter, input_columns, pixel_inputs

trains = pytest.mark.usefixtures("sklearn")  # skip without scikit-learn


@pytest.fixture(scope="module")
def forests(synthetic_prepared):
    frames, features = synthetic_prepared.frames[:6], synthetic_prepared.features[:6]
    return Forests(frames, features, samples_per_object=400, seed=1, n_trees=8)


def test_inputs_are_hsv_and_the_codes_or_raw_rgbd(synthetic_prepared):
    frame, features = synthetic_prepared.frames[0], synthetic_prepared.features[0]
    table = pixel_inputs(frame, features, "features")
    assert table.shape == (*features.bin_mask.shape, len(KINDS["features"]))
    assert table[..., 0].max() <= 179 and table[..., 2].max() <= 255
    np.testing.assert_array_equal(table[..., 3:], np.moveaxis(features.codes[1:], 0, -1))
    raw = pixel_inputs(frame, features, "raw")
    np.testing.assert_array_equal(raw[..., :3], features.crop_image(frame.color))
    depth = features.crop_image(frame.depth)
    np.testing.assert_allclose(raw[..., 3], np.nan_to_num(depth, nan=0.0))
    assert input_columns("features", ["edge"]) == [3]
    with pytest.raises(DataError, match="unknown forest input kind"):
        pixel_inputs(frame, features, "lidar")


def test_samples_per_object_are_capped_and_pooled(forests, synthetic_prepared):
    frames, features = synthetic_prepared.frames[:6], synthetic_prepared.features[:6]
    masks = [training_masks(frame, feats) for frame, feats in zip(frames, features)]
    for name, samples in forests.samples.items():
        available = sum(int(m[name].sum()) for m in masks if name in m)
        assert samples.shape == (min(400, available), len(KINDS["features"]))
    assert len(forests.samples["shelf"]) == 400


@trains
def test_an_object_never_visible_in_training_gets_posterior_zero(synthetic_prepared):
    frames, features = synthetic_prepared.frames[:6], synthetic_prepared.features[:6]
    hidden = frames[0].candidates[0]
    blind = [
        dataclasses.replace(f, masks={n: m & (n != hidden) for n, m in f.masks.items()})
        for f in frames
    ]
    forests = Forests(blind, features, samples_per_object=200, seed=0, n_trees=4)
    assert hidden not in forests.samples
    posterior = forests.posterior(frames[0], features[0], frames[0].candidates)
    assert np.all(posterior[1] == 0)
    np.testing.assert_allclose(posterior.sum(axis=0), 1.0, atol=1e-5)


@trains
def test_posteriors_are_normalised_shelf_outside_and_seeded(forests, synthetic_prepared):
    frame, features = synthetic_prepared.frames[7], synthetic_prepared.features[7]
    posterior = forests.posterior(frame, features, frame.candidates)
    assert posterior.shape == (1 + len(frame.candidates), *features.bin_mask.shape)
    assert posterior.dtype == np.float32 and np.all(posterior >= 0)
    np.testing.assert_allclose(posterior.sum(axis=0), 1.0, atol=1e-5)
    outside = ~features.bin_mask
    assert np.all(posterior[0][outside] == 1) and np.all(posterior[1:][:, outside] == 0)
    frames, feats = synthetic_prepared.frames[:6], synthetic_prepared.features[:6]
    same = Forests(frames, feats, samples_per_object=400, seed=1, n_trees=8)
    np.testing.assert_array_equal(same.posterior(frame, features, frame.candidates), posterior)
    other = Forests(frames, feats, samples_per_object=400, seed=2, n_trees=8)
    assert not np.array_equal(other.posterior(frame, features, frame.candidates), posterior)
    with pytest.raises(UnknownObjectError, match="no random-forest training data"):
        forests.posterior(frame, features, ("purple_unicorn",))


@trains
@pytest.mark.slow
def test_forest_segmenter_smooths_like_the_jax_blur_and_segments(
    forests, synthetic_prepared, synthetic_model
):
    frames, features = synthetic_prepared.frames[6:8], synthetic_prepared.features[6:8]
    candidates = [frame.candidates for frame in frames]
    segmenter = ForestSegmenter(synthetic_model, forests, SegmentConfig())
    for _, posterior, smoothed in segmenter.posteriors(features, candidates, frames=frames):
        padded = reflect_pad(posterior, RADIUS)
        expected = np.asarray(gaussian_blur(padded, np.float32(4.0)))
        np.testing.assert_allclose(smoothed, expected, atol=1e-5)
    results = segmenter.segment(features, candidates, frames=frames)
    assert all(set(r.segments) == {"shelf", *c} for r, c in zip(results, candidates))
    assert any(r.segments[name].any() for r, c in zip(results, candidates) for name in c)
    with pytest.raises(DataError, match="need the frames"):
        segmenter.segment(features, candidates)
