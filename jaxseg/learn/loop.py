"""The learning loop: Adam on the soft F0.5, early stopping on the hard pipeline's F0.5.

The loss is ``soft.soft_loss``, its gradient ``gradient.loss_and_grad``; optax provides the
optimiser, and freezes parameters by its own transform. The selection, hull, shrinking and
greedy steps are not differentiable; they are applied when the learned model is validated.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ..checks import counted
from ..core.params import SLOTS, Params
from ..model import Model
from ..pipeline import Segmenter
from ..runs.evaluation import Prepared, score_results
from ..scores.metrics import summarize
from . import gradient
from .config import TEMPERATURE, LearnConfig


class Step(NamedTuple):
    """One step: the batch's soft F0.5 (leave-one-frame-out tables) before the update, and the
    hard validation (or cross-validation) F0.5 after it, where measured."""

    step: int
    train_f05: float
    val_f05: float | None


class Learned(NamedTuple):
    """The learned model (parameters of the best validation step), the history, what the
    validation F0.5 was measured on, why training stopped, and whether Ctrl-C stopped it."""

    model: Model
    history: list[Step]
    best_step: int
    seconds_per_step: float
    validation: str
    stopped: str
    interrupted: bool = False


def slots(params: Params) -> dict[str, jax.Array]:
    """Each natural parameter's unconstrained value, by name (``params.SLOTS``): one optax
    leaf each, so that single entries of an array can be frozen."""
    return {name: getattr(params, field)[index] for name, (field, index) in SLOTS.items()}


def from_slots(values: dict[str, jax.Array]) -> Params:
    """The ``Params`` of ``slots``' values (an array's entries stacked in index order)."""
    fields = {}
    for name, (field, index) in SLOTS.items():
        if index is ...:
            fields[field] = values[name]
        else:
            fields.setdefault(field, []).append(values[name])
    return Params(**{f: v if not isinstance(v, list) else jnp.stack(v) for f, v in fields.items()})


def frozen_mask(config: LearnConfig) -> dict[str, bool]:
    """True for each parameter (by ``slots`` name) that keeps its starting value: those named
    in ``config.frozen``, and the trust exponents unless ``config.learn_trust``.

    >>> mask = frozen_mask(LearnConfig(frozen=["sigma_hue"]))
    >>> mask["sigma_hue"], mask["sigma_achromatic"], mask["trust_color"]
    (True, False, True)
    """
    return {
        name: name in config.frozen or (field == "log_trust" and not config.learn_trust)
        for name, (field, _) in SLOTS.items()
    }


def optimiser(config: LearnConfig) -> optax.GradientTransformation:
    """Adam over ``slots``, whose updates of the frozen parameters optax sets to zero."""
    freeze = optax.masked(optax.set_to_zero(), frozen_mask(config))
    return optax.chain(optax.adam(config.learning_rate), freeze)


def loss_function(model: Model, temperature: float = TEMPERATURE) -> Callable:
    """``(params, step data) -> (loss, gradient)`` for ``model``'s shelf row and features
    (``gradient.loss_and_grad``) at ``temperature``."""
    return functools.partial(
        gradient.loss_and_grad,
        shelf_row=model.shelf_row,
        feature_weights=jnp.asarray(model.feature_weights),
        temperature=temperature,
    )


def with_pull(grads: Params, params: Params, start: Params, l2: float) -> Params:
    """``grads`` plus the gradient of ``l2 * |params - start|^2`` (the pull towards ``start``).

    >>> from jaxseg.core.params import paper_params
    >>> p = paper_params()
    >>> moved = p._replace(log_shelf_prior=p.log_shelf_prior + 1.0)
    >>> zero = jax.tree.map(jnp.zeros_like, p)
    >>> float(with_pull(zero, moved, p, 0.5).log_shelf_prior)
    1.0
    """
    return jax.tree.map(lambda g, p, p0: g + 2 * l2 * (p - p0), grads, params, start)


def cross_validated_f05(models: Sequence[Model], prepared: Prepared, params: Params) -> float:
    """The hard pipeline's F0.5 over the training frames, each segmented by the model that did
    not see it (``leave_one_out_models``)."""
    pairs = []
    for index, model in enumerate(models):
        frame, features = prepared.frames[index], prepared.features[index]
        results = Segmenter(model.with_params(params)).segment([features], [frame.candidates])
        pairs += score_results([frame], results)
    return summarize(pairs).f05


class Descent(NamedTuple):
    """What ``descend`` found: the best validated parameters, their step and F0.5, the history,
    seconds per step, why it stopped and whether Ctrl-C stopped it."""

    params: Params
    best_step: int
    best_f05: float
    history: list[Step]
    seconds_per_step: float
    stopped: str
    interrupted: bool

    def learned(self, model: Model, validation: str) -> Learned:
        """``Learned`` with ``model`` carrying the best parameters and the outcome in its info."""
        outcome = {
            "kept_step": self.best_step,
            "kept_f05": self.best_f05,
            "f05_on": validation,
            "stopped": self.stopped,
        }
        kept = dataclasses.replace(model.with_params(self.params), info={**model.info, **outcome})
        return Learned(
            kept,
            self.history,
            self.best_step,
            self.seconds_per_step,
            validation,
            self.stopped,
            self.interrupted,
        )


def descend(
    start: Params,
    step_loss: Callable[[Params, int], tuple],
    validate: Callable[[Params], float],
    config: LearnConfig,
    *,
    progress: Callable[[int], None] | None = None,
    on_validation: Callable[[Step, bool], None] | None = None,
    keep_on_interrupt: bool = False,
) -> Descent:
    """Adam from ``start`` on ``step_loss(params, step) -> (loss, gradient)`` (step from 1),
    validated by ``validate`` every ``config.eval_every`` steps and before the first, with
    ``learn_parameters``' stopping rules."""
    adam = optimiser(config)
    params, state = start, adam.init(slots(start))
    history = [Step(0, float("nan"), validate(params))]
    best = (history[0].val_f05, params, 0)
    if on_validation is not None:
        on_validation(history[0], True)
    steps, patience = config.steps, config.patience
    stale, started, stopped = 0, time.perf_counter(), f"after {counted(steps, 'step')}"
    interrupted, step = False, 0
    try:
        for step in range(1, steps + 1):
            loss, grads = step_loss(params, step)
            train_f05 = 1.0 - float(loss)
            if not np.isfinite(train_f05):
                stopped = (
                    f"at step {step}: the loss is not finite (the learning rate may be too large, "
                    "or the temperature too small)"
                )
                break
            grads = with_pull(grads, params, start, config.l2)
            updates, state = adam.update(slots(grads), state)
            params = optax.apply_updates(params, from_slots(updates))
            measured = step % config.eval_every == 0 or step == steps
            val_f05 = validate(params) if measured else None
            history.append(Step(step, train_f05, val_f05))
            if progress is not None:
                progress(1)
            if val_f05 is not None:
                improved = val_f05 > best[0]
                stale = 0 if improved else stale + 1
                best = (val_f05, params, step) if improved else best
                if on_validation is not None:
                    on_validation(history[-1], improved)
                if stale >= patience:
                    stopped = f"at step {step}: {patience} validations without improvement"
                    break
    except KeyboardInterrupt:
        if not keep_on_interrupt:
            raise
        interrupted = True
        stopped = f"at step {step}: interrupted (Ctrl-C), the best parameters so far kept"
    seconds = (time.perf_counter() - started) / max(len(history) - 1, 1)
    return Descent(best[1], best[2], best[0], history, seconds, stopped, interrupted)
