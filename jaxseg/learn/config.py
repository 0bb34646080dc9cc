"""The settings of learning, checked once when made; the defaults that the CLI shows.

This module imports no JAX: the command line reads its defaults before any work is done.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..checks import shown
from ..constants import LEARN_BATCH_SIZE as BATCH_SIZE
from ..constants import TEMPERATURE
from ..errors import JaxsegError

STEPS = 150
LEARNING_RATE = 0.2
SELECTIONS = ("cv", "early-stop")  # how learn_parameters chooses how far to move (docs/learning.md)
FOLDS = 2
CHECKPOINTS = (5, 10, 20, 30)
MAX_COUNT_SETTING = 10**9  # the most steps, frames per batch, ... a run is given


@dataclass(frozen=True)
class LearnConfig:
    """How ``learn_parameters`` learns; a setting out of range is a ``JaxsegError``.

    Attributes:
      steps: at most this many Adam steps.
      learning_rate: Adam's step size.
      batch_size: training frames per step.
      temperature: softness of the labelling softmax.
      learn_trust: also learn a trust exponent per feature (else they keep their values).
      frozen: natural parameters that keep their starting values (names as ``params.SLOTS``:
        "sigma_hue", "p_uni_edge", "posterior_sigma", "trust_color", ...).
      l2: weight of the squared distance of the unconstrained parameters from their starting
        values, added to the loss (a prior centred on them).
      eval_every: validate every this many steps (and before the first; "early-stop").
      patience: stop after this many validations without improvement ("early-stop").
      select: "cv" (``crossval``: the steps, or the start kept, chosen by ``folds``-fold
        cross-validation of the training frames over ``checkpoints``) or "early-stop" (the
        best step of one descent, validated every ``eval_every`` steps).
      folds: the folds of the training frames that "cv" learns and scores on.
      checkpoints: the step counts "cv" compares (those up to ``steps``).

    >>> LearnConfig(learning_rate=-1.0)
    Traceback (most recent call last):
    ...
    jaxseg.errors.JaxsegError: learning_rate must be a finite number > 0, got -1.0
    """

    steps: int = STEPS
    learning_rate: float = LEARNING_RATE
    batch_size: int = BATCH_SIZE
    temperature: float = TEMPERATURE
    learn_trust: bool = False
    frozen: Sequence[str] = ()
    l2: float = 0.0
    eval_every: int = 10
    patience: int = 5
    select: str = "cv"
    folds: int = FOLDS
    checkpoints: Sequence[int] = CHECKPOINTS

    def __post_init__(self):
        object.__setattr__(self, "frozen", tuple(self.frozen))
        object.__setattr__(self, "checkpoints", tuple(self.checkpoints))
        self._check_frozen()
        self._check_numbers()
        if self.select not in SELECTIONS:
            raise JaxsegError(f"select must be one of {', '.join(SELECTIONS)}, got {self.select!r}")
        if not self.checkpoints:
            raise JaxsegError("checkpoints must name at least one step count")

    def _check_numbers(self) -> None:
        from ..checks import is_finite_number, is_number  # here: JAX only once it is needed

        positive = {"learning_rate": self.learning_rate, "temperature": self.temperature}
        counts = {
            "steps": self.steps,
            "batch_size": self.batch_size,
            "eval_every": self.eval_every,
            "patience": self.patience,
            "folds": self.folds,
            **{f"checkpoint {stop}": stop for stop in self.checkpoints},
        }
        for name, value in (positive | counts | {"l2": self.l2}).items():
            if not is_number(value):
                raise JaxsegError(f"{name} must be a number, got {value!r}")
        for name, value in positive.items():
            if not (is_finite_number(value) and value > 0):
                raise JaxsegError(f"{name} must be a finite number > 0, got {shown(value)}")
        if not (is_finite_number(self.l2) and self.l2 >= 0):
            raise JaxsegError(f"l2 must be a finite number >= 0, got {shown(self.l2)}")
        for name, value in counts.items():
            if not is_finite_number(value) or int(value) != value or value < 1:
                raise JaxsegError(f"{name} must be a whole number >= 1, got {shown(value)}")
            if value > MAX_COUNT_SETTING:
                raise JaxsegError(f"{name} must be at most {MAX_COUNT_SETTING}, got {shown(value)}")

    def _check_frozen(self) -> None:
        from ..core.params import SLOTS

        unknown = [name for name in self.frozen if name not in SLOTS]
        if unknown:
            raise JaxsegError(
                f"cannot freeze {unknown[0]!r}: the parameters are {', '.join(SLOTS)}"
            )
        held = [name for name in self.frozen if SLOTS[name][0] == "log_trust"]
        if held and not self.learn_trust:
            raise JaxsegError(
                f"cannot freeze {held[0]!r}: the trust exponents are learned only with --trust "
                "(learn_trust), without it they keep their starting values anyway"
            )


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
