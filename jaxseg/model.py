"""A trained model: per-object feature histograms, segment sizes and parameters.

``Model`` checks its fields when it is made, whether in Python or by ``jaxseg.model_file``'s
loader; a wrong field is a ``FieldError`` that names it.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field
from numbers import Integral

import numpy as np

from .checks import check_name, clash, shown
from .core.params import Params, out_of_range, paper_params
from .core.tables import MAX_BINS, count_histograms
from .errors import DataError, JaxsegError, ModelFileError, UnknownObjectError
from .features import FEATURES, N_BINS, FeatureImages
from .frame import SHELF, Frame
from .segments.sizes import SizeStats
from .version import __version__

MAX_COUNT = 1e15  # the most pixels a histogram bin or a training mask counts (float32-safe)


class FieldError(ModelFileError):
    """What is wrong with one field of a model: "field 'sizes': ..." (``field`` names it)."""

    def __init__(self, field: str, problem: str):
        super().__init__(f"field {field!r}: {problem}")
        self.field = field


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
        check_objects(self.objects)
        check_counts(self.counts, self.objects)
        check_sizes(self.sizes, self.objects)
        problem = out_of_range(self.params)
        if problem:
            raise FieldError("params", problem)
        check_features(self.features)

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

    @property
    def features_without_data(self) -> tuple[str, ...]:
        """The features in use that no training pixel had a value of (frames without 3D
        information, say): their tables are uniform, so they cannot change a posterior."""
        empty = ~np.any(self.counts > 0, axis=(0, 2))
        return tuple(name for name, none in zip(FEATURES, empty) if none and name in self.features)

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


def check_objects(objects: Sequence[str]) -> None:
    """Each object named once (ignoring case: masks are files named after them), with a
    name usable as a file name, the shelf among them."""
    twice = [name for name in objects if list(objects).count(name) > 1]
    if twice:
        raise FieldError("objects", f"{twice[0]!r} is listed twice")
    if SHELF not in objects:
        raise FieldError("objects", f"has no {SHELF!r} entry")
    for name in objects:
        try:
            check_name(name, "object")
        except DataError as error:
            raise FieldError("objects", str(error)) from None
    same = clash(objects)
    if same:
        raise FieldError(
            "objects",
            f"a model lists each object once, ignoring case (masks are files named after "
            f"them): {' and '.join(map(repr, same))}",
        )


def check_counts(counts: np.ndarray, objects: Sequence[str]) -> None:
    """(len(objects), 6, MAX_BINS) histograms of finite counts from 0 to ``MAX_COUNT``."""
    if counts.shape != (len(objects), len(FEATURES), MAX_BINS):
        raise FieldError(
            "counts",
            f"counts have shape {counts.shape}, expected "
            f"({len(objects)}, {len(FEATURES)}, {MAX_BINS})",
        )
    if np.all(np.isfinite(counts) & (counts >= 0) & (counts <= MAX_COUNT)):
        return
    for row, name in enumerate(objects):
        for f, feature in enumerate(FEATURES):
            values = counts[row, f]
            if not np.all(np.isfinite(values)):
                raise FieldError("counts", f"the {feature} histogram of {name!r} is not finite")
            if not np.all((values >= 0) & (values <= MAX_COUNT)):
                raise FieldError(
                    "counts",
                    f"the {feature} histogram of {name!r} must be {N_BINS[feature]} counts "
                    f"from 0 to {MAX_COUNT:g}",
                )


def check_sizes(sizes: dict, objects: Sequence[str]) -> None:
    """Sizes of listed objects only, each a list of whole pixel counts."""
    extra = [name for name in sizes if name not in objects]
    if extra:
        raise FieldError("sizes", f"has sizes for {extra[0]!r}, which 'objects' does not list")
    for name, values in sizes.items():
        bad = [values] if not isinstance(values, list) else [v for v in values if not _is_count(v)]
        if bad:
            raise FieldError(
                "sizes",
                f"the sizes of {name!r} must be whole pixel counts from 1 to {MAX_COUNT:g}, "
                f"got {shown(repr(bad[0]), 40)}",
            )


def _is_count(value) -> bool:
    return isinstance(value, Integral) and not isinstance(value, bool) and 1 <= value <= MAX_COUNT


def check_features(features: Sequence[str]) -> None:
    """Some of ``FEATURES``, each once."""
    names = list(features)
    if not names or any(name not in FEATURES for name in names) or len(set(names)) != len(names):
        raise FieldError("features", f"must list some of {','.join(FEATURES)}, each once")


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
    """Learn histograms and segment sizes from labelled frames.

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
