"""A synthetic warehouse benchmark: the 25 APC 2015 products, 1-4 per bin, three splits
(lab-train, lab-test, venue-test) under two lighting regimes, deterministic seeds.

Every bin is new (size, objects, arrangement, view, light); lab-test and venue-test hold the same
objects in frame i, so the two test splits differ in light, not in what they hold.

>>> frame = next(generate_split("venue-test", 1, seed=0, shape=(120, 160)))
>>> frame.name, frame.color.shape, frame.candidates[0]
('venue-test-0000', (120, 160, 3), 'oreo_mega_stuf')
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from ..checks import bounded_int
from ..constants import DEFAULT_FRAMES, MAX_SPLIT_FRAMES, SPLITS
from ..errors import JaxsegError
from ..frame import Frame
from ..geometry import BinBox
from .catalogue import CATALOGUE, LIGHTING
from .render import labelled_frame, render
from .scene import (
    Lighting,
    Placement,
    SyntheticObject,
    choose_objects,
    covers,
    instance_shape,
    intrinsics_for,
    random_view,
)

ORDERS = ("train", "test")
IMAGE_SHAPE = (480, 640)
OBJECTS_PER_BIN = (1, 4)
PLACE_TRIES = 200
MIN_VISIBLE = 0.002  # fraction of the image each object keeps in view
ARRANGE_TRIES = 6
NOTE = (
    "synthetic benchmark (jaxseg.benchmark): train on lab-train, test on lab-test and "
    "venue-test (other lighting); what it models and what not: see its documentation"
)


def random_bin(rng: np.random.Generator) -> BinBox:
    """A bin of the sizes found on the APC shelf (metres)."""
    width = rng.uniform(0.25, 0.30)
    return BinBox(
        depth=rng.uniform(0.40, 0.44),
        right=-width / 2,
        left=width / 2,
        floor=0.0,
        ceiling=rng.uniform(0.22, 0.27),
    )


def jitter_lighting(base: Lighting, rng: np.random.Generator) -> Lighting:
    """This frame's light: exposure +-12 %, direction moved ~6 degrees, colour cast +-4 % per
    channel, sensor noise 0.75-1.25 x."""
    direction = np.asarray(base.direction) + rng.normal(0, 0.06, 3)
    return base._replace(
        direction=tuple(float(v) for v in direction / np.linalg.norm(direction)),
        gain=base.gain * rng.uniform(0.88, 1.12),
        tint=tuple(float(t * rng.uniform(0.96, 1.04)) for t in base.tint),
        noise=base.noise * rng.uniform(0.75, 1.25),
    )


def pack_objects(
    objects: Sequence[SyntheticObject], rng: np.random.Generator, box: BinBox
) -> list[Placement]:
    """Random positions and yaws (a quarter of them turned sideways) where each object stands
    wholly on the floor, 1 cm from the walls, without overlapping another (footprints tested on
    a 1 cm grid). Larger footprints are placed first; an object that finds no place in
    ``PLACE_TRIES`` is left out. Placements keep the order of ``objects``."""
    x, y = np.meshgrid(
        np.arange(-0.2, box.depth + 0.2, 0.01), np.arange(box.right - 0.2, box.left + 0.2, 0.01)
    )
    free = (x > 0.01) & (x < box.depth - 0.01) & (y > box.right + 0.01) & (y < box.left - 0.01)
    placed = {}
    for index in sorted(range(len(objects)), key=lambda i: -_floor_area(objects[i])):
        obj = objects[index]
        scale, variant = instance_shape(obj, rng)
        for _ in range(PLACE_TRIES):
            yaw = rng.uniform(-0.6, 0.6) + (np.pi / 2 if rng.random() < 0.25 else 0.0)
            centre = rng.uniform([0.02, box.right + 0.02], [box.depth - 0.02, box.left - 0.02])
            placement = Placement(obj, float(centre[0]), float(centre[1]), yaw, scale, variant)
            footprint = covers(placement, x, y)
            if not np.any(footprint & ~free):
                placed[index] = placement
                free &= ~footprint
                break
    return [placed[index] for index in sorted(placed)]


def _floor_area(obj: SyntheticObject) -> float:
    """Area of the rectangle around all of an object's pieces."""
    reach = np.max(np.abs(np.array(obj.parts)), axis=0)
    return float((obj.size[0] + 2 * reach[0]) * (obj.size[1] + 2 * reach[1]))


def _arrange(objects, box, rng, shape, view: Callable = random_view):
    """Placements and a camera pose under which every object is placed and keeps
    ``MIN_VISIBLE`` of the image (checked on a quarter-size label render; camera poses drawn by
    ``view(rng, box)``): the first of
    ``ARRANGE_TRIES`` arrangements that does, else the one that places most objects and shows
    its least visible one best."""
    small = (shape[0] // 4, shape[1] // 4)
    intrinsics = intrinsics_for(small)
    best, best_score = None, None
    for _ in range(ARRANGE_TRIES):
        placements = pack_objects(objects, rng, box)
        bin_from_camera = view(rng, box)
        labels = render(placements, bin_from_camera, intrinsics, rng, shape=small, box=box).labels
        counts = np.bincount(labels.ravel(), minlength=len(placements) + 1)[1:]
        score = (len(placements), counts.min(initial=labels.size) / labels.size)
        if best_score is None or score > best_score:
            best, best_score = (placements, bin_from_camera), score
        if score >= (len(objects), MIN_VISIBLE):
            break
    return best


def bin_orders(
    orders: str, n_frames: int, *, seed: int = 0, catalogue: Sequence[SyntheticObject] = CATALOGUE
) -> Iterator[list[SyntheticObject]]:
    """The objects meant for each bin: 1-4, the i-th list holding catalogue object i mod its
    length. "test" orders are shared by lab-test and venue-test, "train" ones by lab-train.

    >>> [[obj.name for obj in order] for order in bin_orders("test", 2)][0][0]
    'oreo_mega_stuf'
    """
    rng = np.random.default_rng([seed, 1, ORDERS.index(orders)])
    for index in range(n_frames):
        count = int(rng.integers(OBJECTS_PER_BIN[0], OBJECTS_PER_BIN[1] + 1))
        yield choose_objects(index, catalogue, count, rng)


def generate_split(
    split: str,
    n_frames: int,
    *,
    seed: int = 0,
    shape: tuple[int, int] = IMAGE_SHAPE,
    lighting: str | None = None,
) -> Iterator[Frame]:
    """The first ``n_frames`` frames of a split, rendered one by one as they are taken (the
    same frames for the same seed and shape; each frame has a random stream of its own). A
    frame's candidates are the objects of its order that found a place in its bin (nearly
    always all of them). ``lighting`` ("lab" or "venue") re-renders the split's scenes (bins,
    objects, views) under that regime instead of its own; the frames are then named
    ``<split>-as-<lighting>-<index>``."""
    if split not in SPLITS:
        raise JaxsegError(f"unknown split {split!r}; splits: {', '.join(SPLITS)}")
    own, orders = SPLITS[split]
    regime = own if lighting is None else lighting
    if regime not in LIGHTING:
        raise JaxsegError(f"unknown lighting {regime!r}; lightings: {', '.join(LIGHTING)}")
    prefix = split if regime == own else f"{split}-as-{regime}"
    intrinsics = intrinsics_for(shape)
    for index, objects in enumerate(bin_orders(orders, n_frames, seed=seed)):
        rng = np.random.default_rng([seed, 0, list(SPLITS).index(split), index])
        box = random_bin(rng)
        light = jitter_lighting(LIGHTING[regime], rng)
        placements, bin_from_camera = _arrange(objects, box, rng, shape)
        view = render(
            placements, bin_from_camera, intrinsics, rng, shape=shape, box=box, lighting=light
        )
        name = frame_name(prefix, index)
        yield labelled_frame(name, view, placements, bin_from_camera, intrinsics, box)


def frame_name(prefix: str, index: int) -> str:
    return f"{prefix}-{index:04d}"


def check_split_sizes(frames_per_split: Mapping[str, int]) -> None:
    """Raise JaxsegError unless the splits are known and lab-train shows every object."""
    unknown = set(frames_per_split) - set(SPLITS)
    if unknown:
        raise JaxsegError(f"unknown split {sorted(unknown)[0]!r}; splits: {', '.join(SPLITS)}")
    for split, count in frames_per_split.items():
        bounded_int(count, f"frames of {split}", 0, MAX_SPLIT_FRAMES)
    if frames_per_split.get("lab-train", 0) < len(CATALOGUE):
        raise JaxsegError(
            f"lab-train needs at least {len(CATALOGUE)} frames, one per catalogue object"
        )


def generate_benchmark(
    *,
    seed: int = 0,
    frames_per_split: Mapping[str, int] = DEFAULT_FRAMES,
    shape: tuple[int, int] = IMAGE_SHAPE,
) -> dict[str, Iterator[Frame]]:
    """Every split, split name -> its frames (rendered lazily, as they are taken)."""
    check_split_sizes(frames_per_split)
    return {
        split: generate_split(split, count, seed=seed, shape=shape)
        for split, count in frames_per_split.items()
    }


def parse_split_sizes(text: str) -> dict[str, int]:
    """Frames per split from "N" (every split) or "TRAIN,TEST,VENUE".

    >>> parse_split_sizes("60,30,30")
    {'lab-train': 60, 'lab-test': 30, 'venue-test': 30}
    """
    parts = text.split(",")
    parts = parts * len(SPLITS) if len(parts) == 1 else parts
    if len(parts) != len(SPLITS):
        raise JaxsegError(
            f"bad frames per split {text[:40]!r}: give N or three positive counts for "
            f"{','.join(SPLITS)}, e.g. 100,50,50"
        )
    counts = [
        bounded_int(part, f"frames of {split}", 1, MAX_SPLIT_FRAMES)
        for split, part in zip(SPLITS, parts)
    ]
    return dict(zip(SPLITS, counts))


def parse_image_size(text: str) -> tuple[int, int]:
    """(height, width) from "WIDTHxHEIGHT".

    >>> parse_image_size("640x480")
    (480, 640)
    """
    try:
        width, height = (int(part) for part in text.lower().split("x"))
    except ValueError:
        width = height = 0
    if not (80 <= width <= 4096 and 60 <= height <= 4096):
        raise JaxsegError(
            f"bad image size {text!r}: give WIDTHxHEIGHT, width 80-4096 and height 60-4096, "
            "e.g. 640x480"
        )
    return height, width


def generic_writer() -> Callable:
    """``jaxseg.io.generic.write_generic_dataset``, or JaxsegError where this jaxseg lacks it."""
    try:
        from ..io.generic import write_generic_dataset
    except ImportError:
        raise JaxsegError(
            "writing the benchmark needs the generic format writer jaxseg.io.generic, "
            "which this jaxseg does not have yet"
        ) from None
    return write_generic_dataset


def write_benchmark(
    folder: str | Path,
    *,
    seed: int = 0,
    frames_per_split: Mapping[str, int] = DEFAULT_FRAMES,
    shape: tuple[int, int] = IMAGE_SHAPE,
    overwrite: bool = False,
    progress: Callable[[int], None] | None = None,
) -> Path:
    """Render every split and write it, frame by frame, as one generic-format data set whose
    splits are named as here; returns the folder."""
    splits = generate_benchmark(seed=seed, frames_per_split=frames_per_split, shape=shape)
    names = {
        split: [frame_name(split, index) for index in range(count)]
        for split, count in frames_per_split.items()
    }
    return generic_writer()(
        itertools.chain.from_iterable(splits.values()),
        folder,
        name=f"jaxseg-benchmark-seed{seed}",
        splits=names,
        notes=[NOTE],
        overwrite=overwrite,
        progress=progress,
    )
