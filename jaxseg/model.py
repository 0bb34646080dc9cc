"""A trained model: per-object feature histograms, segment sizes and parameters; one JSON file.

The file is versioned (``FORMAT``, ``VERSION``) and written atomically (a temporary file in the
same folder, then a rename), so an interrupted save never leaves half a model behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from .errors import DataError, JaxsegError, ModelFileError, UnknownObjectError
from .features import FEATURES, N_BINS, FeatureImages
from .files import umask_mode
from .frame import SHELF, Frame
from .names import check_name, clash
from .params import Params, describe, out_of_range, paper_params
from .segment import SizeStats
from .tables import MAX_BINS, count_histograms
from .version import __version__
from .wording import shown

FORMAT = "jaxseg-model"
VERSION = 1
MAX_COUNT = 1e15  # the most pixels a histogram bin or a training mask counts (float32-safe)


@dataclass(frozen=True)
class Model:
    """What segmentation needs to know about the catalogue.

    Attributes:
      objects: row order of ``counts``; always contains "shelf".
      counts: (len(objects), 6, MAX_BINS) pooled feature histograms.
      sizes: object -> pixel counts of its non-empty training masks (inside the bin mask).
      params: the parameter pytree.
      features: the features in use (the others get weight 0).
      info: free-form provenance (jaxseg version, data set, frames).
    """

    objects: tuple[str, ...]
    counts: np.ndarray
    sizes: dict[str, list[int]]
    params: Params = field(default_factory=paper_params)
    features: tuple[str, ...] = FEATURES
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        for name in self.objects:
            check_name(name, "object")
        problem = out_of_range(self.params)
        if problem:
            raise ModelFileError(f"a model's parameters must be usable: {problem}")
        if SHELF not in self.objects:
            raise ModelFileError("a model must have a 'shelf' entry")
        twice = clash(self.objects)
        if twice:
            raise ModelFileError(
                f"a model lists each object once, ignoring case (masks are files named after "
                f"them): {' and '.join(map(repr, twice))}"
            )
        if self.counts.shape != (len(self.objects), len(FEATURES), MAX_BINS):
            raise ModelFileError(
                f"counts have shape {self.counts.shape}, expected "
                f"({len(self.objects)}, {len(FEATURES)}, {MAX_BINS})"
            )
        unknown = set(self.features) - set(FEATURES)
        if unknown or not self.features:
            raise ModelFileError(f"bad feature list {self.features}; features are {FEATURES}")
        if not np.all((self.counts >= 0) & (self.counts <= MAX_COUNT)):
            raise ModelFileError(f"a model's histogram counts must lie from 0 to {MAX_COUNT:g}")
        extra = sorted(set(self.sizes) - set(self.objects))
        if extra:
            raise ModelFileError(f"sizes name {extra[0]!r}, which the model's objects do not list")
        for name, values in self.sizes.items():
            problem = _size_problem(name, values)
            if problem:
                raise ModelFileError(problem)

    @property
    def shelf_row(self) -> int:
        return self.objects.index(SHELF)

    @property
    def feature_weights(self) -> np.ndarray:
        """(6,) float32: 1 for the features in use, 0 for the others."""
        return np.array([name in self.features for name in FEATURES], np.float32)

    @property
    def known(self) -> str:
        """The objects the model knows, for messages: "a, b, c"."""
        return ", ".join(name for name in self.objects if name != SHELF)

    def rows(self, candidates: Sequence[str]) -> list[int]:
        """Table rows for a frame's slots: the shelf, then its candidates."""
        unknown = [name for name in candidates if name not in self.objects]
        if unknown:
            raise UnknownObjectError(
                f"object {unknown[0]!r} is not in the model (it knows: {self.known})"
            )
        return [self.shelf_row] + [self.objects.index(name) for name in candidates]

    def check_known(
        self, candidates: Sequence[Sequence[str]], names: Sequence[str] | None = None
    ) -> None:
        """Refuse frames whose candidates the model does not know before any work is done,
        naming each unknown object and the first three frames that have it (by ``names``, else
        by position: "#1").

        >>> # model.check_known([("a",), ("zebra",)], ["f0", "f1"]) raises UnknownObjectError:
        >>> # 1 of 2 frames name objects not in the model: zebra (in 1: 'f1'). It knows: a
        """
        if names is None:
            labels = [f"#{index}" for index in range(len(candidates))]
        else:
            labels = [repr(name) for name in names]
        frames_with = defaultdict(list)
        for label, objects in zip(labels, candidates, strict=True):
            for unknown in dict.fromkeys(obj for obj in objects if obj not in self.objects):
                frames_with[unknown].append(label)
        if frames_with:
            bad = sum(any(obj not in self.objects for obj in objects) for objects in candidates)
            listed = "; ".join(
                f"{obj} (in {len(frames)}: {', '.join(frames[:3])}"
                f"{', ...' if len(frames) > 3 else ''})"
                for obj, frames in frames_with.items()
            )
            raise UnknownObjectError(
                f"{bad} of {len(candidates)} frames name objects not in the model: {listed}. "
                f"It knows: {self.known}"
            )

    def size_stats(self, name: str) -> SizeStats | None:
        sizes = self.sizes.get(name, [])
        return SizeStats(float(np.mean(sizes)), float(np.max(sizes))) if sizes else None

    def with_params(self, params: Params) -> Model:
        return Model(self.objects, self.counts, self.sizes, params, self.features, self.info)

    def with_features(self, names: Sequence[str]) -> Model:
        """The model using only ``names`` of its features; a name it was not fitted with is a
        ``JaxsegError`` (its tables for that feature were never meant to be used)."""
        fitted = ",".join(self.features)
        if not names:
            raise JaxsegError(f"no features given; the model's features are {fitted}")
        unknown = [name for name in names if name not in self.features]
        if unknown:
            raise JaxsegError(
                f"the model was not fitted with feature{'s' * (len(unknown) > 1)} "
                f"{','.join(unknown)}; its features are {fitted}"
            )
        features = tuple(name for name in self.features if name in names)
        return Model(self.objects, self.counts, self.sizes, self.params, features, self.info)


def training_masks(frame: Frame, features: FeatureImages) -> dict[str, np.ndarray]:
    """Crop-sized masks of a labelled frame's objects, plus the shelf's: the frame's explicit
    shelf mask if it has one, else bin minus objects when every object of the frame is labelled."""
    if frame.masks is None:
        raise DataError(f"frame {frame.name!r} has no labels: it cannot be used for training")
    masks = {
        name: features.crop_image(mask) & features.bin_mask for name, mask in frame.masks.items()
    }
    if frame.shelf_mask is not None:
        masks[SHELF] = features.crop_image(frame.shelf_mask) & features.bin_mask
    elif frame.fully_labelled:
        unmasked = [name for name in frame.candidates if name not in frame.masks]
        if unmasked:
            raise DataError(
                f"frame {frame.name!r}: candidate {unmasked[0]!r} has no mask, but the frame is "
                "fully labelled, so its pixels would teach the shelf: give it an empty mask if "
                "it is not in view, or mark the frame not fully labelled"
            )
        objects = np.logical_or.reduce(list(masks.values())) if masks else False
        masks[SHELF] = features.bin_mask & ~objects
    return masks


def known_features(names: Sequence[str]) -> tuple[str, ...]:
    """``names`` in ``FEATURES`` order; an unknown or repeated name, a bare string or none at
    all is a JaxsegError.

    >>> known_features(["edge", "color"])
    ('color', 'edge')
    """
    known = ", ".join(FEATURES)
    if isinstance(names, str) or not names:
        raise JaxsegError(f"features must list some of {known}, not {names!r}")
    unknown = [name for name in names if name not in FEATURES]
    if unknown:
        raise JaxsegError(f"unknown feature {unknown[0]!r}; features are {known}")
    if len(set(names)) != len(names):
        raise JaxsegError(f"{','.join(names)} names a feature twice")
    return tuple(name for name in FEATURES if name in names)


def fit_model(
    frames: Sequence[Frame],
    features: Sequence[FeatureImages],
    *,
    use_features: Sequence[str] = FEATURES,
    params: Params | None = None,
    info: dict | None = None,
) -> Model:
    """Learn histograms and segment sizes from labelled frames (SPEC section 2).

    Objects that are candidates but never visible keep empty histograms (uniform likelihoods, no
    size statistics); ``Model.objects`` lists the shelf first, then objects by name, and
    ``Model.info`` starts with the jaxseg version that fitted it (``"jaxseg"``). Frames in
    which no object is visible at all are a ``DataError`` (nothing to learn).
    """
    if not frames:
        raise DataError("no training frames")
    masks = [training_masks(frame, feats) for frame, feats in zip(frames, features, strict=True)]
    objects = (SHELF, *sorted({name for frame in frames for name in frame.candidates}))
    sizes = {name: [] for name in objects if name != SHELF}
    for frame_masks in masks:
        for name, mask in frame_masks.items():
            if name != SHELF and mask.any():
                sizes[name].append(int(mask.sum()))
    if not any(sizes.values()):
        raise DataError(
            f"no object is visible in the {len(frames)} training frame{'s' * (len(frames) != 1)} "
            "(every object mask is empty inside the bin): the model would learn nothing"
        )
    return Model(
        objects=objects,
        counts=count_histograms(features, masks, objects),
        sizes=sizes,
        params=params if params is not None else paper_params(),
        features=known_features(use_features),
        info={"jaxseg": __version__, **(info or {})},
    )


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


class _Damage(Exception):
    """What is wrong with one field of a model file (``model_from_json`` names the file)."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"field {field!r}: {problem}")


def _size_problem(name: str, values) -> str | None:
    """What is wrong with the training sizes ``values`` of object ``name``; None if nothing."""
    bad = [values] if not isinstance(values, list) else [v for v in values if not _is_count(v)]
    if bad:
        return (
            f"the sizes of {name!r} must be whole pixel counts from 1 to {MAX_COUNT:g}, "
            f"got {shown(repr(bad[0]), 40)}"
        )
    return None


def _is_count(value) -> bool:
    return isinstance(value, Integral) and not isinstance(value, bool) and 1 <= value <= MAX_COUNT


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
        raise _Damage("objects", "must be a list of object names")
    twice = [name for name in value if value.count(name) > 1]
    if twice:
        raise _Damage("objects", f"{twice[0]!r} is listed twice")
    if SHELF not in value:
        raise _Damage("objects", f"has no {SHELF!r} entry")
    try:
        return tuple(check_name(name, "object") for name in value)
    except DataError as error:
        raise _Damage("objects", str(error)) from None


def _counts(value, objects: tuple[str, ...]) -> np.ndarray:
    if not isinstance(value, dict):
        raise _Damage("counts", "must map each object to its histograms")
    missing = [name for name in objects if name not in value]
    if missing:
        raise _Damage("counts", f"has no histograms for {missing[0]!r}")
    extra = [name for name in value if name not in objects]
    if extra:
        raise _Damage("counts", f"has histograms for {extra[0]!r}, which 'objects' does not list")
    counts = np.zeros((len(objects), len(FEATURES), MAX_BINS))
    for row, name in enumerate(objects):
        histograms = value[name]
        if not isinstance(histograms, dict):
            raise _Damage("counts", f"the entry of {name!r} must map features to histograms")
        for f, feature in enumerate(FEATURES):
            values = _numbers(histograms.get(feature))
            if values is not None and values.shape == (N_BINS[feature],):
                if not np.all(np.isfinite(values)):
                    raise _Damage("counts", f"the {feature} histogram of {name!r} is not finite")
            if (
                values is None
                or values.shape != (N_BINS[feature],)
                or not np.all((values >= 0) & (values <= MAX_COUNT))
            ):
                raise _Damage(
                    "counts",
                    f"the {feature} histogram of {name!r} must be {N_BINS[feature]} counts "
                    f"from 0 to {MAX_COUNT:g}",
                )
            counts[row, f, : N_BINS[feature]] = values
    return counts


def _sizes(value, objects: tuple[str, ...]) -> dict[str, list[int]]:
    if not isinstance(value, dict):
        raise _Damage("sizes", "must map objects to lists of pixel counts")
    extra = [name for name in value if name not in objects]
    if extra:
        raise _Damage("sizes", f"has sizes for {extra[0]!r}, which 'objects' does not list")
    sizes = {}
    for name, values in value.items():
        problem = _size_problem(name, values)
        if problem:
            raise _Damage("sizes", problem)
        sizes[name] = list(values)
    return sizes


def _params(value) -> Params:
    if not isinstance(value, dict):
        raise _Damage("params", "must map parameter names to values")
    unknown = sorted(set(value) - set(Params._fields))
    if unknown:
        raise _Damage("params", f"has an unknown parameter {unknown[0]!r}")
    fields = {}
    for key, reference in paper_params()._asdict().items():
        if key not in value:
            raise _Damage("params", f"has no {key}")
        numbers = _numbers(value[key])
        shape = np.shape(reference)
        what = "a finite number" if shape == () else f"{int(np.prod(shape))} finite numbers"
        array = None if numbers is None else jnp.asarray(numbers, jnp.float32)
        if array is None or array.shape != shape or not bool(jnp.all(jnp.isfinite(array))):
            raise _Damage("params", f"{key} must be {what}")
        fields[key] = array
    params = Params(**fields)
    problem = out_of_range(params)
    if problem:
        raise _Damage("params", problem)
    return params


def _natural(value, params: Params) -> None:
    """``params_natural``, a copy of ``params``' natural values for reading, must agree with
    them: an edit there would otherwise be ignored."""
    if not isinstance(value, dict):
        raise _Damage("params_natural", "must map parameter names to values")
    naturals = describe(params, digits=None)
    unknown = sorted(set(value) - set(naturals))
    if unknown:
        raise _Damage("params_natural", f"has an unknown parameter {unknown[0]!r}")
    for name, natural in naturals.items():
        given = value.get(name)
        close = isinstance(given, (int, float)) and np.isclose(given, natural, 1e-4, 1e-6)
        if not close:  # the copy is rounded to 6 decimals
            raise _Damage(
                "params_natural",
                f"{name} is {given!r}, but params give {natural:.6g}: params_natural is a copy for "
                "reading; edit params (unconstrained) and delete params_natural, or re-save "
                "the model with jaxseg.make_params and jaxseg.save_model",
            )


def _features(value) -> tuple[str, ...]:
    names = value if isinstance(value, list) and all(isinstance(n, str) for n in value) else None
    if not names or any(name not in FEATURES for name in names) or len(set(names)) != len(names):
        raise _Damage("features", f"must list some of {','.join(FEATURES)}, each once")
    return tuple(names)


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
        missing = [
            key for key in ("objects", "counts", "sizes", "params", "features") if key not in data
        ]
        if missing:
            raise _Damage(missing[0], "missing")
        objects = _objects(data["objects"])
        params = _params(data["params"])
        if "params_natural" in data:
            _natural(data["params_natural"], params)
        info = data.get("info", {})
        if not isinstance(info, dict):
            raise _Damage("info", "must be a mapping")
        counts, sizes = _counts(data["counts"], objects), _sizes(data["sizes"], objects)
        features = _features(data["features"])
    except _Damage as error:
        raise ModelFileError(f"{source} is damaged: {error}") from None
    try:
        return Model(objects, counts, sizes, params, features, dict(info))
    except ModelFileError as error:
        raise ModelFileError(f"{source} is damaged: {error}") from None


def save_model(model: Model, path: str | Path) -> None:
    """Write ``model`` to ``path`` atomically (overwrites: callers ask first)."""
    path = Path(path)
    text = json.dumps(model_to_json(model), separators=(",", ":"))
    handle, temporary = tempfile.mkstemp(
        dir=path.parent or ".", prefix=f".{path.name}.", suffix=".tmp"
    )
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, umask_mode(0o666))
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def load_model(path: str | Path) -> Model:
    """Read a model file; any damage gives a ModelFileError naming the problem."""
    path = Path(path)
    try:
        text = path.read_bytes()
    except OSError as error:
        raise ModelFileError(f"cannot read model {path}: {error.strerror}") from None
    try:
        data = json.loads(text)
    except (json.JSONDecodeError, UnicodeDecodeError):
        raise ModelFileError(f"{path} is not a jaxseg model file (not valid JSON)") from None
    return model_from_json(data, str(path))
