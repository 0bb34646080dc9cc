"""Segmenting many frames: batching onto fixed canvases, the JAX dense stages, the host stages.

Crops are padded to canvases whose sides are multiples of ``CANVAS_STEP`` (a 640 x 480 crop fits
one exactly), so a data set of varied crops compiles a few shapes only; ``canvas_batches`` groups
frames onto them, for segmentation and for learning alike.
"""

from __future__ import annotations

import copy
import math
from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from numbers import Integral
from typing import NamedTuple

import cv2
import jax.numpy as jnp
import numpy as np

from .core.blur import RADIUS, reflect_pad
from .core.params import constrain
from .core.posterior import (
    HEIGHT2D_OFFSET,
    HEIGHT3D_CODES,
    Canvas,
    fast_smoothed_posteriors,
    smoothed_posteriors,
)
from .errors import JaxsegError
from .features import FeatureImages, check_features
from .frame import SHELF, Frame
from .model import Model
from .segments.shapes import GRAPH_CUTS, SegmentConfig, segment_frame

CANVAS_STEP = 160  # learning's batches: few shapes, each a costly compile
SEGMENT_CANVAS_STEP = 64  # segmentation: less padding computed, a few more (cheap) compiles
BATCH_SIZE = 1  # on CPU, one frame per call is fastest per frame (docs/performance.md)


def canvas_shape(crop_shape: tuple[int, int], step: int = CANVAS_STEP) -> tuple[int, int]:
    """Crop (h, w) rounded up to multiples of ``step``.

    >>> canvas_shape((480, 495)), canvas_shape((100, 161)), canvas_shape((345, 525), 64)
    ((480, 640), (160, 320), (384, 576))
    """
    return tuple(step * math.ceil(size / step) for size in crop_shape)


def joint_codes(features: FeatureImages) -> tuple[np.ndarray, np.ndarray]:
    """The two joint codes of ``Canvas`` (crop-sized int32); 3D codes win over height2D."""
    color, edge, miss3d, dist2shelf, height3d, height2d = features.codes
    appearance = color.astype(np.int32)  # (color + 1) * 9 + (edge + 1) * 3 + (miss3d + 1)
    appearance *= 9
    appearance += 3 * edge + miss3d
    appearance += 13
    geometry = dist2shelf.astype(np.int32)  # (dist2shelf + 1) * 257 + height3d + 1
    geometry *= HEIGHT3D_CODES
    geometry += height3d
    geometry += HEIGHT3D_CODES + 1
    np.copyto(geometry, height2d + np.int32(HEIGHT2D_OFFSET + 1), where=geometry <= 0)
    return appearance, geometry


def build_canvas(
    features: Sequence[FeatureImages],
    rows: Sequence[Sequence[int]],
    canvas: tuple[int, int],
    *,
    slots: int | None = None,
) -> Canvas:
    """Stack frames onto a canvas, each with its REFLECT_101 margin; candidate rows are padded
    to ``slots`` (default: the longest) with invalid slots."""
    codes = np.stack([reflect_pad(np.stack(joint_codes(f)), RADIUS, canvas) for f in features])
    masks = np.stack([reflect_pad(f.bin_mask, RADIUS, canvas) for f in features])
    slots = slots or max(len(r) for r in rows)
    valid = np.array([[slot < len(r) for slot in range(slots)] for r in rows])
    padded = np.array([list(r) + [r[0]] * (slots - len(r)) for r in rows], np.int32)
    return Canvas(
        appearance=codes[:, 0],
        geometry=codes[:, 1],
        bin_mask=masks,
        candidates=padded,
        candidate_valid=valid,
    )


SIMD_COLUMNS = 64  # windows start and end where OpenCV's vector loops over a row do


def blur_nonzero(image: np.ndarray, sigma: float) -> np.ndarray:
    """``cv2.GaussianBlur`` (31 x 31, REFLECT_101) of a 2D float image, the same numbers, computed
    on the window of its non-zero pixels grown by twice the kernel's radius: 0 beyond it.

    The window's columns start at a multiple of ``SIMD_COLUMNS`` and span a multiple of it (or
    reach the image's edge), so every output pixel is summed as in the whole image's blur.

    >>> image = np.zeros((200, 300), np.float32); image[50:60, 100:120] = 1
    >>> whole = cv2.GaussianBlur(image, (31, 31), 4.0, borderType=cv2.BORDER_REFLECT_101)
    >>> bool(np.array_equal(blur_nonzero(image, 4.0), whole))
    True
    """
    size, margin = 2 * RADIUS + 1, 2 * RADIUS
    rows, columns = np.flatnonzero(image.any(axis=1)), np.flatnonzero(image.any(axis=0))
    height, width = image.shape
    if rows.size == 0:
        return np.zeros_like(image)
    top, bottom = max(rows[0] - margin, 0), min(rows[-1] + 1 + margin, height)
    left = max(columns[0] - margin, 0) // SIMD_COLUMNS * SIMD_COLUMNS
    right = columns[-1] + 1 + margin
    right = min(left + -(-(right - left) // SIMD_COLUMNS) * SIMD_COLUMNS, width)
    if (bottom - top) * (right - left) >= height * width // 2:
        return cv2.GaussianBlur(image, (size, size), sigma, borderType=cv2.BORDER_REFLECT_101)
    window = np.ascontiguousarray(image[top:bottom, left:right])
    blurred = np.zeros_like(image)
    blurred[top:bottom, left:right] = cv2.GaussianBlur(
        window, (size, size), sigma, borderType=cv2.BORDER_REFLECT_101
    )
    return blurred


class CanvasBatch(NamedTuple):
    """Frames on one canvas: ``indices`` of the frames (the first ``real``, then copies of the
    first to fill the batch), the canvas size (h, w) and the stacked ``Canvas``."""

    indices: list[int]
    real: int
    shape: tuple[int, int]
    canvas: Canvas


def canvas_batches(
    features: Sequence[FeatureImages],
    rows: Sequence[Sequence[int]],
    batch_size: int,
    *,
    slots: int | None = None,
    step: int = CANVAS_STEP,
    fill: bool = True,
) -> Iterator[CanvasBatch]:
    """Frames grouped by canvas (crops rounded up to multiples of ``step``; and, unless
    ``slots`` fixes it for all, by their number of table ``rows``), in batches of
    ``batch_size``; a short batch is filled with copies of its first frame, so the batch size
    never changes the compiled shape; with ``fill`` False only up to the next power of two
    (``padded_size``: a few more shapes, no batch computing many copies)."""
    groups = defaultdict(list)
    for index, (f, frame_rows) in enumerate(zip(features, rows, strict=True)):
        shape = canvas_shape(f.bin_mask.shape, step)
        groups[shape, slots or len(frame_rows)].append(index)
    for (shape, _), members in groups.items():
        for start in range(0, len(members), batch_size):
            chunk = members[start : start + batch_size]
            size = batch_size if fill else padded_size(len(chunk), batch_size)
            padded = chunk + [chunk[0]] * (size - len(chunk))
            canvas = build_canvas(
                [features[i] for i in padded], [rows[i] for i in padded], shape, slots=slots
            )
            yield CanvasBatch(padded, len(chunk), shape, canvas)


def padded_size(count: int, batch_size: int) -> int:
    """The batch a short chunk of ``count`` frames is computed as: the next power of two, at
    most ``batch_size``.

    >>> [padded_size(n, 7) for n in (1, 2, 3, 5, 7)]
    [1, 2, 4, 7, 7]
    """
    return min(1 << (count - 1).bit_length(), batch_size)


class Segmented(NamedTuple):
    """The result for one frame: crop-sized segments per candidate (and "shelf"); where the
    segmenter keeps them, the smoothed posteriors (O, h, w), crop-sized, slot 0 the shelf, then
    the candidates in order."""

    segments: dict[str, np.ndarray]
    features: FeatureImages
    smoothed: np.ndarray | None = None

    def full_masks(self) -> dict[str, np.ndarray]:
        return {name: self.features.uncrop(mask) for name, mask in self.segments.items()}


def check_inputs(
    features: Sequence[FeatureImages],
    candidates: Sequence[Sequence[str]],
    frames: Sequence[Frame] | None,
) -> None:
    """Refuse lists of different lengths and candidate lists a frame could not have (empty,
    an object twice, the shelf, a bare string)."""
    lengths = {"features": len(features), "candidates": len(candidates)}
    if frames is not None:
        lengths["frames"] = len(frames)
    if len(set(lengths.values())) > 1:
        raise JaxsegError(f"one entry per frame in each list, got {lengths}")
    for index, names in enumerate(candidates):
        if (
            isinstance(names, str)
            or len(names) == 0
            or SHELF in names
            or len(set(names)) < len(names)
        ):
            raise JaxsegError(
                f"the candidates of frame #{index}, {names!r}, must be a list of distinct "
                f"objects (at least one, not {SHELF!r})"
            )


class Segmenter:
    """Segments frames with a model and a post-processing variant. Its options are set when it
    is made (``keep_posteriors``: results carry their smoothed posteriors); ``with_posteriors``
    gives a twin that differs in that alone, sharing the programs compiled so far.

    >>> # segmenter = Segmenter(model); results = segmenter.segment(features, candidates)
    """

    def __init__(
        self,
        model: Model,
        config: SegmentConfig = SegmentConfig(),
        *,
        batch_size: int = BATCH_SIZE,
        keep_posteriors: bool = False,
    ):
        if isinstance(batch_size, bool) or not isinstance(batch_size, Integral) or batch_size < 1:
            raise JaxsegError(f"batch_size must be a whole number >= 1, got {batch_size!r}")
        self.model = model
        self.config = config.check()
        self.batch_size = batch_size
        self._keep_posteriors = bool(keep_posteriors)
        self.canvas_step = SEGMENT_CANVAS_STEP  # crops padded to multiples of it
        self.counts = jnp.asarray(model.counts, jnp.float32)
        self.weights = jnp.asarray(model.feature_weights)
        self.sigma = float(constrain(model.params).posterior_sigma)
        self._compiled: set[tuple] = set()  # canvas shapes warmed up

    @property
    def keep_posteriors(self) -> bool:
        """Whether results carry their smoothed posteriors (set when the segmenter is made)."""
        return self._keep_posteriors

    def with_posteriors(self, keep: bool = True) -> Segmenter:
        """This segmenter, or where ``keep`` differs a copy that keeps (or drops) the
        posteriors in its results; the copy shares the canvases compiled so far."""
        if bool(keep) == self._keep_posteriors:
            return self
        twin = copy.copy(self)
        twin._keep_posteriors = bool(keep)
        return twin

    def smooth(self, image: np.ndarray) -> np.ndarray:
        """The posterior smoothing of one crop-sized image (OpenCV; equals the JAX blur)."""
        return blur_nonzero(image, self.sigma)

    def _batches(self, features, candidates) -> Iterator[tuple[list[int], Canvas]]:
        rows = [self.model.rows(names) for names in candidates]
        batches = canvas_batches(features, rows, self.batch_size, step=self.canvas_step, fill=False)
        for batch in batches:
            yield batch.indices[: batch.real], batch.canvas

    def grid(self, features: FeatureImages, frame: Frame | None):
        """The graph-cut labellings' Potts weights for a frame's crop (None for the others);
        the depth-edge cut needs the frame (its depth)."""
        if self.config.labelling not in GRAPH_CUTS:
            return None
        from .segments import graphcut

        if self.config.labelling == "graph_cut":
            return graphcut.uniform_grid(features.bin_mask.shape)
        if frame is None:
            raise JaxsegError("the depth-edge graph cut needs the frames (their depth)")
        depth = None if frame.depth is None else features.crop_image(frame.depth)
        return graphcut.depth_edge_grid(depth, features.bin_mask.shape)

    def posteriors(
        self,
        features: Sequence[FeatureImages],
        candidates: Sequence[Sequence[str]],
        *,
        frames: Sequence[Frame] | None = None,
    ) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
        """Yield ``(frame index, posterior, smoothed)``, both (O, h, w) crop-sized (``frames``
        is for posterior sources that need the images, see ``jaxseg.variants.forest``)."""
        for f in features:
            check_features(f)
        pending = None  # dispatch the next batch before handing out this one: JAX runs
        for batch in self._batches(features, candidates):  # it while the host segments
            launched = (batch[0], self._dispatch(batch[1]))
            if pending is not None:
                yield from self._unpack(features, *pending)
            pending = launched
        if pending is not None:
            yield from self._unpack(features, *pending)

    def _dispatch(self, canvas: Canvas):
        dense = fast_smoothed_posteriors if self.config.dense == "fast" else smoothed_posteriors
        return dense(self.model.params, self.counts, self.model.shelf_row, self.weights, canvas)

    @staticmethod
    def _unpack(features, chunk, outputs):
        posterior, smoothed = (np.asarray(output) for output in outputs)
        for slot, index in enumerate(chunk):
            h, w = features[index].bin_mask.shape
            yield (
                index,
                posterior[slot, :, RADIUS : RADIUS + h, RADIUS : RADIUS + w],
                smoothed[slot, :, :h, :w],
            )

    def warm_up(
        self, features: Sequence[FeatureImages], candidates: Sequence[Sequence[str]]
    ) -> None:
        """Compile every canvas shape these frames need and no earlier call compiled: one
        batch per new (canvas, candidate count, batch size), built only for that batch."""
        rows = [self.model.rows(names) for names in candidates]
        members = defaultdict(list)  # (canvas shape, rows) -> the frames that need it
        for index, (f, frame_rows) in enumerate(zip(features, rows, strict=True)):
            shape = canvas_shape(f.bin_mask.shape, self.canvas_step)
            members[shape, len(frame_rows)].append(index)
        for key, indices in members.items():
            sizes = {self.batch_size} if len(indices) >= self.batch_size else set()
            if len(indices) % self.batch_size:
                sizes.add(padded_size(len(indices) % self.batch_size, self.batch_size))
            for size in sizes - {done for known, done in self._compiled if known == key}:
                self._compiled.add((key, size))
                index = indices[0]
                batch = canvas_batches(
                    [features[index]], [rows[index]], size, step=self.canvas_step
                )
                self._dispatch(next(batch).canvas)[1].block_until_ready()

    def segment(
        self,
        features: Sequence[FeatureImages],
        candidates: Sequence[Sequence[str]],
        *,
        progress: Callable[[int], None] | None = None,
        frames: Sequence[Frame] | None = None,
    ) -> list[Segmented]:
        """Segment every candidate of every frame; ``progress(1)`` is called per frame done.
        ``frames`` (the frames of ``features``) are needed by the depth-edge graph cut and the
        random-forest posteriors. Frames with objects the model does not know are refused
        before any is segmented."""
        check_inputs(features, candidates, frames)
        self.model.check_known(candidates, None if frames is None else [f.name for f in frames])
        results: list[Segmented | None] = [None] * len(features)
        for index, posterior, smoothed in self.posteriors(features, candidates, frames=frames):
            names = candidates[index]
            sizes = [None] + [self.model.size_stats(name) for name in names]
            grid = self.grid(features[index], None if frames is None else frames[index])
            segments = segment_frame(
                posterior,
                smoothed,
                features[index].bin_mask,
                sizes,
                self.smooth,
                self.config,
                grid=grid,
            )
            kept = smoothed if self.keep_posteriors else None
            results[index] = Segmented(dict(zip((SHELF, *names), segments)), features[index], kept)
            if progress is not None:
                progress(1)
        return results
