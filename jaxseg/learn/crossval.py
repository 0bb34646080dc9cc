"""How far to move from the starting parameters, chosen by cross-validation on the training
frames, and the start kept where learning does not help.

The training frames are split into folds (frame i in fold i mod K). Per fold, histograms are
fitted on the other folds, Adam runs on their soft F0.5 (leave-one-frame-out tables, as in
``loop``), and the parameters at each checkpoint are scored by the hard pipeline on the
held-out fold, beside the start's on the same frames. Each candidate (a number of steps, or the
start with the shelf prior fitted to the scene's own label fractions) gets the paired bootstrap
interval of its gain over the start on all the frames (``stats.bootstrap_difference``). The best
candidate is learned on all the frames, and only when its interval lies above 0; otherwise the
start is kept exactly.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import numpy as np
import optax

from ..core.params import Params
from ..frame import SHELF
from ..model import Model, fit_model, training_masks
from ..pipeline import Segmenter
from ..runs.evaluation import Prepared, score_results
from ..scores.metrics import PairScore
from ..scores.stats import Interval, bootstrap_difference
from . import gradient
from .batches import all_frame_counts, make_batches
from .config import LearnConfig
from .loop import Step, from_slots, loss_function, optimiser, slots, with_pull

START = "start"
SCENE_SHELF = "scene shelf prior"
SHELF_PRIOR_RANGE = (0.1, 100.0)


class Path(NamedTuple):
    """A descent's parameters at each checkpoint (by step; 0 the start), its history and
    seconds per step; ``stopped`` says why it ended early, or is ""."""

    params: dict[int, Params]
    history: list[Step]
    seconds_per_step: float
    stopped: str


class Choice(NamedTuple):
    """What cross-validation chose: the candidate's name, its steps and start, the best
    candidate's name and gain over the start (with the interval; the start is kept unless it
    lies above 0), every candidate's gain, and whether the start was kept."""

    name: str
    steps: int
    start: Params
    best: str
    gain: Interval
    gains: dict[str, Interval]
    kept_start: bool

    def to_info(self, folds: int) -> dict:
        """What the model file records of the choice."""
        return {
            "selection": f"cross-validation, {folds} folds of the training frames",
            "chosen": self.name,
            "kept_start": self.kept_start,
            "best_candidate": self.best,
            "cv_gain": self.gain.value,
            "cv_ci95": None if self.gain.low is None else [self.gain.low, self.gain.high],
            "cv_candidates": {name: gain.to_json() for name, gain in self.gains.items()},
        }


def fold_indices(frames: int, folds: int) -> list[list[int]]:
    """Frame i in fold i mod ``folds`` (at most one fold per frame).

    >>> fold_indices(5, 2)
    [[0, 2, 4], [1, 3]]
    """
    folds = min(folds, frames)
    return [list(range(k, frames, folds)) for k in range(folds)]


def subset(prepared: Prepared, indices: Sequence[int]) -> Prepared:
    return Prepared(
        [prepared.frames[i] for i in indices],
        [prepared.features[i] for i in indices],
        prepared.feature_seconds_per_frame,
    )


def scene_shelf_prior(prepared: Prepared) -> float:
    """The shelf prior of the scene's own labels: per frame, the shelf's pixels in the bin over
    the mean pixels of its candidates, the median over frames (clipped to 0.1-100)."""
    ratios = []
    for frame, features in zip(prepared.frames, prepared.features):
        masks = training_masks(frame, features)
        objects = [int(masks[name].sum()) if name in masks else 0 for name in frame.candidates]
        if SHELF in masks and objects and sum(objects) > 0:
            ratios.append(int(masks[SHELF].sum()) / np.mean(objects))
    if not ratios:
        return float("nan")
    return float(np.clip(np.median(ratios), *SHELF_PRIOR_RANGE))


def with_shelf_prior(params: Params, prior: float) -> Params:
    return params._replace(log_shelf_prior=np.float32(np.log(prior)))


def descent_path(
    start: Params,
    step_loss: Callable[[Params, int], tuple],
    config: LearnConfig,
    stops: Sequence[int],
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Adam from ``start`` for ``max(stops)`` steps (``config``'s rate, frozen parameters and
    pull); the parameters at each of ``stops``. A loss that is no longer finite ends it: the
    later checkpoints keep the last finite step's parameters."""
    adam = optimiser(config)
    params, state = start, adam.init(slots(start))
    kept, history, stopped = {0: start}, [Step(0, float("nan"), None)], ""
    started = time.perf_counter()

    @jax.jit
    def update(params, state, grads):  # one dispatch for Adam's dozens of small operations
        grads = with_pull(grads, params, start, config.l2)
        updates, state = adam.update(slots(grads), state)
        return optax.apply_updates(params, from_slots(updates)), state

    for step in range(1, max(stops, default=0) + 1):
        loss, grads = step_loss(params, step)
        if not np.isfinite(float(loss)):
            stopped = f"at step {step}: the loss is not finite"
            break
        params, state = update(params, state, grads)
        history.append(Step(step, 1.0 - float(loss), None))
        if step in stops:
            kept[step] = params
        if progress is not None:
            progress(1)
    for stop in sorted(stops):  # after an early end: the last finite parameters
        kept.setdefault(stop, params)
    seconds = (time.perf_counter() - started) / max(len(history) - 1, 1)
    return Path(kept, history, seconds, stopped)


def batch_size(frames: int, config: LearnConfig) -> int:
    """Frames per step, the same for every fold's descent and the final one (one compiled
    shape): ``config.batch_size``, at most as many as a fold learns on.

    >>> batch_size(8, LearnConfig()), batch_size(9, LearnConfig(folds=3))
    (4, 6)
    """
    folds = fold_indices(frames, config.folds)
    return max(1, min(config.batch_size, frames - max(len(fold) for fold in folds)))


def batch_loss(
    prepared: Prepared, model: Model, config: LearnConfig, slots_: int, size: int
) -> Callable:
    """``(params, step) -> (loss, gradient)`` over ``prepared``'s leave-one-frame-out batches
    of ``size`` frames."""
    batches = make_batches(prepared, model, batch_size=size, slots=slots_)
    data = [gradient.step_data(batch) for batch in batches]
    loss_and_grad = loss_function(model, config.temperature)
    return lambda params, step: loss_and_grad(params, data[(step - 1) % len(data)])


def hard_pairs(model: Model, prepared: Prepared, params: Params) -> list[PairScore]:
    """The hard pipeline's pairs on ``prepared``'s frames, with ``model``'s histograms."""
    results = Segmenter(model.with_params(params)).segment(
        prepared.features, [frame.candidates for frame in prepared.frames]
    )
    return score_results(prepared.frames, results)


def fold_model(model: Model, fitted: Prepared) -> Model:
    """``model`` (all the training frames' objects) with the histograms and sizes of the
    frames ``fitted`` only: an object they do not show keeps its row, with no counts."""
    own = fit_model(fitted.frames, fitted.features, use_features=model.features)
    counts = np.sum(all_frame_counts(fitted, model), axis=0)
    sizes = {name: list(own.sizes.get(name, [])) for name in model.sizes}
    return Model(model.objects, counts, sizes, model.params, model.features, model.info)


def cross_validate(
    train: Prepared,
    model: Model,
    config: LearnConfig,
    *,
    folds: int,
    stops: Sequence[int],
    progress: Callable[[int], None] | None = None,
) -> dict[str, list[PairScore]]:
    """Per candidate (``START``, ``SCENE_SHELF``, "N steps" per stop), the hard pipeline's
    pairs on every training frame, each scored in the fold that held it out; ``model`` is
    fitted on all of ``train``, its parameters the start."""
    start = model.params
    slots_ = 1 + max(len(frame.candidates) for frame in train.frames)
    size = batch_size(len(train.frames), config)
    scores: dict[str, list[PairScore]] = {}
    for held_out in fold_indices(len(train.frames), folds):
        rest = [i for i in range(len(train.frames)) if i not in held_out]
        fitted, tested = subset(train, rest), subset(train, held_out)
        fold = fold_model(model, fitted)
        candidates = {}
        if len(rest) >= 2:
            loss = batch_loss(fitted, fold, config, slots_, size)
            path = descent_path(start, loss, config, stops, progress)
            candidates = {f"{step} steps": path.params[step] for step in stops}
        prior = scene_shelf_prior(fitted)
        if np.isfinite(prior):
            candidates[SCENE_SHELF] = with_shelf_prior(start, prior)
        for name, params in {START: start, **candidates}.items():
            scores.setdefault(name, []).extend(hard_pairs(fold, tested, params))
    return scores


def choose(scores: dict[str, list[PairScore]], start: Params, shelf_prior: float) -> Choice:
    """The candidate with the largest cross-validated gain over the start, kept only where its
    95 % interval lies above 0 (else the start, exactly). Candidates missing from a fold (too
    few frames to learn on) are not chosen."""
    frames = {pair.frame for pair in scores[START]}
    gains = {
        name: bootstrap_difference([(scores[START], pairs)])
        for name, pairs in scores.items()
        if name != START and {pair.frame for pair in pairs} == frames
    }
    best = max(gains, key=lambda name: gains[name].value, default=START)
    gain = gains.get(best, Interval(0.0, None, None))
    if best == START or gain.low is None or gain.low <= 0:
        return Choice(START, 0, start, best, gain, gains, True)
    if best == SCENE_SHELF:
        return Choice(best, 0, with_shelf_prior(start, shelf_prior), best, gain, gains, False)
    return Choice(best, int(best.split()[0]), start, best, gain, gains, False)


def stops_of(config: LearnConfig) -> list[int]:
    """The checkpoints cross-validation compares: ``config.checkpoints`` up to ``config.steps``
    (and ``config.steps`` itself where it cuts them short)."""
    stops = [stop for stop in config.checkpoints if stop < config.steps]
    return sorted({*stops, min(config.steps, max(config.checkpoints))})


def learn_by_cross_validation(
    train: Prepared,
    model: Model,
    config: LearnConfig,
    progress: Callable[[int], None] | None = None,
) -> tuple[Model, Path, Choice]:
    """``model`` (fitted on all of ``train``, its parameters the start) with the parameters
    cross-validation chooses (``choose``), learned on all the frames; the final descent's path
    and the choice, also recorded in the model's info (``Choice.to_info``)."""
    started = time.perf_counter()
    stops = stops_of(config)
    scores = cross_validate(
        train, model, config, folds=config.folds, stops=stops, progress=progress
    )
    choice = choose(scores, model.params, scene_shelf_prior(train))
    chosen = time.perf_counter()
    path = Path({0: choice.start}, [Step(0, float("nan"), None)], 0.0, "")
    if choice.steps > 0:
        slots_ = 1 + max(len(frame.candidates) for frame in train.frames)
        size = batch_size(len(train.frames), config)
        loss = batch_loss(train, model, config, slots_, size)
        path = descent_path(choice.start, loss, config, [choice.steps], progress)
    learned = model.with_params(path.params[choice.steps])
    seconds = {"cv_seconds": chosen - started, "final_seconds": time.perf_counter() - chosen}
    info = {**model.info, **choice.to_info(config.folds), "kept_step": choice.steps, **seconds}
    return dataclasses.replace(learned, info=info), path, choice
