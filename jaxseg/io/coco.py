"""COCO instance files and COCO's mask AP, through pycocotools: ground truth and segments as
run-length-encoded (RLE) annotations, and COCOeval (iouType "segm") beside the paper's protocol.

Image ids are 1 + a frame's place in its data set, category ids 1 + an object's place in
``categories`` (the data set's objects, sorted): a ground-truth file and a results file written
from the same data set match, whatever frames each selects.
"""

from __future__ import annotations

import contextlib
import copy
import io
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

import numpy as np
from pycocotools import mask as rle_masks
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

from ..errors import DataError
from ..frame import SHELF, Frame


class CocoScores(NamedTuple):
    """COCO mask AP (mean over IoU 0.50:0.95), AP at IoU 0.5 and at 0.75; how many ground-truth
    instances and segments were matched against each other."""

    ap: float
    ap50: float
    ap75: float
    n_truth: int
    n_segments: int


def encode_mask(mask: np.ndarray) -> dict:
    """A mask (non-zero: inside) as COCO's compressed RLE, its counts as text (JSON-ready).

    >>> encode_mask(np.eye(3, dtype=bool))
    {'size': [3, 3], 'counts': '013000'}
    """
    rle = rle_masks.encode(np.asfortranarray(np.asarray(mask, bool).astype(np.uint8)))
    return {"size": [int(side) for side in rle["size"]], "counts": rle["counts"].decode("ascii")}


def decode_mask(rle: dict) -> np.ndarray:
    """The bool mask of an RLE (``encode_mask``'s or any COCO tool's compressed RLE)."""
    counts = rle["counts"]
    counts = counts.encode("ascii") if isinstance(counts, str) else counts
    with _numpy_2_quiet():
        return rle_masks.decode({"size": list(rle["size"]), "counts": counts}).astype(bool)


@contextlib.contextmanager
def _numpy_2_quiet():
    """Silence pycocotools' (2.0.11) DeprecationWarning under NumPy 2 about ``__array__``'s
    copy keyword (its decoder works; the warning is about how it calls NumPy)."""
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore", message="__array__ implementation", category=DeprecationWarning
        )
        yield


def dataset_categories(dataset, extra: Iterable[str] = ()) -> list[str]:
    """The objects the frames of ``dataset`` name as candidates, sorted, then those of ``extra``
    (e.g. a model's other objects, for extra candidates) that none names, sorted."""
    names = {name for index in range(len(dataset)) for name in dataset.frame_candidates(index)}
    others = sorted(set(extra) - names - {SHELF})
    return sorted(names) + others


def image_ids(dataset) -> dict[str, int]:
    """Frame name -> COCO image id (1 + its place in the data set)."""
    return {name: place + 1 for place, name in enumerate(dataset.frame_names)}


def mask_annotation(mask: np.ndarray, image_id: int, category_id: int) -> dict:
    """One COCO annotation of a mask: RLE segmentation, area and bbox [x, y, width, height]."""
    rle = encode_mask(mask)
    area, box = rle_masks.area(_raw(rle)), rle_masks.toBbox(_raw(rle))
    return {
        "image_id": image_id,
        "category_id": category_id,
        "segmentation": rle,
        "area": int(area),
        "bbox": [float(value) for value in box],
    }


def _raw(rle: dict) -> dict:
    return {"size": rle["size"], "counts": rle["counts"].encode("ascii")}


def segment_score(result, slot: int) -> float:
    """The score of a segment: the mean smoothed posterior of its object inside it (``slot``: the
    object's place in the result's segments, shelf first; ``result``: a ``Segmented`` that
    kept its posteriors)."""
    if result.smoothed is None:
        raise DataError("segment scores need the posteriors: a Segmenter(keep_posteriors=True)")
    name = list(result.segments)[slot]
    inside = result.segments[name].astype(bool)
    return float(result.smoothed[slot][inside].mean()) if inside.any() else 0.0


class CocoCollector:
    """Gathers the images, ground truth and segments of frames, chunk by chunk, as COCO."""

    def __init__(self, categories: Sequence[str], ids: Mapping[str, int]):
        self.categories = list(categories)
        self.category_ids = {name: place + 1 for place, name in enumerate(self.categories)}
        self.ids = ids
        self.images: dict[int, dict] = {}
        self.truth: list[dict] = []
        self.segments: list[dict] = []

    @classmethod
    def for_dataset(cls, dataset, extra: Iterable[str] = ()) -> CocoCollector:
        """A collector whose ids are those of ``dataset`` (``dataset_categories``, ``image_ids``;
        ``extra``: a model's objects, for extra candidates)."""
        return cls(dataset_categories(dataset, extra), image_ids(dataset))

    @classmethod
    def for_frames(cls, frames: Sequence[Frame]) -> CocoCollector:
        """A collector for frames without their data set: image ids by place, categories the
        frames' candidates, sorted."""
        names = sorted({name for frame in frames for name in frame.candidates})
        return cls(names, {frame.name: place + 1 for place, frame in enumerate(frames)})

    def add(self, frames: Sequence[Frame], results: Sequence) -> None:
        """The ground truth and the segments of labelled frames (the frames without labels are
        left out), as COCO AP against these labels counts them."""
        for frame, result in zip(frames, results, strict=True):
            if frame.masks is not None:
                self.add_truth(frame)
                self.add_segments(frame, result, labelled_only=True)

    def merge(self, other: CocoCollector) -> None:
        """Add what ``other`` gathered (frames of the same data set: the same image ids) as if
        it had been added here: categories matched by name, truth numbered on."""
        names = {category: name for name, category in other.category_ids.items()}
        self.images.update(other.images)
        for annotation in other.truth:
            category = self._category(names[annotation["category_id"]])
            self.truth.append({**annotation, "category_id": category, "id": len(self.truth) + 1})
        for annotation in other.segments:
            category = self._category(names[annotation["category_id"]])
            self.segments.append({**annotation, "category_id": category})

    def _image(self, frame: Frame) -> int:
        image_id = self.ids[frame.name]
        height, width = frame.color.shape[:2]
        self.images[image_id] = {
            "id": image_id,
            "file_name": frame.color_file or frame.name,
            "height": height,
            "width": width,
        }
        return image_id

    def _category(self, name: str) -> int:
        """The id of ``name``; an object no frame names as a candidate (labelled only) gets the
        next id."""
        if name not in self.category_ids:
            self.categories.append(name)
            self.category_ids[name] = len(self.categories)
        return self.category_ids[name]

    def add_truth(self, frame: Frame) -> None:
        """The frame's image and one annotation per labelled, visible object (none without
        labels; the shelf is not an instance)."""
        image_id = self._image(frame)
        for name, mask in (frame.masks or {}).items():
            if name != SHELF and mask.any():
                annotation = mask_annotation(mask, image_id, self._category(name))
                annotation.update(id=len(self.truth) + 1, iscrowd=0)
                self.truth.append(annotation)

    def add_segments(self, frame: Frame, result, *, labelled_only: bool = False) -> None:
        """One result per non-empty segment with its ``segment_score`` (``labelled_only``: only
        the objects the frame's labels name, as COCO AP against those labels counts them)."""
        image_id = self._image(frame)
        masks = result.full_masks()
        for slot, name in enumerate(masks):
            if name == SHELF or not masks[name].any():
                continue
            if labelled_only and name not in (frame.masks or {}):
                continue
            annotation = mask_annotation(masks[name], image_id, self._category(name))
            annotation["score"] = segment_score(result, slot)
            self.segments.append(annotation)

    def ground_truth(self) -> dict:
        """The COCO ground-truth file's contents (images, categories, annotations)."""
        return {
            "info": {"description": "written by jaxseg"},
            "images": [self.images[image_id] for image_id in sorted(self.images)],
            "categories": [
                {"id": self.category_ids[name], "name": name, "supercategory": "object"}
                for name in self.categories
            ],
            "annotations": self.truth,
        }

    def results(self) -> list[dict]:
        """The COCO results file's contents: one entry per segment."""
        return self.segments

    def scores(self) -> CocoScores:
        """COCO mask AP, AP50 and AP75 of the segments against the ground truth (0 where there
        are no segments; -1 where there is no ground truth, as COCOeval reports it)."""
        counts = (len(self.truth), len(self.segments))
        if not self.truth:
            return CocoScores(-1.0, -1.0, -1.0, *counts)
        if not self.segments:
            return CocoScores(0.0, 0.0, 0.0, *counts)
        with contextlib.redirect_stdout(io.StringIO()):  # pycocotools prints its progress
            truth = coco_from_dict(self.ground_truth())
            found = truth.loadRes(copy.deepcopy(self.segments))
            evaluation = COCOeval(truth, found, iouType="segm")
            evaluation.evaluate()
            evaluation.accumulate()
            evaluation.summarize()
        ap, ap50, ap75 = (float(value) for value in evaluation.stats[:3])
        return CocoScores(ap, ap50, ap75, *counts)


def coco_from_dict(data: dict) -> COCO:
    """A pycocotools ``COCO`` of a ground-truth file's contents (without reading a file)."""
    with contextlib.redirect_stdout(io.StringIO()):
        coco = COCO()
        coco.dataset = copy.deepcopy(data)
        coco.createIndex()
    return coco
