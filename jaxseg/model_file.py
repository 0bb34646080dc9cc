"""The model file: one versioned JSON file (``FORMAT``, ``VERSION``), written atomically.

The reader turns the file's JSON into arrays and names the field where it cannot; what the
values must satisfy is checked once, by ``Model`` itself.
"""

from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .checks import is_finite_number, shown
from .core.params import Params, describe, paper_params
from .core.tables import MAX_BINS
from .errors import ModelFileError
from .features import FEATURES, N_BINS
from .files import MODEL, read_json, write_text
from .model import MAX_COUNT, FieldError, Model

FORMAT = "jaxseg-model"
VERSION = 1
FIELDS = ("objects", "counts", "sizes", "params", "features")  # the fields a file must have


def model_to_json(model: Model) -> dict:
    counts = {
        name: {
            feature: model.counts[row, f, : N_BINS[feature]].tolist()
            for f, feature in enumerate(FEATURES)
        }
        for row, name in enumerate(model.objects)
    }
    return {
        "format": FORMAT,
        "version": VERSION,
        "objects": list(model.objects),
        "features": list(model.features),
        "params": {
            key: np.asarray(value).tolist() for key, value in model.params._asdict().items()
        },
        "params_natural": describe(model.params),
        "sizes": {name: [int(size) for size in sizes] for name, sizes in model.sizes.items()},
        "counts": counts,
        "info": model.info,
    }


def _numbers(value) -> np.ndarray | None:
    """``value`` as a float64 array, or None where it is not all numbers (strings, true/false,
    null, ragged lists)."""
    try:
        array = np.asarray(value)
    except (TypeError, ValueError):
        return None
    return array.astype(np.float64) if array.dtype.kind in "iuf" else None


def _objects(value) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(name, str) for name in value):
        raise FieldError("objects", "must be a list of object names")
    return tuple(value)


def _counts(value, objects: tuple[str, ...]) -> np.ndarray:
    if not isinstance(value, dict):
        raise FieldError("counts", "must map each object to its histograms")
    missing = [name for name in objects if name not in value]
    if missing:
        raise FieldError("counts", f"has no histograms for {missing[0]!r}")
    extra = [name for name in value if name not in objects]
    if extra:
        raise FieldError(
            "counts", f"has histograms for {extra[0]!r}, which 'objects' does not list"
        )
    counts = np.zeros((len(objects), len(FEATURES), MAX_BINS))
    for row, name in enumerate(objects):
        histograms = value[name]
        if not isinstance(histograms, dict):
            raise FieldError("counts", f"the entry of {name!r} must map features to histograms")
        for f, feature in enumerate(FEATURES):
            values = _numbers(histograms.get(feature))
            if values is None or values.shape != (N_BINS[feature],):
                raise FieldError(
                    "counts",
                    f"the {feature} histogram of {name!r} must be {N_BINS[feature]} counts "
                    f"from 0 to {MAX_COUNT:g}",
                )
            counts[row, f, : N_BINS[feature]] = values
    return counts


def _sizes(value) -> dict:
    if not isinstance(value, dict):
        raise FieldError("sizes", "must map objects to lists of pixel counts")
    return {
        name: list(values) if isinstance(values, list) else values for name, values in value.items()
    }


def _params(value) -> Params:
    if not isinstance(value, dict):
        raise FieldError("params", "must map parameter names to values")
    unknown = sorted(set(value) - set(Params._fields))
    if unknown:
        raise FieldError("params", f"has an unknown parameter {unknown[0]!r}")
    fields = {}
    for key, reference in paper_params()._asdict().items():
        if key not in value:
            raise FieldError("params", f"has no {key}")
        numbers = _numbers(value[key])
        shape = np.shape(reference)
        what = "a finite number" if shape == () else f"{int(np.prod(shape))} finite numbers"
        array = None if numbers is None else jnp.asarray(numbers, jnp.float32)
        if array is None or array.shape != shape or not bool(jnp.all(jnp.isfinite(array))):
            raise FieldError("params", f"{key} must be {what}")
        fields[key] = array
    return Params(**fields)


def _natural(value, params: Params) -> None:
    """``params_natural``, a copy of ``params``' natural values for reading, must agree with
    them: an edit there would otherwise be ignored."""
    if not isinstance(value, dict):
        raise FieldError("params_natural", "must map parameter names to values")
    naturals = describe(params, digits=None)
    unknown = sorted(set(value) - set(naturals))
    if unknown:
        raise FieldError("params_natural", f"has an unknown parameter {unknown[0]!r}")
    for name, natural in naturals.items():
        given = value.get(name)
        close = is_finite_number(given) and np.isclose(float(given), natural, 1e-4, 1e-6)
        if not close:  # the copy is rounded to 6 decimals; 10**4300 is no finite float
            raise FieldError(
                "params_natural",
                f"{name} is {shown(given, quote=True)}, but params give {natural:.6g}: "
                "params_natural is a copy for reading; edit params (unconstrained) and delete "
                "params_natural, or re-save the model with jaxseg.make_params and "
                "jaxseg.save_model",
            )


def _features(value) -> tuple[str, ...]:
    if not isinstance(value, list) or not all(isinstance(name, str) for name in value):
        raise FieldError("features", f"must list some of {','.join(FEATURES)}, each once")
    return tuple(value)


def model_from_json(data: dict, source: str = "model") -> Model:
    """The model a ``model_to_json`` dict describes; damage is a ``ModelFileError`` naming
    ``source`` and the field that is wrong."""
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ModelFileError(f"{source} is not a jaxseg model file")
    version = data.get("version")
    if type(version) is not int:
        raise ModelFileError(
            f"{source} is damaged: field 'version' must be a whole number, got {version!r}"
        )
    if version != VERSION:
        raise ModelFileError(
            f"{source} is a version {version} model; this jaxseg reads version {VERSION}"
        )
    try:
        missing = [key for key in FIELDS if key not in data]
        if missing:
            raise FieldError(missing[0], "missing")
        info = data.get("info", {})
        if not isinstance(info, dict):
            raise FieldError("info", "must be a mapping")
        objects = _objects(data["objects"])
        model = Model(
            objects,
            _counts(data["counts"], objects),
            _sizes(data["sizes"]),
            _params(data["params"]),
            _features(data["features"]),
            dict(info),
        )
        if "params_natural" in data:
            _natural(data["params_natural"], model.params)
    except FieldError as error:
        raise ModelFileError(f"{source} is damaged: {error}") from None
    return model


def save_model(model: Model, path: str | Path) -> None:
    """Write ``model`` to ``path`` atomically (overwrites a regular file: callers ask first;
    never a device, a pipe or a link: ``jaxseg.files.write_bytes``)."""
    text = json.dumps(model_to_json(model), separators=(",", ":"))
    write_text(path, text, durable=True)


def load_model(path: str | Path) -> Model:
    """Read a model file (a regular file within ``MAX_BYTES[MODEL]``); any damage gives a
    ModelFileError naming the problem."""
    data = read_json(path, MODEL)
    return model_from_json(data, str(path))
