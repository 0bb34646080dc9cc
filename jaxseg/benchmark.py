"""A synthetic warehouse benchmark in the spirit of the paper's: 25 APC 2015 products, 1-4 per bin,
two lighting regimes, three splits (lab-train, lab-test, venue-test), deterministic seeds.

It is rendered by ``jaxseg.synthetic`` and is built to have the properties that made the Amazon
Picking Challenge hard for the paper's method:

- similar colour histograms: red-and-white boxes (cheezit_big_original, genuine_joe_plastic_stir
  _sticks, champion_copper_plus_spark_plug), a group of yellow objects (crayola_64_ct, highland
  _6539_self_stick_notes, munchkin_white_hot_duck_bath_toy, kong_duck_dog_toy, stanley_66_052),
  two greens (kong_sitting_frog_dog_toy, feline_greenies_dental_treats);
- white flat objects that look like the bright shelf floor (mead_index_cards, mark_twain
  _huckleberry_finn, laugh_out_loud_joke_book), and whites that are not flat (genuine_joe_plastic
  _stir_sticks, elmers_washable_no_run_school_glue, mommys_helper_outlet_plugs);
- soft objects whose size and outline change from bin to bin (bumpy, squashed ellipsoids: the
  plush toys, the treats bag, the plush eggs);
- transparent and shiny objects without depth (the bottle of dr_browns_bottle_brush, the clear
  packs of safety glasses and outlet plugs, the wire-mesh pencil cup, the foil treats bag) and
  shiny ones with depth (blister cards, the glue bottle, the rubber duck);
- loosely coupled parts: one object, several separate pieces (three tennis balls, three plush
  eggs, two cups, four pencils, two pads of notes);
- dark objects that lose depth (pencils, pencil cup, eraser).

Every bin is new: its width, height and depth vary (0.25-0.30 x 0.22-0.27 x 0.40-0.44 m, as the
bins of the APC shelf), as do the objects' positions and yaws (packed side by side without
overlapping, so objects stand partly in front of each other), soft objects' shapes, the camera
pose, the light (exposure +-12 %, direction, colour cast) and the sensor noise. Each object keeps
at least ``MIN_VISIBLE`` of the image in view when one of ``ARRANGE_TRIES`` arrangements allows
it. The objects meant for each bin (its order) come from ``bin_orders``: frame i's order holds
catalogue object i mod 25, so any 25 consecutive frames show every object. lab-train has orders
of its own; lab-test and venue-test share theirs (the same objects in frame i of both, so the
two test splits differ in light, not in what they hold), but every split renders its own bins,
arrangements and views from its own seed, so no two splits share a scene.

Two lighting regimes:

- "lab": soft light from the front left, weak highlights, no cast shadows.
- "venue": a bright light from above the shelf's front: highlights and light surfaces saturate
  (hues shift where one channel clips), the shelf's ceiling and the objects cast hard shadows
  that are black, and the light is warm (the camera keeps the lab's white balance: blue x 0.7,
  green x 0.88). The lamp also drowns the depth sensor's own infrared light on surfaces it hits
  squarely (``Lighting.washout``: up to 80 % of such pixels lose their depth); depth in the
  shadows is as in the lab.

What it does not model, honestly: real product artwork (objects are one or two colours with
stripes, checks, a label band or blocks of "print"), real shapes (everything is a box, standing
cylinder or ellipsoid, or several of them; nothing leans, lies on top of another object or hangs
over the lip), refraction (see-through objects blend colours, they do not bend the view),
inter-reflections and the mirror images in the shiny floor, soft shadows and light falling off
with distance, depth-sensor artefacts beyond random and surface-dependent dropout (no flying
pixels, no registration error, no multipath, no quantisation), motion blur, defocus, JPEG
artefacts, imperfect bin poses (the bin box is exact, where a robot would refine an estimate by
ICP). The washout is a plausible mechanism, not a measured one. Its scores are not the paper's:
the point is a reproducible lab -> venue gap that later work can try to close.

>>> frame = next(generate_split("venue-test", 1, seed=0, shape=(120, 160)))
>>> frame.name, frame.color.shape, frame.candidates[0]
('venue-test-0000', (120, 160, 3), 'oreo_mega_stuf')
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator, Mapping, Sequence
from pathlib import Path

import numpy as np

from .constants import DEFAULT_FRAMES, SPLITS
from .errors import JaxsegError
from .frame import Frame
from .geometry import BinBox
from .synthetic import (
    Lighting,
    Placement,
    SyntheticObject,
    choose_objects,
    covers,
    instance_shape,
    intrinsics_for,
    labelled_frame,
    random_view,
    render,
)

Object = SyntheticObject
RED, WHITE, YELLOW, BLACK = (195, 30, 28), (240, 238, 232), (238, 198, 30), (30, 30, 32)

CATALOGUE = (
    Object("oreo_mega_stuf", "box", (0.07, 0.20, 0.09), (25, 60, 160), WHITE, "text", shine=0.3),
    Object("cheezit_big_original", "box", (0.06, 0.15, 0.20), RED, (245, 232, 210), "band"),
    Object("genuine_joe_plastic_stir_sticks", "box", (0.09, 0.13, 0.10), WHITE, RED, "band"),
    Object(
        "champion_copper_plus_spark_plug",
        "box",
        (0.025, 0.09, 0.15),
        (205, 40, 35),
        WHITE,
        "text",
        shine=0.8,
    ),
    Object("crayola_64_ct", "box", (0.05, 0.14, 0.12), YELLOW, (40, 140, 60), "stripes"),
    Object(
        "highland_6539_self_stick_notes",
        "box",
        (0.076, 0.076, 0.025),
        (245, 225, 70),
        parts=((0.0, -0.05), (0.0, 0.05)),
    ),
    Object(
        "munchkin_white_hot_duck_bath_toy",
        "ellipsoid",
        (0.09, 0.07, 0.07),
        (242, 205, 40),
        shine=0.7,
    ),
    Object("kong_duck_dog_toy", "ellipsoid", (0.12, 0.08, 0.08), (228, 188, 45), deform=0.2),
    Object("kong_sitting_frog_dog_toy", "ellipsoid", (0.10, 0.09, 0.10), (80, 165, 50), deform=0.2),
    Object(
        "feline_greenies_dental_treats",
        "ellipsoid",
        (0.05, 0.15, 0.19),
        (40, 120, 60),
        (240, 210, 60),
        "text",
        no_depth=True,
        shine=0.6,
        deform=0.12,
    ),
    Object(
        "kong_air_dog_squeakair_tennis_ball",
        "ellipsoid",
        (0.063, 0.063, 0.063),
        (195, 215, 55),
        parts=((0.0, -0.075), (0.0, 0.0), (0.0, 0.075)),
    ),
    Object(
        "kyjen_squeakin_eggs_plush_puppies",
        "ellipsoid",
        (0.06, 0.05, 0.05),
        (120, 170, 220),
        WHITE,
        "checker",
        parts=((-0.04, -0.055), (0.03, 0.0), (-0.03, 0.06)),
        deform=0.15,
    ),
    Object(
        "first_years_take_and_toss_straw_cup",
        "cylinder",
        (0.075, 0.075, 0.10),
        (50, 170, 210),
        WHITE,
        "stripes",
        shine=0.6,
        parts=((0.0, -0.045), (0.0, 0.045)),
    ),
    Object(
        "paper_mate_12_count_mirado_black_warrior",
        "box",
        (0.19, 0.012, 0.012),
        BLACK,
        (200, 165, 60),
        "text",
        parts=((0, -0.03), (0, -0.01), (0, 0.01), (0, 0.03)),
    ),
    Object(
        "rolodex_jumbo_pencil_cup",
        "cylinder",
        (0.09, 0.09, 0.14),
        (28, 28, 30),
        no_depth=True,
        shine=0.3,
        opacity=0.8,
    ),
    Object("expo_dry_erase_board_eraser", "box", (0.13, 0.05, 0.035), BLACK, (30, 80, 170), "band"),
    Object(
        "stanley_66_052",
        "box",
        (0.025, 0.10, 0.20),
        YELLOW,
        BLACK,
        "band",
        shine=0.8,
    ),
    Object("mead_index_cards", "box", (0.13, 0.08, 0.02), (244, 244, 240)),
    Object(
        "mark_twain_huckleberry_finn",
        "box",
        (0.11, 0.18, 0.025),
        (235, 228, 205),
        (60, 60, 80),
        "text",
    ),
    Object(
        "laugh_out_loud_joke_book", "box", (0.13, 0.19, 0.012), WHITE, (230, 120, 30), "checker"
    ),
    Object(
        "elmers_washable_no_run_school_glue",
        "cylinder",
        (0.05, 0.05, 0.15),
        WHITE,
        (235, 120, 20),
        "band",
        shine=0.8,
    ),
    Object(
        "safety_works_safety_glasses",
        "box",
        (0.05, 0.17, 0.10),
        (200, 215, 230),
        BLACK,
        "band",
        no_depth=True,
        shine=1.0,
        opacity=0.3,
    ),
    Object(
        "mommys_helper_outlet_plugs",
        "box",
        (0.025, 0.10, 0.15),
        (235, 235, 240),
        (40, 90, 180),
        "text",
        no_depth=True,
        shine=1.0,
        opacity=0.5,
    ),
    Object(
        "dr_browns_bottle_brush",
        "cylinder",
        (0.06, 0.06, 0.20),
        (150, 190, 230),
        WHITE,
        "band",
        no_depth=True,
        shine=1.0,
        opacity=0.4,
    ),
    Object(
        "sharpie_accent_tank_style_highlighters",
        "box",
        (0.02, 0.12, 0.17),
        (230, 80, 160),
        (245, 230, 50),
        "stripes",
        shine=0.9,
    ),
)

LIGHTING = {
    "lab": Lighting(direction=(-0.45, 0.3, 0.84), ambient=0.5, key=0.55, specular=0.25, noise=4.0),
    "venue": Lighting(
        direction=(-0.7, 0.15, 0.7),
        ambient=0.06,
        key=1.5,
        specular=1.0,
        gain=1.4,
        tint=(1.0, 0.88, 0.7),
        noise=6.0,
        shadows=True,
        washout=0.8,
    ),
}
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


def _arrange(objects, box, rng, shape):
    """Placements and a camera pose under which every object is placed and keeps
    ``MIN_VISIBLE`` of the image (checked on a quarter-size label render): the first of
    ``ARRANGE_TRIES`` arrangements that does, else the one that places most objects and shows
    its least visible one best."""
    small = (shape[0] // 4, shape[1] // 4)
    intrinsics = intrinsics_for(small)
    best, best_score = None, None
    for _ in range(ARRANGE_TRIES):
        placements = pack_objects(objects, rng, box)
        bin_from_camera = random_view(rng, box)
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
    try:
        counts = [int(part) for part in text.split(",")]
    except ValueError:
        counts = []
    counts = counts * len(SPLITS) if len(counts) == 1 else counts
    if len(counts) != len(SPLITS) or min(counts) < 1:
        raise JaxsegError(
            f"bad frames per split {text!r}: give N or three positive counts for "
            f"{','.join(SPLITS)}, e.g. 100,50,50"
        )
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
        from .io.generic import write_generic_dataset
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
