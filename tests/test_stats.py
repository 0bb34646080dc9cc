"""The paired bootstrap (jaxseg.scores.stats) against a direct NumPy transcription: a plain loop
that draws the same indices from the same generator and recomputes the protocol's F0.5 from the
resampled pairs themselves. Same draws, so the tolerance is float rounding (1e-12)."""

from __future__ import annotations

import numpy as np
import pytest

from jaxseg.errors import JaxsegError
from jaxseg.scores.metrics import PairScore, f_beta, summarize
from jaxseg.scores.stats import bootstrap_difference, bootstrap_f05, f05

TOLERANCE = 1e-12


def scene(rng, n_frames: int, prefix: str = "f", shift: float = 0.0) -> list[PairScore]:
    """Random pairs: 1-3 objects per frame, precision and recall in (0, 1)."""
    pairs = []
    for i in range(n_frames):
        for target in rng.choice(["a", "b", "c", "d"], rng.integers(1, 4), replace=False):
            p, r = np.clip(rng.uniform(0.05, 0.95, 2) + shift, 0.0, 1.0)
            pairs.append(PairScore(f"{prefix}{i}", str(target), float(p), float(r), 1, 1, 1))
    return pairs


def shifted(pairs, amount: float) -> list[PairScore]:
    """The same frames and objects, precision and recall moved by ``amount`` (clipped)."""
    clip = lambda v: float(min(max(v + amount, 0.0), 1.0))  # noqa: E731
    return [p._replace(precision=clip(p.precision), recall=clip(p.recall)) for p in pairs]


def by_frame(pairs) -> dict[str, list[PairScore]]:
    frames: dict[str, list[PairScore]] = {}
    for pair in pairs:
        frames.setdefault(pair.frame, []).append(pair)
    return frames


def loop_f05(pairs) -> float:
    """F0.5 of the mean precision and mean recall over ``pairs``, straight from the definition."""
    if not pairs:
        return 0.0
    return f_beta(
        sum(p.precision for p in pairs) / len(pairs), sum(p.recall for p in pairs) / len(pairs)
    )


def loop_bootstrap(scenes_a, scenes_b, resamples, seed):
    """The transcription: per resample draw the scenes (when several), then each drawn scene's
    frames, with replacement; gather the drawn frames' pairs of A and of B; F0.5 of each."""
    rng = np.random.default_rng(seed)
    frames_a = [by_frame(s) for s in scenes_a]
    frames_b = [by_frame(s) for s in scenes_b]
    values_a, values_b = [], []
    for _ in range(resamples):
        n = len(scenes_a)
        drawn = rng.integers(0, n, n) if n > 1 else [0]
        picked_a, picked_b = [], []
        for s in drawn:
            names = list(frames_a[s])
            for k in rng.integers(0, len(names), len(names)):
                picked_a += frames_a[s][names[k]]
                picked_b += frames_b[s][names[k]]
        values_a.append(loop_f05(picked_a))
        values_b.append(loop_f05(picked_b))
    return np.array(values_a), np.array(values_b)


def test_f05_interval_equals_the_transcription_on_one_scene():
    rng = np.random.default_rng(1)
    pairs = scene(rng, 7)
    interval = bootstrap_f05([pairs], resamples=500, seed=4)
    values, _ = loop_bootstrap([pairs], [pairs], 500, 4)
    low, high = np.percentile(values, [2.5, 97.5])
    assert interval.value == pytest.approx(summarize(pairs).f05, abs=TOLERANCE)
    assert interval.low == pytest.approx(low, abs=TOLERANCE)
    assert interval.high == pytest.approx(high, abs=TOLERANCE)
    assert interval.low < interval.value < interval.high


def test_paired_difference_equals_the_transcription_over_scenes_of_different_sizes():
    rng = np.random.default_rng(2)
    scenes_a = [scene(rng, 7, "x"), scene(rng, 3, "y"), scene(rng, 5, "z")]
    scenes_b = [shifted(s, float(rng.normal(0.03, 0.05))) for s in scenes_a]
    interval = bootstrap_difference(list(zip(scenes_a, scenes_b)), resamples=400, seed=9)
    values_a, values_b = loop_bootstrap(scenes_a, scenes_b, 400, 9)
    low, high = np.percentile(values_b - values_a, [2.5, 97.5])
    everything_a, everything_b = sum(scenes_a, []), sum(scenes_b, [])
    assert interval.value == pytest.approx(f05(everything_b) - f05(everything_a), abs=TOLERANCE)
    assert (interval.low, interval.high) == pytest.approx((low, high), abs=TOLERANCE)


def test_the_same_scoring_twice_differs_by_exactly_zero():
    pairs = scene(np.random.default_rng(3), 6)
    interval = bootstrap_difference([(pairs, list(reversed(pairs)))])  # order does not matter
    assert (interval.value, interval.low, interval.high) == (0.0, 0.0, 0.0)


def test_pairing_narrows_the_interval_of_a_common_shift():
    """B = A + 0.05 on every pair: frame-to-frame spread is common to both, so the paired interval
    is tight and above 0, while the two unpaired intervals overlap."""
    pairs = scene(np.random.default_rng(5), 8)
    better = shifted(pairs, 0.05)
    difference = bootstrap_difference([(pairs, better)])
    a, b = bootstrap_f05([pairs]), bootstrap_f05([better])
    assert 0.0 < difference.low <= difference.value <= difference.high
    assert difference.high - difference.low < 0.5 * (a.high - a.low)
    assert b.low < a.high  # unpaired, the two would not tell the models apart


def test_fewer_than_two_frames_give_the_value_and_no_interval():
    pairs = scene(np.random.default_rng(6), 1)
    single = bootstrap_f05([pairs])
    assert single.value == pytest.approx(summarize(pairs).f05) and single.low is None
    assert single.to_json() == {"value": single.value, "ci95": None}
    difference = bootstrap_difference([(pairs, shifted(pairs, 0.1))])
    assert difference.value > 0 and (difference.low, difference.high) == (None, None)


def test_scorings_of_different_frames_are_refused():
    rng = np.random.default_rng(7)
    with pytest.raises(JaxsegError, match="different frames"):
        bootstrap_difference([(scene(rng, 3, "f"), scene(rng, 3, "g"))])


def test_the_seed_fixes_the_interval_and_another_seed_moves_it_a_little():
    pairs = scene(np.random.default_rng(8), 10)
    first, again = bootstrap_f05([pairs], seed=1), bootstrap_f05([pairs], seed=1)
    other = bootstrap_f05([pairs], seed=2)
    assert first == again
    assert other != first
    assert other.low == pytest.approx(first.low, abs=0.03)  # 2000 resamples: Monte Carlo error
