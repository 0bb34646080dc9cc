"""Random-forest posteriors with scikit-learn: a forest per bin, trained on its candidates (the
shelf included), gives each pixel's posterior instead of the likelihoods and Bayes; everything
after it is unchanged. Inputs "features" (HSV and the other five codes) or "raw" (RGB-D); seeded,
so results repeat (docs/method.md#variants).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator, Sequence

import cv2
import numpy as np

from ..constants import MIN_SAMPLES_LEAF, N_TREES
from ..errors import DataError, JaxsegError, UnknownObjectError
from ..features import FEATURES, FeatureImages
from ..frame import SHELF, Frame
from ..model import Model, training_masks
from ..pipeline import Segmenter
from ..segments.shapes import SegmentConfig

KINDS = {
    "features": ("hue", "saturation", "value", *FEATURES[1:]),
    "raw": ("red", "green", "blue", "depth"),
}
SAMPLES_PER_OBJECT = 5000


def input_columns(kind: str, use_features: Sequence[str] = FEATURES) -> list[int]:
    """The columns of ``pixel_inputs`` a forest uses: for ``"features"``, those of the chosen
    features ("color" stands for hue, saturation and value); ``"raw"`` uses all four.

    >>> input_columns("features", ["color", "height3d"]), input_columns("raw", ["edge"])
    ([0, 1, 2, 6], [0, 1, 2, 3])
    """
    if kind == "raw":
        return list(range(len(KINDS["raw"])))
    names = ["hue", "saturation", "value"] if "color" in use_features else []
    names += [name for name in FEATURES[1:] if name in use_features]
    return [KINDS["features"].index(name) for name in names]


def pixel_inputs(frame: Frame, features: FeatureImages, kind: str = "features") -> np.ndarray:
    """(h, w, k) float32 forest inputs of a frame's crop, in the order of ``KINDS[kind]``.

    >>> import jaxseg
    >>> frame = jaxseg.generate_frames(1, seed=0)[0]
    >>> pixel_inputs(frame, jaxseg.compute_features(frame), "raw").shape[-1]
    4
    """
    color = features.crop_image(frame.color)
    if kind == "features":
        hsv = cv2.cvtColor(np.ascontiguousarray(color), cv2.COLOR_RGB2HSV)
        planes = [*np.moveaxis(hsv, -1, 0), *features.codes[1:]]
    elif kind == "raw":
        if frame.depth is None:
            depth = np.zeros(features.bin_mask.shape, np.float32)
        else:
            depth = np.nan_to_num(features.crop_image(frame.depth), nan=0.0)
        planes = [*np.moveaxis(color, -1, 0), depth]
    else:
        raise DataError(f"unknown forest input kind {kind!r}; choose from {tuple(KINDS)}")
    return np.stack(planes, axis=-1).astype(np.float32)


class Forests:
    """Per-bin random forests: training samples of every object, a forest per candidate set.

    Args:
      frames, features: the labelled training frames and their features.
      kind: ``"features"`` or ``"raw"`` (see the module docstring).
      use_features: for ``"features"``, the subset of the six features to use.
      samples_per_object: pixels drawn per object (the shelf included).
      seed: seeds the pixel draws and the forests.
      n_trees, min_samples_leaf: the forests' size and leaf-size regularisation.
    """

    def __init__(
        self,
        frames: Sequence[Frame],
        features: Sequence[FeatureImages],
        *,
        kind: str = "features",
        use_features: Sequence[str] = FEATURES,
        samples_per_object: int = SAMPLES_PER_OBJECT,
        seed: int = 0,
        n_trees: int = N_TREES,
        min_samples_leaf: int = MIN_SAMPLES_LEAF,
    ):
        if not frames:
            raise DataError("the random forest needs labelled training frames")
        if kind not in KINDS:
            raise DataError(f"unknown forest input kind {kind!r}; choose from {tuple(KINDS)}")
        self.kind, self.seed = kind, seed
        self.columns = input_columns(kind, use_features)
        if not self.columns:
            raise DataError(f"no forest inputs: unknown features {tuple(use_features)}")
        self.n_trees, self.min_samples_leaf = n_trees, min_samples_leaf
        self.known = {SHELF} | {name for frame in frames for name in frame.candidates}
        self.samples = _draw_samples(frames, features, kind, samples_per_object, seed)
        self._forests: dict[tuple[str, ...], object] = {}

    def forest(self, candidates: Sequence[str]):
        """``(class names, forest)`` of a bin (trained on first use); class i is name i of the
        sorted shelf + candidates."""
        unknown = [name for name in candidates if name not in self.known]
        if unknown:
            raise UnknownObjectError(f"object {unknown[0]!r} has no random-forest training data")
        key = tuple(sorted({SHELF, *candidates}))
        if key not in self._forests:
            try:
                from sklearn.ensemble import RandomForestClassifier
            except ImportError:
                raise JaxsegError(
                    "random forests need scikit-learn: pip install 'jaxseg[variants]'"
                ) from None

            names = [name for name in key if name in self.samples]
            inputs = np.concatenate([self.samples[name] for name in names])[:, self.columns]
            labels = np.concatenate(
                [np.full(len(self.samples[name]), key.index(name)) for name in names]
            )
            forest = RandomForestClassifier(
                n_estimators=self.n_trees,
                min_samples_leaf=self.min_samples_leaf,
                random_state=self.seed,
                n_jobs=1,
            )
            self._forests[key] = (key, forest.fit(inputs, labels))
        return self._forests[key]

    def posterior(
        self, frame: Frame, features: FeatureImages, candidates: Sequence[str]
    ) -> np.ndarray:
        """(1 + len(candidates), h, w) float32 posteriors, slot 0 the shelf; outside the bin
        mask shelf = 1, objects = 0; each pixel's slots sum to 1."""
        key, forest = self.forest(candidates)
        slots = (SHELF, *candidates)
        inside = features.bin_mask
        posterior = np.zeros((len(slots), *inside.shape), np.float32)
        posterior[0] = 1.0
        inputs = pixel_inputs(frame, features, self.kind)[inside][:, self.columns]
        probabilities = forest.predict_proba(inputs)
        column = {int(label): index for index, label in enumerate(forest.classes_)}
        for slot, name in enumerate(slots):
            label = key.index(name)
            posterior[slot][inside] = probabilities[:, column[label]] if label in column else 0
        return posterior


def _draw_samples(frames, features, kind, samples_per_object, seed) -> dict[str, np.ndarray]:
    """Up to ``samples_per_object`` training pixels of each object, pooled over the frames:
    (n, k) inputs per object that has any labelled pixel."""
    masks = [training_masks(frame, feats) for frame, feats in zip(frames, features, strict=True)]
    names = sorted({name for frame_masks in masks for name in frame_masks})
    counts = {name: [int(m[name].sum()) if name in m else 0 for m in masks] for name in names}
    rng = np.random.default_rng(seed)
    picks = {}
    for name in names:
        total = sum(counts[name])
        if total:
            size = min(samples_per_object, total)
            picks[name] = np.sort(rng.choice(total, size=size, replace=False))
    samples = defaultdict(list)
    for index, (frame, feats, frame_masks) in enumerate(zip(frames, features, masks)):
        inputs = None
        for name, chosen in picks.items():
            start = sum(counts[name][:index])
            here = chosen[(chosen >= start) & (chosen < start + counts[name][index])] - start
            if here.size:
                inputs = pixel_inputs(frame, feats, kind) if inputs is None else inputs
                samples[name].append(inputs[frame_masks[name]][here])
    return {name: np.concatenate(parts) for name, parts in samples.items()}


class ForestSegmenter(Segmenter):
    """A ``Segmenter`` whose posteriors come from per-bin random forests (the model still gives
    the segment sizes and the smoothing sigma). Needs the frames: ``segment(..., frames=...)``.
    """

    def __init__(
        self,
        model: Model,
        forests: Forests,
        config: SegmentConfig = SegmentConfig(),
        **options,
    ):
        super().__init__(model, config, **options)
        self.forests = forests

    def posteriors(
        self,
        features: Sequence[FeatureImages],
        candidates: Sequence[Sequence[str]],
        *,
        frames: Sequence[Frame] | None = None,
    ) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        if frames is None:
            raise DataError("random-forest posteriors need the frames (their colour and depth)")
        for index, (frame, feats, names) in enumerate(zip(frames, features, candidates)):
            posterior = self.forests.posterior(frame, feats, names)
            yield index, posterior, np.stack([self.smooth(channel) for channel in posterior])

    def warm_up(self, features, candidates) -> None:
        """Train the forest of every candidate set these frames need."""
        for names in candidates:
            self.forests.forest(names)
