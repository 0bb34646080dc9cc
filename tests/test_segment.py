"""Segmentation steps 3-7: units, termination, and agreement with the slow transcription."""

import cv2
import numpy as np
import pytest

from jaxseg import SegmentConfig, Segmenter
from jaxseg.errors import JaxsegError
from jaxseg.segments.shapes import (
    MAX_SHRINK_STEPS,
    SizeStats,
    convex_hull,
    label_pixels,
    segment_frame,
    select_region,
)

from . import reference


def test_label_pixels_equals_argmax_with_ties():
    rng = np.random.default_rng(0)
    scores = rng.integers(0, 3, (4, 30, 30)).astype(np.float32)  # many ties
    mask = rng.random((30, 30)) < 0.8
    np.testing.assert_array_equal(
        label_pixels(list(scores), mask), np.where(mask, scores.argmax(0), 0)
    )


def test_max_smooth_selection_keeps_the_region_of_the_peak_and_fills_its_holes():
    labelled = np.zeros((40, 40), bool)
    labelled[2:30, 2:30] = True  # large region with a hole
    labelled[10:14, 10:14] = False
    labelled[33:38, 33:38] = True  # small region holding the peak
    score = np.zeros((40, 40), np.float32)
    score[35, 35] = 1.0
    chosen = select_region(labelled, score, "max_smooth")
    assert chosen.sum() == 25 and chosen[35, 35]
    score[20, 20] = 2.0
    chosen = select_region(labelled, score, "max_smooth")
    assert chosen.sum() == 28 * 28 and chosen[12, 12]  # hole filled
    assert select_region(labelled, score, "largest").sum() == 28 * 28  # also filled
    assert select_region(labelled, score, "all").sum() == 28 * 28 - 16 + 25


def test_convex_hull_of_an_l_shape():
    region = np.zeros((30, 30), bool)
    region[5:25, 5:10] = True
    region[20:25, 5:25] = True
    hull = convex_hull(region)
    assert hull[region].all() and hull[10, 12] and not hull[6, 20]
    assert not convex_hull(np.zeros((5, 5), bool)).any()


def _blob_posteriors(shape=(60, 80)):
    """Shelf + two objects: object 1 claims a large area, object 2 a small one."""
    posterior = np.full((3, *shape), 0.1, np.float32)
    posterior[0] = 0.8
    posterior[1, 10:50, 5:60] = 0.85
    posterior[2, 20:40, 55:75] = 0.9
    posterior[1:, :, :][:, posterior[1] + posterior[2] > 1.5] = 0.45
    posterior /= posterior.sum(0, keepdims=True)
    return posterior


def test_shrinking_terminates_even_for_an_impossible_size():
    posterior = _blob_posteriors()
    smoothed = np.stack([reference.blur(channel, 4.0) for channel in posterior])
    mask = np.ones(posterior.shape[1:], bool)
    sizes = [None, SizeStats(mean=0.0, max=0.0), SizeStats(mean=10.0, max=500.0)]
    blur = lambda image: reference.blur(image, 4.0)  # noqa: E731
    segments = segment_frame(posterior, smoothed, mask, sizes, blur)
    assert segments[1].sum() == 0  # lowered until it labels nothing, then stopped
    assert 0 < segments[2].sum() <= 600
    assert MAX_SHRINK_STEPS * 0.05 > 1.0
    np.testing.assert_array_equal(posterior, _blob_posteriors())  # inputs untouched


@pytest.mark.slow
def test_linear_updates_equal_the_slow_transcription(synthetic_prepared, synthetic_model):
    """The fast path (linearity of the blur, slot-wise labelling, flood fill) gives the same
    segments as re-smoothing everything after each change, up to a few pixels where float32
    rounding flips a near-tie."""
    segmenter = Segmenter(synthetic_model)
    frames, features = synthetic_prepared.frames[6:], synthetic_prepared.features[6:]
    candidates = [frame.candidates for frame in frames]
    compared = 0
    for index, posterior, smoothed in segmenter.posteriors(features, candidates):
        sizes = [None] + [synthetic_model.size_stats(name) for name in candidates[index]]
        fast = segment_frame(posterior, smoothed, features[index].bin_mask, sizes, segmenter.smooth)
        slow = reference.segment_frame(
            posterior, features[index].bin_mask, [None] + [(s.mean, s.max) for s in sizes[1:]], 4.0
        )
        for a, b in zip(fast[1:], slow[1:]):
            assert np.sum(a != b) <= 5
            compared += 1
    assert compared >= 10


@pytest.mark.slow
def test_variants_change_the_result_and_bad_names_are_refused(synthetic_prepared, synthetic_model):
    frames, features = synthetic_prepared.frames[6:8], synthetic_prepared.features[6:8]
    candidates = [frame.candidates for frame in frames]
    paper = Segmenter(synthetic_model).segment(features, candidates)
    plain = Segmenter(
        synthetic_model,
        SegmentConfig(labelling="max", selection="all", convex=False, shrink=False, greedy=False),
    ).segment(features, candidates)
    differs = [
        not np.array_equal(paper[i].segments[n], plain[i].segments[n])
        for i in range(2)
        for n in candidates[i]
    ]
    assert any(differs)
    with pytest.raises(JaxsegError, match="unknown labelling"):
        SegmentConfig(labelling="magic").check()
    with pytest.raises(JaxsegError, match="unknown selection"):
        SegmentConfig(selection="best").check()


def test_cv2_hull_helper_agrees_with_all_points_hull():
    rng = np.random.default_rng(5)
    region = rng.random((50, 50)) < 0.02
    hull = np.zeros((50, 50), np.uint8)
    points = np.argwhere(region)[:, ::-1].astype(np.int32)
    cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
    np.testing.assert_array_equal(convex_hull(region), hull.astype(bool))


@pytest.mark.slow
def test_warm_up_compiles_each_canvas_shape_once(synthetic_prepared, synthetic_model, monkeypatch):
    segmenter = Segmenter(synthetic_model)
    dispatched = []
    original = segmenter._dispatch
    monkeypatch.setattr(
        segmenter, "_dispatch", lambda canvas: dispatched.append(1) or original(canvas)
    )
    features = synthetic_prepared.features[:4]
    candidates = [frame.candidates for frame in synthetic_prepared.frames[:4]]
    segmenter.warm_up(features, candidates)
    first = len(dispatched)
    segmenter.warm_up(features, candidates)  # the next chunk of a run: nothing new to compile
    assert first >= 1 and len(dispatched) == first
