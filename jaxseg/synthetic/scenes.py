"""Varied synthetic scenes for learning parameters that transfer: each scene is one bin of its
own size and height, holding the same 2-5 catalogue objects in every frame (rearranged per
frame), seen from its own camera distance, under a light of its own strength, direction and
colour (with or without shadows, highlights and depth washout), as a real scene is one bin and
one light seen in a few views.

>>> frames = list(generate_scene(2, seed=3, shape=(120, 160)))
>>> frames[0].name, len(frames[0].candidates) == len(frames[1].candidates)
('scene-3-0000', True)
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np

from ..frame import Frame
from ..geometry import BinBox
from .benchmark import IMAGE_SHAPE, _arrange, jitter_lighting
from .catalogue import CATALOGUE
from .render import labelled_frame, render
from .scene import Lighting, intrinsics_for, look_at

OBJECTS_PER_SCENE = (2, 5)


class SceneStyle(NamedTuple):
    """What a scene keeps over its frames: bin, objects, camera distance, light."""

    box: BinBox
    objects: tuple
    distance: tuple[float, float]
    lighting: Lighting


def random_lighting(rng: np.random.Generator) -> Lighting:
    """A light between a dim soft one and a strong lamp: direction, ambient 0.05-0.6, key
    0.4-1.6, gain 0.8-1.5, colour cast 0.75-1.1 per channel, highlights 0-1, noise 3-7, shadows
    and depth washout each in half of the scenes."""
    direction = np.array([rng.uniform(-0.8, -0.3), rng.uniform(-0.4, 0.4), rng.uniform(0.5, 1.0)])
    shadows = bool(rng.random() < 0.5)
    return Lighting(
        direction=tuple(float(v) for v in direction / np.linalg.norm(direction)),
        ambient=float(rng.uniform(0.05, 0.6)),
        key=float(rng.uniform(0.4, 1.6)),
        specular=float(rng.uniform(0.0, 1.0)),
        gain=float(rng.uniform(0.8, 1.5)),
        tint=tuple(float(t) for t in rng.uniform(0.75, 1.1, 3)),
        noise=float(rng.uniform(3.0, 7.0)),
        shadows=shadows,
        washout=float(rng.uniform(0.0, 0.8)) if rng.random() < 0.5 else 0.0,
    )


def random_style(rng: np.random.Generator) -> SceneStyle:
    """A scene's bin (0.22-0.36 m wide, 0.18-0.30 m high, 0.38-0.46 m deep), objects, camera
    distance band (from 0.25-0.45 m, 0.08 m wide) and light."""
    width = rng.uniform(0.22, 0.36)
    box = BinBox(
        depth=rng.uniform(0.38, 0.46),
        right=-width / 2,
        left=width / 2,
        floor=0.0,
        ceiling=rng.uniform(0.18, 0.30),
    )
    count = int(rng.integers(OBJECTS_PER_SCENE[0], OBJECTS_PER_SCENE[1] + 1))
    objects = tuple(CATALOGUE[i] for i in rng.choice(len(CATALOGUE), count, replace=False))
    near = rng.uniform(0.25, 0.45)
    return SceneStyle(box, objects, (near, near + 0.08), random_lighting(rng))


def scene_view(rng: np.random.Generator, box: BinBox, distance: tuple[float, float]) -> np.ndarray:
    """bin_from_camera of a camera ``distance`` in front of the opening, aimed into the bin."""
    eye = np.array([-rng.uniform(*distance), rng.uniform(-0.05, 0.05), rng.uniform(0.08, 0.18)])
    eye[2] = min(eye[2], box.ceiling * 0.8)
    target = np.array([0.6 * box.depth, rng.uniform(-0.03, 0.03), 0.35 * box.ceiling])
    return look_at(eye, target)


def generate_scene(
    n_frames: int, *, seed: int = 0, shape: tuple[int, int] = IMAGE_SHAPE
) -> Iterator[Frame]:
    """``n_frames`` frames of the scene of ``seed`` (the same for the same seed and shape),
    named ``scene-<seed>-<index>``; a frame's candidates are the objects that found a place."""
    style = random_style(np.random.default_rng([seed, 7]))
    intrinsics = intrinsics_for(shape)
    for index in range(n_frames):
        rng = np.random.default_rng([seed, 7, index])
        light = jitter_lighting(style.lighting, rng)

        def view(rng, box):
            return scene_view(rng, box, style.distance)

        placements, bin_from_camera = _arrange(style.objects, style.box, rng, shape, view)
        view = render(
            placements, bin_from_camera, intrinsics, rng, shape=shape, box=style.box, lighting=light
        )
        name = f"scene-{seed}-{index:04d}"
        yield labelled_frame(name, view, placements, bin_from_camera, intrinsics, style.box)
