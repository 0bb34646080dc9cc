"""The segmenter a run's variant options ask for: a feature subset, post-processing, random-forest
posteriors (with their training frames), extra candidates."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

from ..constants import MIN_SAMPLES_LEAF, N_TREES, POSTERIORS
from ..errors import JaxsegError
from ..io import resolve_data_path
from ..model import Model, known_features
from ..pipeline import Segmenter
from ..segments.shapes import SegmentConfig
from ..variants.extras import add_extra_candidates
from ..variants.forest import Forests, ForestSegmenter
from .data import load_selected, open_data, recorded_data
from .evaluation import Prepared


def variant_model(model: Model, features: Sequence[str] | None = None) -> Model:
    """``model`` using only ``features`` of its features (None: all of them); names it was not
    fitted with are refused."""
    return model if features is None else model.with_features(known_features(features))


def forest_source(model: Model, spec: str | None = None) -> tuple[str, str | None]:
    """The forest's training frames as (data set, frame selection or None for all): ``spec``
    ``DATA[:FRAMES]``, else the model's own training frames (``recorded_data``)."""
    if spec is not None:
        data, colon, selection = spec.partition(":")
        if colon and not selection:
            raise JaxsegError(f"--forest-train {spec!r} names no frames after the colon")
        return data, selection or None
    if "data" not in model.info:
        raise JaxsegError("the model does not say what it was fitted on; pass --forest-train")
    for key in ("data", "data_path", "frames"):
        if not isinstance(model.info.get(key), (str, type(None))):
            raise JaxsegError(
                f"the model's info.{key} is {model.info[key]!r}, not text; pass --forest-train"
            )
    frames = model.info.get("frames")
    return recorded_data(model.info), None if frames in (None, "all") else frames


def default_load(data: str, selection: str | None) -> Prepared:
    """Open ``data`` and read the frames of ``selection`` with their features."""
    return load_selected(open_data(data), selection)


def forest_training(
    model: Model,
    spec: str | None = None,
    *,
    data: str | Path | None = None,
    tested: Sequence[str] = (),
    load: Callable[[str, str | None], Prepared] = default_load,
) -> tuple[Prepared, list[str]]:
    """The forest's training frames (``forest_source``), read by ``load``, and the names of
    those among ``tested`` (the frames to segment, of data set ``data``): not held out."""
    source, selection = forest_source(model, spec)
    try:
        train = load(source, selection)
    except JaxsegError as error:
        if spec is not None:
            raise
        raise JaxsegError(
            f"{error} (the model says it was fitted on {source!r}; pass --forest-train "
            "DATA[:FRAMES])"
        ) from None
    same = data is not None and resolve_data_path(source).resolve() == (
        resolve_data_path(data).resolve()
    )
    return train, [frame.name for frame in train.frames if same and frame.name in tested]


def variant_segmenter(
    model: Model,
    config: SegmentConfig = SegmentConfig(),
    *,
    posterior: str = "likelihoods",
    train: Prepared | None = None,
    seed: int = 0,
    n_trees: int = N_TREES,
    min_samples_leaf: int = MIN_SAMPLES_LEAF,
) -> Segmenter:
    """A ``Segmenter`` with ``config``, whose posteriors are the model's likelihoods, or those
    of random forests (``posterior`` "forest": on HSV and the other features; "raw_forest": on
    raw RGB-D) trained on ``train`` (``forest_training``)."""
    if posterior not in POSTERIORS:
        raise JaxsegError(f"unknown posterior {posterior!r}; known: {', '.join(POSTERIORS)}")
    if posterior == "likelihoods":
        return Segmenter(model, config)
    if train is None:
        raise JaxsegError(f"the {posterior} posteriors need training frames")
    forests = Forests(
        train.frames,
        train.features,
        kind="raw" if posterior == "raw_forest" else "features",
        use_features=model.features,
        seed=seed,
        n_trees=n_trees,
        min_samples_leaf=min_samples_leaf,
    )
    return ForestSegmenter(model, forests, config)


def with_extra_candidates(
    prepared: Prepared,
    known: Sequence[str],
    count: int,
    *,
    seed: int = 0,
    positions: Sequence[int] | None = None,
) -> Prepared:
    """``prepared`` with ``count`` extra candidates from ``known`` added to each frame
    (``jaxseg.variants.extras.add_extra_candidates``; ``positions``: the frames' places in the
    selection, on which their draws depend)."""
    if not count:
        return prepared
    frames = add_extra_candidates(prepared.frames, known, count, seed=seed, positions=positions)
    return prepared._replace(frames=frames)
