"""Learn what the authors tuned by hand: gradient descent on a soft F0.5 (SPEC sections 2, 3, 5).

The loss is ``jaxseg.soft.soft_loss`` (the soft pipeline and soft F0.5), its gradient comes from
``jaxseg.gradient.loss_and_grad``, and optax provides the optimiser (Adam). The selection, hull,
shrinking and greedy steps are not differentiable; they are applied when the learned model is
validated, with the hard pipeline.

The histograms that the smoothing and mixing parameters act on are counted leave-one-frame-out:
frame k is scored with tables learned from the other training frames, so sharper tables do not
win just by memorising the pixels they are scored on.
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

from . import gradient
from .blur import RADIUS, gaussian_kernel
from .constants import LEARN_BATCH_SIZE as BATCH_SIZE
from .constants import TEMPERATURE
from .errors import JaxsegError
from .features import FEATURES, FeatureImages
from .frame import Frame
from .metrics import summarize
from .model import Model, fit_model, training_masks
from .params import SLOTS, Params, describe, is_finite_number, is_number, paper_params
from .pipeline import Segmenter, build_canvas, canvas_shape
from .runs.evaluation import Prepared, evaluate, score_results
from .soft import LearnBatch
from .tables import count_histograms, gaussian
from .wording import counted, shown

MAX_COUNT_SETTING = 10**9  # the most steps, frames per batch, ... a run is given


def frame_counts(frame: Frame, features: FeatureImages, objects: Sequence[str]) -> np.ndarray:
    """One frame's histograms (N, 6, MAX_BINS) in the row order ``objects``."""
    return count_histograms([features], [training_masks(frame, features)], objects)


def all_frame_counts(prepared: Prepared, model: Model) -> list[np.ndarray]:
    return [frame_counts(f, x, model.objects) for f, x in zip(prepared.frames, prepared.features)]


def leave_one_out_models(prepared: Prepared, model: Model) -> list[Model]:
    """Per training frame, ``model`` with the histograms and sizes of the other frames only."""
    per_frame = all_frame_counts(prepared, model)
    total = np.sum(per_frame, axis=0)
    models = []
    for index, (frame, features) in enumerate(zip(prepared.frames, prepared.features)):
        own = {name: int(mask.sum()) for name, mask in training_masks(frame, features).items()}
        sizes = {name: list(values) for name, values in model.sizes.items()}
        for name, size in own.items():
            if name in sizes and size > 0:
                sizes[name].remove(size)
        counts = total - per_frame[index]
        models.append(Model(model.objects, counts, sizes, model.params, model.features, model.info))
    return models


def cross_validated_f05(models: Sequence[Model], prepared: Prepared, params: Params) -> float:
    """The hard pipeline's F0.5 over the training frames, each segmented by the model that did
    not see it (``leave_one_out_models``)."""
    pairs = []
    for index, model in enumerate(models):
        frame, features = prepared.frames[index], prepared.features[index]
        results = Segmenter(model.with_params(params)).segment([features], [frame.candidates])
        pairs += score_results([frame], results)
    return summarize(pairs).f05


def make_batches(
    prepared: Prepared, model: Model, *, batch_size: int = BATCH_SIZE, leave_one_out: bool = True
) -> list[LearnBatch]:
    """Leave-one-frame-out training batches grouped by canvas; every batch has as many candidate
    slots as the most crowded training frame (so one compile serves all), and short batches are
    filled with copies that count no pairs; a batch holds at most as many frames as there are.
    With ``leave_one_out=False`` every frame is scored with ``model``'s own tables (for frames
    the model was not fitted on)."""
    batch_size = min(batch_size, len(prepared.frames))  # no padding beyond the frames there are
    if leave_one_out:
        per_frame = all_frame_counts(prepared, model)
        total = np.sum(per_frame, axis=0)
    else:
        total = np.asarray(model.counts)
        per_frame = [np.zeros_like(total)] * len(prepared.frames)
    slots = max(len(frame.candidates) for frame in prepared.frames)
    groups: dict[tuple, list[int]] = {}
    for index, features in enumerate(prepared.features):
        groups.setdefault(canvas_shape(features.bin_mask.shape), []).append(index)
    batches = []
    for canvas, members in groups.items():
        for start in range(0, len(members), batch_size):
            chunk = members[start : start + batch_size]
            padded = chunk + [chunk[0]] * (batch_size - len(chunk))
            is_real = [position < len(chunk) for position in range(batch_size)]
            batches.append(
                _batch(prepared, model, padded, is_real, canvas, slots, per_frame, total)
            )
    return batches


def _batch(prepared, model, indices, is_real, canvas, slots, per_frame, total) -> LearnBatch:
    frames = [prepared.frames[i] for i in indices]
    features = [prepared.features[i] for i in indices]
    height, width = canvas
    targets = np.zeros((len(indices), slots + 1, height, width), np.float32)
    bin_mask = np.zeros((len(indices), height, width), np.float32)
    true_counts = np.zeros((len(indices), slots + 1), np.float32)
    for b, (frame, feats, real) in enumerate(zip(frames, features, is_real)):
        h, w = feats.bin_mask.shape
        bin_mask[b, :h, :w] = feats.bin_mask
        for slot, name in enumerate(frame.candidates, start=1):
            mask = frame.masks.get(name) if frame.masks else None
            if mask is not None and mask.any() and real:
                targets[b, slot, :h, :w] = feats.crop_image(mask)
                true_counts[b, slot] = mask.sum()
    rows = [model.rows(frame.candidates) for frame in frames]
    loo = np.stack([total - per_frame[i] for i in indices]).astype(np.float32)
    built = build_canvas(features, rows, canvas, slots=slots + 1)
    return LearnBatch(built, loo, targets, bin_mask, true_counts)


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


def trainable_mask(*, learn_trust: bool, frozen: Sequence[str] = ()) -> Params:
    """1 where a parameter trains, 0 where it keeps its starting value: the trust exponents
    unless ``learn_trust``, and each natural parameter named in ``frozen`` (names as
    ``params.SLOTS``: "sigma_hue", "p_uni_edge", "posterior_sigma", "trust_color", ...).

    >>> mask = trainable_mask(learn_trust=True, frozen=["sigma_hue"])
    >>> mask.log_table_sigma.tolist(), float(mask.log_trust.sum())
    ([0.0, 1.0, 1.0, 1.0, 1.0], 6.0)
    """
    unknown = [name for name in frozen if name not in SLOTS]
    if unknown:
        raise JaxsegError(f"cannot freeze {unknown[0]!r}: the parameters are {', '.join(SLOTS)}")
    held = [name for name in frozen if SLOTS[name][0] == "log_trust"]
    if held and not learn_trust:
        raise JaxsegError(
            f"cannot freeze {held[0]!r}: the trust exponents are learned only with --trust "
            "(learn_trust), without it they keep their starting values anyway"
        )
    mask = {
        field: np.ones(np.shape(value), np.float32)
        for field, value in zip(Params._fields, paper_params())
    }
    if not learn_trust:
        mask["log_trust"][:] = 0.0
    for name in frozen:
        field, index = SLOTS[name]
        mask[field][index] = 0.0
    return Params(**{field: jnp.asarray(value) for field, value in mask.items()})


def check_settings(
    *,
    steps: int = 1,
    learning_rate: float = 0.05,
    temperature: float = TEMPERATURE,
    l2: float = 0.0,
    batch_size: int = BATCH_SIZE,
    eval_every: int = 1,
    patience: int = 1,
) -> None:
    """Raise ``JaxsegError`` naming the first setting of ``learn_parameters`` out of range.

    >>> check_settings(learning_rate=-1.0)
    Traceback (most recent call last):
    ...
    jaxseg.errors.JaxsegError: learning_rate must be a finite number > 0, got -1.0
    """
    positive = {"learning_rate": learning_rate, "temperature": temperature}
    counts = {
        "steps": steps,
        "batch_size": batch_size,
        "eval_every": eval_every,
        "patience": patience,
    }
    for name, value in (positive | counts | {"l2": l2}).items():
        if not is_number(value):
            raise JaxsegError(f"{name} must be a number, got {value!r}")
    for name, value in positive.items():
        if not (is_finite_number(value) and value > 0):
            raise JaxsegError(f"{name} must be a finite number > 0, got {shown(value)}")
    if not (is_finite_number(l2) and l2 >= 0):
        raise JaxsegError(f"l2 must be a finite number >= 0, got {shown(l2)}")
    for name, value in counts.items():
        if not is_finite_number(value) or int(value) != value or value < 1:
            raise JaxsegError(f"{name} must be a whole number >= 1, got {shown(value)}")
        if value > MAX_COUNT_SETTING:
            raise JaxsegError(f"{name} must be at most {MAX_COUNT_SETTING}, got {shown(value)}")


def check_frames(train: Sequence[str], val: Sequence[str] | None = None) -> None:
    """Raise ``JaxsegError`` unless early stopping has frames to measure on: validation frames
    (``val``, names) apart from the training frames (``train``, names of the same data set), or,
    without them, at least 2 training frames to cross-validate on.

    >>> check_frames(["frame-0", "frame-1"], ["frame-1", "frame-2"])  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    jaxseg.errors.JaxsegError: the validation frames include 1 training frame (frame-1): ...
    """
    if val is None and len(train) < 2:
        raise JaxsegError(
            f"cross-validation needs at least 2 training frames, got {len(train)}: select more "
            "training frames, or validation frames (--val-frames)"
        )
    training = set(train)
    shared = [name for name in val or () if name in training]
    if shared:
        listed = ", ".join(shared[:5]) + (f" and {len(shared) - 5} more" if len(shared) > 5 else "")
        raise JaxsegError(
            f"the validation frames include {len(shared)} training frame"
            f"{'s' * (len(shared) > 1)} ({listed}): validation on training frames makes early "
            "stopping meaningless"
        )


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

    >>> p = paper_params()
    >>> moved = p._replace(log_shelf_prior=p.log_shelf_prior + 1.0)
    >>> zero = jax.tree.map(jnp.zeros_like, p)
    >>> float(with_pull(zero, moved, p, 0.5).log_shelf_prior)
    1.0
    """
    return jax.tree.map(lambda g, p, p0: g + 2 * l2 * (p - p0), grads, params, start)


def learn_parameters(
    train: Prepared,
    *,
    val: Prepared | None = None,
    init: Model | None = None,
    features: Sequence[str] = FEATURES,
    steps: int = 150,
    learning_rate: float = 0.05,
    learn_trust: bool = False,
    frozen: Sequence[str] = (),
    temperature: float = TEMPERATURE,
    l2: float = 0.0,
    batch_size: int = BATCH_SIZE,
    eval_every: int = 10,
    patience: int = 5,
    info: dict | None = None,
    progress: Callable[[int], None] | None = None,
    on_validation: Callable[[Step, bool], None] | None = None,
    keep_on_interrupt: bool = False,
) -> Learned:
    """Fit histograms on ``train`` and learn the parameters by Adam on the soft F0.5.

    Starts from ``init``'s parameters and features when given (else the paper's values and
    ``features``). Every ``eval_every`` steps (and before the first) the hard pipeline's F0.5 is
    measured on ``val`` (frames apart from the training frames, by name), or, without ``val``,
    cross-validated on the training frames (each frame segmented by the model of the others);
    the best parameters are kept and training stops after ``patience`` measurements without
    improvement, or when the loss is no longer finite (the learning rate too large or the
    temperature too small). Cross-validation needs at least 2
    training frames (``check_frames``). Every loop is bounded by ``steps``. The trust
    exponents train only if ``learn_trust``; parameters named in ``frozen`` keep their starting
    values (see ``trainable_mask``). ``l2`` > 0 adds ``l2`` times the squared distance of the
    unconstrained parameters from their starting values to the loss (a prior centred on them).
    The model's ``info`` gets ``info``, the kept step, its validation F0.5 and why training
    stopped. ``on_validation(step, best)`` hears of each validation, the start's (step 0)
    included (``best``: the best so far). With ``keep_on_interrupt``, Ctrl-C during the steps
    ends training like a stopping rule: the best parameters so far are returned
    (``Learned.interrupted``); otherwise it propagates.
    """
    check_settings(
        steps=steps,
        learning_rate=learning_rate,
        temperature=temperature,
        l2=l2,
        batch_size=batch_size,
        eval_every=eval_every,
        patience=patience,
    )
    if val is not None and not val.frames:
        raise JaxsegError("no validation frames: pass some, or val=None to cross-validate")
    check_frames(
        [frame.name for frame in train.frames],
        None if val is None else [frame.name for frame in val.frames],
    )
    mask = trainable_mask(learn_trust=learn_trust, frozen=frozen)
    model = fit_model(
        train.frames,
        train.features,
        use_features=init.features if init is not None else features,
        params=init.params if init is not None else None,
        info={"learned": True, **(info or {})},
    )
    batches = [gradient.step_data(b) for b in make_batches(train, model, batch_size=batch_size)]
    optimiser = optax.adam(learning_rate)
    loss_and_grad = loss_function(model, temperature)

    held_out = None if val is not None else leave_one_out_models(train, model)

    def validate(params) -> float:
        if val is not None:
            return evaluate(model.with_params(params), val).summary.f05
        return cross_validated_f05(held_out, train, params)

    start = model.params
    params, state = start, optimiser.init(start)
    history = [Step(0, float("nan"), validate(params))]
    best = (history[0].val_f05, params, 0)
    if on_validation is not None:
        on_validation(history[0], True)
    stale, started, stopped = 0, time.perf_counter(), f"after {counted(steps, 'step')}"
    interrupted, step = False, 0
    try:
        for step in range(1, steps + 1):
            loss, grads = loss_and_grad(params, batches[(step - 1) % len(batches)])
            train_f05 = 1.0 - float(loss)
            if not np.isfinite(train_f05):
                stopped = (
                    f"at step {step}: the loss is not finite (the learning rate may be too large, "
                    "or the temperature too small)"
                )
                break
            grads = with_pull(grads, params, start, l2)
            updates, state = optimiser.update(grads, state, params)
            updates = jax.tree.map(jnp.multiply, updates, mask)
            params = optax.apply_updates(params, updates)
            val_f05 = validate(params) if step % eval_every == 0 or step == steps else None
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
    validation = "validation frames" if val is not None else "training frames, cross-validated"
    outcome = {"kept_step": best[2], "kept_f05": best[0], "f05_on": validation, "stopped": stopped}
    learned = dataclasses.replace(model.with_params(best[1]), info={**model.info, **outcome})
    return Learned(learned, history, best[2], seconds, validation, stopped, interrupted)


def parameter_table(learned: Params, reference: Params) -> list[tuple[str, float, float]]:
    """(name, reference value, learned value) for every natural parameter."""
    before, after = describe(reference), describe(learned)
    return [(name, before[name], after[name]) for name in before]


# the histograms' smoothing sigmas in bins (sigma_dist2shelf is a likelihood's width instead)
TABLE_SIGMAS = ("sigma_hue", "sigma_achromatic", "sigma_height3d", "sigma_height2d")


def smoothing_note(name: str, value: float) -> str:
    """What a smoothing sigma comes to where it is past its kernel's reach, else "": a table
    sigma whose next bin weighs under 1% of the centre smooths nothing, and a posterior sigma
    whose 31 x 31 kernel's edge weighs over 95% of its centre blurs like a box.

    >>> smoothing_note("posterior_sigma", 4.0)
    ''
    >>> smoothing_note("posterior_sigma", 92.0)
    "in effect a box blur: the 31 x 31 kernel's edge weighs 0.99 of its centre"
    >>> smoothing_note("sigma_hue", 0.2)
    'in effect no smoothing: the next bin weighs 4e-06 of the centre'
    """
    if name == "posterior_sigma":
        taps = gaussian_kernel(value)  # the posterior blur's own taps
        edge = float(taps[0] / taps[RADIUS])
        kernel = f"{len(taps)} x {len(taps)} kernel"
        if edge > 0.95:
            return f"in effect a box blur: the {kernel}'s edge weighs {edge:.2f} of its centre"
    elif name in TABLE_SIGMAS:
        neighbour = float(gaussian(1.0, value))  # the smoothing matrices' weight one bin away
        if neighbour < 0.01:
            return f"in effect no smoothing: the next bin weighs {neighbour:.0e} of the centre"
    return ""


def learning_curve_png(learned: Learned, *, title: str = "") -> np.ndarray:
    """(H, W, 3) uint8 plot: training soft F0.5 per step, validation F0.5 where measured."""
    history, best_step = learned.history, learned.best_step
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6.4, 3.6), dpi=100)
    FigureCanvasAgg(figure)
    axis = figure.add_subplot()
    trained = [s for s in history if np.isfinite(s.train_f05)]
    axis.plot(
        [s.step for s in trained],
        [s.train_f05 for s in trained],
        label="training soft F0.5 (leave-one-frame-out)",
    )
    validated = [s for s in history if s.val_f05 is not None]
    if validated:
        axis.plot(
            [s.step for s in validated],
            [s.val_f05 for s in validated],
            "o-",
            label=f"F0.5 on {learned.validation} (hard pipeline)",
        )
    axis.axvline(best_step, color="gray", linestyle=":", label=f"kept: step {best_step}")
    axis.set_xlabel("step")
    axis.set_ylabel("F0.5")
    axis.set_title(title or "jaxseg learn")
    axis.grid(alpha=0.3)
    axis.legend(loc="lower right", fontsize=8)
    figure.tight_layout()
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()
