"""Graph-cut labellings: expansion moves against brute force, alpha-expansion against
PyMaxflow's own, the depth-edge weights, and the cut labellings inside segmentation. Tests that
cut take the ``pymaxflow`` fixture: they skip without the ``variants`` extra."""

import itertools

import numpy as np
import pytest

from jaxseg import SegmentConfig, Segmenter
from jaxseg.errors import DataError, JaxsegError
from jaxseg.segments.graphcut import (
    PottsGrid,
    alpha_expansion,
    depth_edge_grid,
    energy,
    expansion_move,
    potts_weight,
    unary_costs,
    uniform_grid,
)
from jaxseg.segments.shapes import SizeStats, segment_frame

from . import reference

cuts = pytest.mark.usefixtures("pymaxflow")  # skip without PyMaxflow


def _random_problem(rng, shape=(3, 3), labels=3):
    unary = rng.random((labels, *shape)) * 3
    grid = PottsGrid(rng.random((shape[0], shape[1] - 1)) * 2, rng.random((shape[0] - 1, shape[1])))
    return unary, grid


def _brute_force_move(unary, labels, alpha, grid, active):
    best = np.inf
    for bits in itertools.product([False, True], repeat=int(active.sum())):
        take = np.zeros(labels.shape, bool)
        take[active] = bits
        best = min(best, energy(unary, np.where(take, alpha, labels), grid))
    return best


@cuts
@pytest.mark.slow
def test_expansion_move_is_the_best_move_by_brute_force():
    rng = np.random.default_rng(0)
    for trial in range(40):
        unary, grid = _random_problem(rng, (3, 4) if trial % 2 else (3, 3))
        labels = rng.integers(0, 3, unary.shape[1:]).astype(np.int32)
        alpha = int(rng.integers(0, 3))
        active = None if trial < 20 else rng.random(labels.shape) < 0.6
        moved = expansion_move(unary, labels, alpha, grid, active=active)
        free = np.ones(labels.shape, bool) if active is None else active
        assert np.all((moved == labels) | (moved == alpha))
        assert np.array_equal(moved[~free], labels[~free])
        best = _brute_force_move(unary, labels, alpha, grid, free)
        assert energy(unary, moved, grid) == pytest.approx(best, abs=1e-9)


@cuts
def test_two_labels_reach_the_global_optimum():
    rng = np.random.default_rng(1)
    for _ in range(10):
        unary, grid = _random_problem(rng, (3, 3), labels=2)
        labels = alpha_expansion(unary, grid)
        best = min(
            energy(unary, np.array(bits, np.int32).reshape(3, 3), grid)
            for bits in itertools.product([0, 1], repeat=9)
        )
        assert energy(unary, labels, grid) == pytest.approx(best, abs=1e-9)


@cuts
@pytest.mark.slow
def test_three_labels_stay_within_the_expansion_bound():
    """Alpha-expansion's guarantee for Potts: at most twice the optimum's pairwise energy."""
    rng = np.random.default_rng(2)
    for _ in range(5):
        unary, grid = _random_problem(rng, (2, 4), labels=3)
        labels = alpha_expansion(unary, grid)
        energies = [
            energy(unary, np.array(bits, np.int32).reshape(2, 4), grid)
            for bits in itertools.product(range(3), repeat=8)
        ]
        assert min(energies) - 1e-9 <= energy(unary, labels, grid) <= 2 * min(energies)


def test_uniform_weights_equal_pymaxflow_alpha_expansion(pymaxflow):
    rng = np.random.default_rng(3)
    truth = np.zeros((30, 40), int)
    truth[5:20, 5:18], truth[10:28, 22:36], truth[2:9, 25:39] = 1, 2, 3
    logits = 2.0 * np.eye(4)[truth].transpose(2, 0, 1) + rng.normal(0, 1.5, (4, 30, 40))
    posterior = np.exp(logits) / np.exp(logits).sum(axis=0)
    unary = unary_costs(posterior)
    ours = alpha_expansion(unary, uniform_grid((30, 40)))
    binary = potts_weight(0.99) * (1 - np.eye(4))
    theirs = pymaxflow.fastmin.aexpansion_grid(np.moveaxis(unary, 0, -1).copy(), binary)
    assert len(np.unique(ours)) == 4 and np.mean(ours != np.argmin(unary, axis=0)) > 0.1
    np.testing.assert_array_equal(ours, theirs)


def test_depth_edge_weights_and_unaries():
    depth = np.array([[1.0, 1.015, 1.1], [np.nan, 1.0, 1.2]])
    grid = depth_edge_grid(depth)
    similar, missing, edge = potts_weight(0.997), potts_weight(0.95), potts_weight(0.5)
    np.testing.assert_allclose(grid.horizontal, [[similar, edge], [missing, edge]])
    np.testing.assert_allclose(grid.vertical, [[missing, similar, edge]])
    assert depth_edge_grid(None, (2, 3)).horizontal.max() == pytest.approx(missing)
    assert edge == 0.0
    np.testing.assert_allclose(unary_costs(np.array([0.0, 0.5, 1.0])), [np.log(100), np.log(2), 0])


def test_bad_inputs_raise():
    unary = np.zeros((2, 3, 3))
    with pytest.raises(DataError, match="do not fit"):
        alpha_expansion(unary, uniform_grid((3, 4)))
    with pytest.raises(DataError, match="finite"):
        alpha_expansion(np.full((2, 3, 3), np.nan), uniform_grid((3, 3)))


@cuts
@pytest.mark.slow
def test_plain_cut_segments_are_the_cut_labels(synthetic_prepared, synthetic_model):
    """Without selection or post-processing, each segment is exactly the alpha-expansion's
    pixels of that object."""
    config = SegmentConfig("graph_cut", "all", convex=False, shrink=False, greedy=False)
    segmenter = Segmenter(synthetic_model, config)
    features = synthetic_prepared.features[8:9]
    candidates = [frame.candidates for frame in synthetic_prepared.frames[8:9]]
    results = segmenter.segment(features, candidates)
    for (index, posterior, _), result in zip(segmenter.posteriors(features, candidates), results):
        mask = features[index].bin_mask
        labels = alpha_expansion(unary_costs(posterior), uniform_grid(mask.shape))
        for slot, name in enumerate(candidates[index], start=1):
            np.testing.assert_array_equal(result.segments[name], (labels == slot) & mask)
        np.testing.assert_array_equal(result.segments["shelf"], ~mask | (labels == 0))


@cuts
@pytest.mark.slow
def test_cut_with_post_processing_is_close_to_re_cutting_after_every_change(
    synthetic_prepared, synthetic_model
):
    """The fast path (expansion moves while an object shrinks or is scaled) against the slow
    one (a fresh alpha-expansion after every change). Measured on synthetic frames 6-11: at most
    7 pixels differ per segment, the fast path being 10-15x faster."""
    segmenter = Segmenter(synthetic_model, SegmentConfig(labelling="graph_cut"))
    frames, features = synthetic_prepared.frames[8:9], synthetic_prepared.features[8:9]
    candidates = [frame.candidates for frame in frames]
    assert len(candidates[0]) == 2
    for index, posterior, smoothed in segmenter.posteriors(features, candidates):
        mask = features[index].bin_mask
        grid = uniform_grid(mask.shape)
        sizes = [None] + [synthetic_model.size_stats(name) for name in candidates[index]]
        fast = segment_frame(
            posterior, smoothed, mask, sizes, segmenter.smooth, segmenter.config, grid=grid
        )
        slow = reference.segment_frame(
            posterior,
            mask,
            [None] + [(s.mean, s.max) for s in sizes[1:]],
            4.0,
            label_image=lambda p: alpha_expansion(unary_costs(p), grid),
        )
        for a, b in zip(fast[1:], slow[1:]):
            assert np.sum(a != b) <= 0.01 * max(a.sum(), b.sum(), 100)


@cuts
def test_cut_shrinking_terminates_and_cuts_need_their_grid():
    posterior = np.full((3, 40, 50), 0.05, np.float32)
    posterior[0] = 0.9
    posterior[:, 5:35, 5:30] = np.array([0.05, 0.9, 0.05])[:, None, None]
    posterior[:, 10:30, 32:48] = np.array([0.05, 0.05, 0.9])[:, None, None]
    mask = np.ones((40, 50), bool)
    sizes = [None, SizeStats(mean=0.0, max=0.0), SizeStats(mean=10.0, max=400.0)]
    blur = lambda image: reference.blur(image, 4.0)  # noqa: E731
    smoothed = np.stack([blur(channel) for channel in posterior])
    config = SegmentConfig(labelling="graph_cut_depth")
    segments = segment_frame(
        posterior, smoothed, mask, sizes, blur, config, grid=depth_edge_grid(None, (40, 50))
    )
    assert segments[1].sum() == 0 and 0 < segments[2].sum() <= 480
    with pytest.raises(JaxsegError, match="needs the grid"):
        segment_frame(posterior, smoothed, mask, sizes, blur, config)
