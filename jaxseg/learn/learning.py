"""``learn_parameters``: the one entry to learning a scene's parameters. By default how far to
move from the start is chosen by cross-validation (``crossval``); with validation frames, or
``select="early-stop"``, the early-stopped descent of ``loop``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from ..checks import counted
from ..errors import JaxsegError
from ..features import FEATURES
from ..model import Model, fit_model
from ..runs.evaluation import Prepared, evaluate
from . import gradient
from .batches import leave_one_out_models, make_batches
from .config import LearnConfig, check_frames
from .crossval import learn_by_cross_validation
from .loop import Learned, Step, cross_validated_f05, descend, loss_function


def learn_parameters(
    train: Prepared,
    config: LearnConfig = LearnConfig(),
    *,
    val: Prepared | None = None,
    init: Model | None = None,
    features: Sequence[str] = FEATURES,
    info: dict | None = None,
    progress: Callable[[int], None] | None = None,
    on_validation: Callable[[Step, bool], None] | None = None,
    keep_on_interrupt: bool = False,
) -> Learned:
    """Fit histograms on ``train`` and learn the parameters by Adam on the soft F0.5, as
    ``config`` says.

    Starts from ``init``'s parameters and features when given (else the paper's values and
    ``features``). By default (no ``val``, ``config.select == "cv"``) how far to move from the
    start, or whether to keep it exactly, is chosen by cross-validation of the training frames
    (``crossval``; its choice and gain interval in the model's info). Otherwise every
    ``config.eval_every`` steps (and before the first) the hard pipeline's F0.5 is measured on
    ``val`` (frames apart from the training frames, by name), or, without
    ``val``, cross-validated on the training frames (each frame segmented by the model of the
    others; ``check_frames``); the best parameters are kept and training stops after
    ``config.patience`` measurements without improvement, or when the loss is no longer finite
    (the learning rate too large or the temperature too small). The model's ``info`` gets
    ``info``, the kept step, its validation F0.5 and why training stopped.
    ``on_validation(step, best)`` hears of each validation, the start's (step 0) included
    (``best``: the best so far); ``progress(1)`` of each step. With ``keep_on_interrupt``,
    Ctrl-C during the steps ends training like a stopping rule: the best parameters so far are
    returned (``Learned.interrupted``); otherwise it propagates.
    """
    if val is not None and not val.frames:
        raise JaxsegError("no validation frames: pass some, or val=None to cross-validate")
    check_frames(
        [frame.name for frame in train.frames],
        None if val is None else [frame.name for frame in val.frames],
    )
    model = fit_model(
        train.frames,
        train.features,
        use_features=init.features if init is not None else features,
        params=init.params if init is not None else None,
        info={"learned": True, **(info or {})},
    )
    if val is None and config.select == "cv":
        return learned_by_cross_validation(train, model, config, progress)
    batches = make_batches(train, model, batch_size=config.batch_size)
    batches = [gradient.step_data(batch) for batch in batches]
    loss_and_grad = loss_function(model, config.temperature)

    held_out = None if val is not None else leave_one_out_models(train, model)

    def validate(params) -> float:
        if val is not None:
            return evaluate(model.with_params(params), val).summary.f05
        return cross_validated_f05(held_out, train, params)

    def step_loss(params, step):
        return loss_and_grad(params, batches[(step - 1) % len(batches)])

    descent = descend(
        model.params,
        step_loss,
        validate,
        config,
        progress=progress,
        on_validation=on_validation,
        keep_on_interrupt=keep_on_interrupt,
    )
    validation = "validation frames" if val is not None else "training frames, cross-validated"
    return descent.learned(model, validation)


def learned_by_cross_validation(train, model, config, progress) -> Learned:
    """``learn_parameters`` with ``config.select == "cv"`` (``crossval``)."""
    learned, path, choice = learn_by_cross_validation(train, model, config, progress)
    where = f"training frames, {config.folds}-fold cross-validated"
    if choice.kept_start:
        outcome = "the start kept: cross-validation found no clear gain"
    elif choice.steps == 0:
        outcome = f"{choice.name} (no steps), as cross-validation chose"
    else:
        outcome = f"after {counted(choice.steps, 'step')}, as cross-validation chose"
    stopped = path.stopped or outcome
    return Learned(learned, path.history, choice.steps, path.seconds_per_step, where, stopped)
