"""The default learn's cross-validated choice (jaxseg.learn.crossval): folds, the choice rule,
and the never-lose rule (a scene where learning cannot help keeps the start exactly)."""

import dataclasses

import numpy as np
import pytest

from jaxseg import JaxsegError, paper_params
from jaxseg.core.params import describe
from jaxseg.learn import LearnConfig, learn_parameters
from jaxseg.learn.crossval import (
    SCENE_SHELF,
    START,
    choose,
    fold_indices,
    scene_shelf_prior,
    stops_of,
    subset,
)
from jaxseg.scores.metrics import PairScore

from .conftest import TRAIN


def pairs(recalls, precision=0.8) -> list[PairScore]:
    """One pair per frame (frames f0, f1, ...), with these recalls."""
    return [PairScore(f"f{i}", "o", precision, r, 1, 1, 1) for i, r in enumerate(recalls)]


START_PAIRS = pairs([0.5, 0.4, 0.6, 0.5, 0.45, 0.55, 0.5, 0.4])


def test_folds_split_the_frames_in_turn_and_never_exceed_them():
    assert fold_indices(8, 2) == [[0, 2, 4, 6], [1, 3, 5, 7]]
    assert fold_indices(3, 4) == [[0], [1], [2]]
    folds = fold_indices(7, 3)
    assert sorted(i for fold in folds for i in fold) == list(range(7))


def test_the_checkpoints_are_cut_at_the_steps():
    assert stops_of(LearnConfig()) == [5, 10, 20, 30]
    assert stops_of(LearnConfig(steps=12)) == [5, 10, 12]
    assert stops_of(LearnConfig(steps=2, checkpoints=(4, 8))) == [2]
    with pytest.raises(JaxsegError, match="select must be one of cv, early-stop"):
        LearnConfig(select="best")
    with pytest.raises(JaxsegError, match="folds must be a whole number >= 1"):
        LearnConfig(folds=0)


def test_a_clear_gain_is_chosen_and_the_largest_of_several():
    start = paper_params()
    small_gain = pairs([r + 0.05 for r in (0.5, 0.4, 0.6, 0.5, 0.45, 0.55, 0.5, 0.4)])
    large_gain = pairs([r + 0.15 for r in (0.5, 0.4, 0.6, 0.5, 0.45, 0.55, 0.5, 0.4)])
    scores = {START: START_PAIRS, "5 steps": small_gain, "10 steps": large_gain}
    choice = choose(scores, start, 5.0)
    assert (choice.name, choice.steps, choice.kept_start) == ("10 steps", 10, False)
    assert choice.gain.low > 0 and choice.gain.value == choice.gains["10 steps"].value
    info = choice.to_info(2)
    assert info["chosen"] == "10 steps" and info["cv_ci95"][0] > 0 and not info["kept_start"]


def test_a_gain_whose_interval_reaches_0_keeps_the_start_exactly():
    start = paper_params()
    mixed = pairs([0.9, 0.1, 0.9, 0.2, 0.8, 0.2, 0.9, 0.1])  # better on some frames, worse on some
    choice = choose({START: START_PAIRS, "20 steps": mixed}, start, 5.0)
    assert choice.gain.low < 0 < choice.gain.high  # not clearly above 0
    assert choice.kept_start and choice.name == START and choice.steps == 0
    assert choice.start is start and choice.best == "20 steps"
    worse = pairs([r - 0.1 for r in (0.5, 0.4, 0.6, 0.5, 0.45, 0.55, 0.5, 0.4)])
    assert choose({START: START_PAIRS, "5 steps": worse}, start, 5.0).kept_start
    assert choose({START: START_PAIRS}, start, 5.0).kept_start  # nothing to choose from


def test_the_scene_shelf_prior_is_chosen_as_a_start_with_that_prior():
    start = paper_params()
    better = pairs([r + 0.1 for r in (0.5, 0.4, 0.6, 0.5, 0.45, 0.55, 0.5, 0.4)])
    choice = choose({START: START_PAIRS, SCENE_SHELF: better}, start, 7.5)
    assert choice.name == SCENE_SHELF and choice.steps == 0 and not choice.kept_start
    assert describe(choice.start)["shelf_prior"] == pytest.approx(7.5, rel=1e-6)


def test_a_candidate_not_scored_on_every_frame_is_not_chosen():
    start = paper_params()
    partial = pairs([0.9, 0.9, 0.9])  # three frames of the eight
    assert choose({START: START_PAIRS, "5 steps": partial}, start, 5.0).kept_start


@pytest.mark.slow
def test_the_scene_shelf_prior_is_the_median_shelf_to_object_pixel_ratio(synthetic_prepared):
    train = subset(synthetic_prepared, TRAIN)
    from jaxseg.frame import SHELF
    from jaxseg.model import training_masks

    ratios = []
    for frame, features in zip(train.frames, train.features):
        masks = training_masks(frame, features)
        objects = [masks[name].sum() if name in masks else 0 for name in frame.candidates]
        ratios.append(masks[SHELF].sum() / np.mean(objects))
    assert scene_shelf_prior(train) == pytest.approx(np.clip(np.median(ratios), 0.1, 100))


def uninformative(prepared):
    """The frames with each object's mask turned by 180 degrees: masks of the right sizes that
    say nothing of the pixels they lie on."""
    frames = [
        dataclasses.replace(frame, masks={n: m[::-1, ::-1].copy() for n, m in frame.masks.items()})
        for frame in prepared.frames
    ]
    return prepared._replace(frames=frames)


@pytest.mark.slow
def test_a_tiny_scene_learns_no_steps_and_labels_that_say_nothing_keep_the_start_exactly(
    synthetic_prepared,
):
    config = LearnConfig(checkpoints=(2,), batch_size=2)
    # Two frames: each fold learns on one, too few for leave-one-frame-out tables.
    tiny = learn_parameters(subset(synthetic_prepared, TRAIN), config)
    assert set(tiny.model.info["cv_candidates"]) <= {SCENE_SHELF}
    assert tiny.model.info["selection"].startswith("cross-validation, 2 folds")
    # Four frames whose labels say nothing: nothing learned on them can clearly help.
    noise = learn_parameters(uninformative(subset(synthetic_prepared, (0, 2, 6, 10))), config)
    info = noise.model.info
    assert set(info["cv_candidates"]) == {"2 steps", SCENE_SHELF}
    assert info["kept_start"] and info["chosen"] == START and noise.best_step == 0
    assert "start kept" in noise.stopped
    for got, want in zip(noise.model.params, paper_params()):
        np.testing.assert_array_equal(got, want)  # exactly the start
