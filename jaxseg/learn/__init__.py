"""Learning the parameters by gradient descent on a soft F0.5.

``soft`` (the differentiable pipeline and its autodiff gradient), ``vjp`` (the custom
transposes of its lookup and blur), ``gradient`` (an alias of the gradient), ``batches``,
``loop`` (the early-stopped descent), ``crossval`` (the cross-validated default), ``learning``
(``learn_parameters``), ``scenes`` (``learn_scenes``: several scenes, held-out validation),
``augment`` and ``report``. The settings (``config``) import no JAX; the rest is imported
when first used, so reading the defaults starts nothing.
"""

import importlib

from .config import BATCH_SIZE as BATCH_SIZE
from .config import TEMPERATURE as TEMPERATURE
from .config import LearnConfig as LearnConfig
from .config import check_frames as check_frames

_LAZY = {
    "Augmentation": "augment",
    "augmented": "augment",
    "Scene": "scenes",
    "learn_scenes": "scenes",
    "LearnBatch": "soft",
    "frame_counts": "batches",
    "make_batches": "batches",
    "Learned": "loop",
    "Step": "loop",
    "frozen_mask": "loop",
    "learn_parameters": "learning",
    "with_pull": "loop",
    "learning_curve_png": "report",
    "parameter_table": "report",
    "smoothing_note": "report",
}

__all__ = ["BATCH_SIZE", "TEMPERATURE", "LearnConfig", "check_frames", *_LAZY]


def __getattr__(name: str):
    if name not in _LAZY:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_LAZY[name]}", __name__), name)
