"""The method's tunable parameters as one pytree, stored unconstrained.

``Params`` holds log-sigmas, logit-probabilities and log-weights so that any real value is valid
(gradient descent needs no projection); ``constrain`` maps them to their ranges in one place.
``paper_params()`` gives the values of the paper and the authors' code.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..checks import is_finite_number, is_number, shown
from ..errors import SettingError
from ..features import FEATURES

# Histogram smoothing sigmas, in bins: hue (circular), white/gray/black (edge-clamped),
# dist2shelf (the shelf's half-Gaussian, 1 bin = 1 mm), height3d, height2d (1 bin = 2 mm).
SMOOTHED = ("hue", "achromatic", "dist2shelf", "height3d", "height2d")
PAPER_TABLE_SIGMA = {
    "hue": 3.0,
    "achromatic": 1.0,
    "dist2shelf": 7.5,
    "height3d": 3.0,
    "height2d": 6.0,
}
PAPER_P_UNI = {
    "color": 0.2,
    "edge": 0.4,
    "miss3d": 0.2,
    "dist2shelf": 0.05,
    "height3d": 0.4,
    "height2d": 0.8,
}
PAPER_POSTERIOR_SIGMA = 4.0
PAPER_SHELF_PRIOR = 3.0


# Each natural parameter's name -> (field of ``Params``, index in it; ``...`` for a scalar).
SLOTS = {
    **{f"sigma_{name}": ("log_table_sigma", i) for i, name in enumerate(SMOOTHED)},
    **{f"p_uni_{name}": ("logit_p_uni", i) for i, name in enumerate(FEATURES)},
    "posterior_sigma": ("log_posterior_sigma", ...),
    "shelf_prior": ("log_shelf_prior", ...),
    **{f"trust_{name}": ("log_trust", i) for i, name in enumerate(FEATURES)},
}


class Params(NamedTuple):
    """Unconstrained parameters (all float32 arrays).

    Attributes:
      log_table_sigma: (5,) log of the histogram smoothing sigmas, in ``SMOOTHED`` order.
      logit_p_uni: (6,) logit of each feature's uniform-mixture weight, in ``FEATURES`` order.
      log_posterior_sigma: () log of the posterior smoothing sigma in pixels.
      log_shelf_prior: () log of the shelf's prior relative to one object's.
      log_trust: (6,) log of an exponent on each feature's likelihood (0: the paper's product).
    """

    log_table_sigma: jax.Array
    logit_p_uni: jax.Array
    log_posterior_sigma: jax.Array
    log_shelf_prior: jax.Array
    log_trust: jax.Array


class Constrained(NamedTuple):
    """``Params`` mapped to their natural ranges."""

    table_sigma: jax.Array  # (5,) > 0
    p_uni: jax.Array  # (6,) in (0, 1)
    posterior_sigma: jax.Array  # () > 0
    shelf_prior: jax.Array  # () > 0
    trust: jax.Array  # (6,) > 0


def _logit(p):
    return np.log(p) - np.log1p(-p)


def _float32(values) -> jax.Array:
    return jnp.asarray(np.asarray(values, np.float64), jnp.float32)


def make_params(
    *,
    table_sigma: dict[str, float] | None = None,
    p_uni: dict[str, float] | None = None,
    posterior_sigma: float = PAPER_POSTERIOR_SIGMA,
    shelf_prior: float = PAPER_SHELF_PRIOR,
    trust: dict[str, float] | None = None,
) -> Params:
    """Params from natural values; anything not given takes the paper's value.

    >>> p = make_params(posterior_sigma=2.0)
    >>> round(float(constrain(p).posterior_sigma), 4), round(float(constrain(p).p_uni[0]), 4)
    (2.0, 0.2)
    """
    for given, names, what in (
        (table_sigma, SMOOTHED, "table_sigma"),
        (p_uni, FEATURES, "p_uni"),
        (trust, FEATURES, "trust"),
    ):
        if given is not None and not isinstance(given, Mapping):
            raise SettingError(f"{what} must map names to numbers, got {shown(given, quote=True)}")
        unknown = [name for name in given or {} if name not in names]
        if unknown:
            raise SettingError(
                f"{what} has no {shown(unknown[0], quote=True)}; its names are {', '.join(names)}"
            )
    sigma = PAPER_TABLE_SIGMA | (table_sigma or {})
    uniform = PAPER_P_UNI | (p_uni or {})
    exponent = dict.fromkeys(FEATURES, 1.0) | (trust or {})
    positive = {f"sigma {name}": value for name, value in sigma.items()}
    positive |= {f"trust {name}": value for name, value in exponent.items()}
    positive |= {"posterior_sigma": posterior_sigma, "shelf_prior": shelf_prior}
    for name, value in (
        positive | {f"p_uni {name}": value for name, value in uniform.items()}
    ).items():
        if not is_number(value):
            raise SettingError(f"{name} must be a number, got {shown(value, quote=True)}")
        if not is_finite_number(value):
            raise SettingError(f"{name} must be a finite number, got {shown(value, quote=True)}")
    for name, value in positive.items():
        if not value > 0:
            raise SettingError(f"{name} must be positive, got {value}")
    if not all(0 < value < 1 for value in uniform.values()):
        raise SettingError(f"p_uni values must lie strictly between 0 and 1, got {uniform}")
    params = Params(
        log_table_sigma=_float32(np.log([float(sigma[name]) for name in SMOOTHED])),
        logit_p_uni=_float32(_logit(np.array([float(uniform[name]) for name in FEATURES]))),
        log_posterior_sigma=_float32(np.log(float(posterior_sigma))),
        log_shelf_prior=_float32(np.log(float(shelf_prior))),
        log_trust=_float32(np.log([float(exponent[name]) for name in FEATURES])),
    )
    problem = out_of_range(params)
    if problem:
        raise SettingError(problem)
    return params


def out_of_range(params: Params) -> str | None:
    """What is wrong where a natural value is one segmentation cannot use in float32 (exp of
    an extreme value): infinite, or a sigma of 0; None if nothing. A p_uni of 0 or 1, a trust
    or shelf prior of 0 are fine (a feature ignored, the shelf never chosen).

    >>> out_of_range(paper_params()) is None
    True
    """
    for name, value in describe(params, digits=None).items():
        if not np.isfinite(value) or (
            name.startswith(("sigma_", "posterior_sigma")) and value == 0
        ):
            return f"{name} comes to {value} in float32, which segmentation cannot use"
    return None


def paper_params() -> Params:
    """The paper's parameter values."""
    return make_params()


def constrain(params: Params) -> Constrained:
    """Map unconstrained parameters to their ranges (the one place this happens)."""
    return Constrained(
        table_sigma=jnp.exp(params.log_table_sigma),
        p_uni=jax.nn.sigmoid(params.logit_p_uni),
        posterior_sigma=jnp.exp(params.log_posterior_sigma),
        shelf_prior=jnp.exp(params.log_shelf_prior),
        trust=jnp.exp(params.log_trust),
    )


def describe(params: Params, digits: int | None = 6) -> dict[str, float]:
    """Flat dictionary of natural parameter values (names as ``SLOTS``, rounded to ``digits``
    decimals; None: as they are), for printing and JSON.

    >>> describe(paper_params())["sigma_hue"]
    3.0
    """
    natural = dict(zip(Params._fields, constrain(params)))
    values = {name: float(natural[field][index]) for name, (field, index) in SLOTS.items()}
    return values if digits is None else {name: round(v, digits) for name, v in values.items()}


def with_values_of(params: Params, source: Params, names) -> Params:
    """``params`` with the parameters ``names`` (as ``SLOTS``) taken from ``source``.

    >>> learned = make_params(posterior_sigma=2.0)
    >>> describe(with_values_of(learned, paper_params(), ["posterior_sigma"]))["posterior_sigma"]
    4.0
    """
    fields = params._asdict()
    for name in names:
        field, index = SLOTS[name]
        fields[field] = fields[field].at[index].set(getattr(source, field)[index])
    return Params(**fields)
