"""One parameter set learned over several scenes, validated on scenes held out.

Each scene keeps its own histograms and sizes (leave-one-frame-out over its training frames),
fitted once for its loss and its validation; the loss is the mean of the scenes' soft losses
(1 - soft F0.5), so that every scene counts the same however many frames or pairs it has.
Early stopping measures the hard pipeline on the validation scenes, each cross-validated on its
own frames (histograms of its other frames): never on a training scene's frames when
validation scenes are given.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import NamedTuple

import jax
import numpy as np

from ..core.params import Params
from ..errors import JaxsegError
from ..features import FEATURES
from ..model import Model, fit_model
from ..runs.evaluation import Prepared
from . import gradient
from .augment import Augmentation, augmented
from .batches import leave_one_out_models, make_batches
from .config import LearnConfig
from .loop import Learned, Step, cross_validated_f05, descend, loss_function


class Scene(NamedTuple):
    """A scene to learn or validate on: a name (its data set and frames) and its frames."""

    name: str
    prepared: Prepared


class SceneLoss(NamedTuple):
    """A training scene's model (its own histograms), batches and loss function."""

    model: Model
    batches: list
    loss_and_grad: Callable


def scene_model(scene: Scene, features) -> Model:
    """``scene``'s own histograms and sizes (the paper's parameters), fitted once for both its
    loss and its validation."""
    return fit_model(scene.prepared.frames, scene.prepared.features, use_features=features)


def scene_loss(
    scene: Scene, model: Model, params: Params, config: LearnConfig, scored
) -> SceneLoss:
    """``scene``'s loss with its ``model`` (``scene_model``) and the batches of the frames
    ``scored`` (or its own)."""
    model = model.with_params(params)
    batches = make_batches(scene.prepared, model, batch_size=config.batch_size, scored=scored)
    return SceneLoss(
        model,
        [gradient.step_data(batch) for batch in batches],
        loss_function(model, config.temperature),
    )


def mean_loss(losses: Sequence[SceneLoss], params: Params, step: int):
    """The mean over scenes of each scene's loss and gradient on its batch for ``step``."""
    values, grads = zip(
        *(s.loss_and_grad(params, s.batches[(step - 1) % len(s.batches)]) for s in losses)
    )
    mean = jax.tree.map(lambda *g: sum(g) / len(g), *grads)
    return sum(float(v) for v in values) / len(values), mean


def validator(
    scenes: Sequence[Scene], models: Sequence[Model], on_scores: Callable | None = None
) -> Callable[[Params], float]:
    """``params -> mean over scenes of the hard F0.5, each scene cross-validated on its frames
    with its own histograms`` (``models``, one per scene: ``scene_model``); ``on_scores(params,
    {scene name: F0.5})`` hears of each."""
    held = [
        (scene.name, leave_one_out_models(scene.prepared, model), scene.prepared)
        for scene, model in zip(scenes, models, strict=True)
    ]

    def validate(params: Params) -> float:
        scores = {name: cross_validated_f05(m, p, params) for name, m, p in held}
        if on_scores is not None:
            on_scores(params, scores)
        return float(np.mean(list(scores.values())))

    return validate


def check_scenes(train: Sequence[Scene], val: Sequence[Scene]) -> None:
    """Training scenes, each with 2+ frames; validation scenes apart from them (by name)."""
    if not train:
        raise JaxsegError("no training scenes")
    names = [scene.name for scene in train]
    for scene in (*train, *val):
        if len(scene.prepared.frames) < 2:
            raise JaxsegError(
                f"scene {scene.name!r} has {len(scene.prepared.frames)} frame: leave-one-frame-out "
                "needs at least 2"
            )
    shared = [scene.name for scene in val if scene.name in names]
    if shared:
        raise JaxsegError(
            f"validation scene {shared[0]!r} is also a training scene: hold whole scenes out"
        )


def learn_scenes(
    train: Sequence[Scene],
    config: LearnConfig = LearnConfig(),
    *,
    val: Sequence[Scene] = (),
    augmentation: Augmentation | None = None,
    seed: int = 0,
    init: Params | None = None,
    features: Sequence[str] = FEATURES,
    info: dict | None = None,
    progress: Callable[[int], None] | None = None,
    on_validation: Callable[[Step, bool], None] | None = None,
    on_scores: Callable[[Params, dict], None] | None = None,
    keep_on_interrupt: bool = False,
) -> Learned:
    """Learn one parameter set over the ``train`` scenes (the mean of their soft losses),
    early-stopped on the ``val`` scenes held out (or, without them, on the training scenes,
    each cross-validated on its own frames); ``augmentation`` alters copies of the scored
    frames (seeded by ``seed``). Starts from ``init`` (else the paper's values).

    The returned model holds the pooled histograms and sizes of all training scenes, the
    learned parameters, and in its ``info`` the scenes (``"scenes"``), validation scenes and
    ``info``; ``on_scores(params, {scene: F0.5})`` hears of each validation's per-scene
    scores; otherwise as ``learn_parameters``.
    """
    check_scenes(train, val)
    pooled = fit_model(
        [frame for scene in train for frame in scene.prepared.frames],
        [f for scene in train for f in scene.prepared.features],
        use_features=features,
        params=init,
        info={"learned": True, **(info or {})},
    )
    trained = [scene_model(scene, features) for scene in train]  # once: loss and validation
    losses = []
    for number, (scene, model) in enumerate(zip(train, trained)):
        scored = None
        if augmentation is not None:  # each scene's copies from a stream of their own
            scored = augmented(scene.prepared, augmentation, (seed, number))
        losses.append(scene_loss(scene, model, pooled.params, config, scored))
    validated = [scene_model(scene, features) for scene in val] if val else trained
    validate = validator(val or train, validated, on_scores)

    def step_loss(params, step):
        return mean_loss(losses, params, step)

    descent = descend(
        pooled.params,
        step_loss,
        validate,
        config,
        progress=progress,
        on_validation=on_validation,
        keep_on_interrupt=keep_on_interrupt,
    )
    where = "held-out scenes" if val else "training scenes"
    model = dataclasses.replace(
        pooled,
        info={
            **pooled.info,
            "scenes": [scene.name for scene in train],
            "val_scenes": [scene.name for scene in val],
            "augmentation": None if augmentation is None else augmentation._asdict(),
            "seed": seed,
        },
    )
    return descent.learned(model, f"{where}, cross-validated")
