"""Training batches: leave-one-frame-out histograms, targets and masks on shared canvases.

Frame k is scored with tables counted on the other training frames, so sharper tables do not
win just by memorising the pixels they are scored on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..core.tables import count_histograms
from ..features import FeatureImages
from ..frame import Frame
from ..model import Model, training_masks
from ..pipeline import CanvasBatch, canvas_batches
from ..runs.evaluation import Prepared
from .config import BATCH_SIZE
from .soft import LearnBatch


class Scored(NamedTuple):
    """Frames to score in training (with their features), frame i a copy of training frame
    ``sources[i]``."""

    prepared: Prepared
    sources: list[int]


def frame_counts(frame: Frame, features: FeatureImages, objects: Sequence[str]) -> np.ndarray:
    """One frame's histograms (N, 6, MAX_BINS) in the row order ``objects``."""
    return count_histograms([features], [training_masks(frame, features)], objects)


def all_frame_counts(prepared: Prepared, model: Model) -> list[np.ndarray]:
    return [frame_counts(f, x, model.objects) for f, x in zip(prepared.frames, prepared.features)]


def leave_one_out_models(prepared: Prepared, model: Model) -> list[Model]:
    """Per training frame, ``model`` with the histograms and sizes of the other frames only."""
    per_frame = all_frame_counts(prepared, model)
    total = np.sum(per_frame, axis=0)
    models = []
    for index, (frame, features) in enumerate(zip(prepared.frames, prepared.features)):
        own = {name: int(mask.sum()) for name, mask in training_masks(frame, features).items()}
        sizes = {name: list(values) for name, values in model.sizes.items()}
        for name, size in own.items():
            if name in sizes and size > 0:
                sizes[name].remove(size)
        counts = total - per_frame[index]
        models.append(Model(model.objects, counts, sizes, model.params, model.features, model.info))
    return models


def make_batches(
    prepared: Prepared,
    model: Model,
    *,
    batch_size: int = BATCH_SIZE,
    leave_one_out: bool = True,
    scored: Scored | None = None,
    slots: int | None = None,
) -> list[LearnBatch]:
    """Leave-one-frame-out training batches grouped by canvas; every batch has as many candidate
    slots as the most crowded training frame (so one compile serves all), and short batches are
    filled with copies that count no pairs; a batch holds at most as many frames as there are.
    With ``leave_one_out=False`` every frame is scored with ``model``'s own tables (for frames
    the model was not fitted on). ``scored`` gives the frames to score instead of ``prepared``'s
    (altered copies, ``augment``): each with the tables of the training frames but its source.
    ``slots`` fixes the candidate slots (at least the most crowded frame's), so that batches of
    different frame subsets share one compiled shape."""
    scored = scored or Scored(prepared, list(range(len(prepared.frames))))
    frames = scored.prepared
    batch_size = min(batch_size, len(frames.frames))  # no padding beyond the frames there are
    if leave_one_out:
        per_frame = all_frame_counts(prepared, model)
        total = np.sum(per_frame, axis=0)
    else:
        total = np.asarray(model.counts)
        per_frame = [np.zeros_like(total)] * len(prepared.frames)
    held = [per_frame[source] for source in scored.sources]
    slots = max(slots or 0, 1 + max(len(frame.candidates) for frame in frames.frames))
    rows = [model.rows(frame.candidates) for frame in frames.frames]
    return [
        _batch(frames, batch, slots, held, total)
        for batch in canvas_batches(frames.features, rows, batch_size, slots=slots)
    ]


def _batch(prepared, batch: CanvasBatch, slots, per_frame, total) -> LearnBatch:
    """The targets, bin masks and true sizes of a canvas batch's frames (zero for the copies
    that fill it), padded onto its canvas."""
    size = len(batch.indices)
    height, width = batch.shape
    targets = np.zeros((size, slots, height, width), np.float32)
    bin_mask = np.zeros((size, height, width), np.float32)
    true_counts = np.zeros((size, slots), np.float32)
    for b, index in enumerate(batch.indices):
        frame, feats = prepared.frames[index], prepared.features[index]
        h, w = feats.bin_mask.shape
        bin_mask[b, :h, :w] = feats.bin_mask
        for slot, name in enumerate(frame.candidates, start=1):
            mask = frame.masks.get(name) if frame.masks else None
            if mask is not None and mask.any() and b < batch.real:
                targets[b, slot, :h, :w] = feats.crop_image(mask)
                true_counts[b, slot] = mask.sum()
    loo = np.stack([total - per_frame[i] for i in batch.indices]).astype(np.float32)
    return LearnBatch(batch.canvas, loo, targets, bin_mask, true_counts)
