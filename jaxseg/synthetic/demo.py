"""The demo's data: random bins of the demo catalogue, rendered and labelled."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..frame import Frame
from .catalogue import DEMO_CATALOGUE
from .render import labelled_frame, render
from .scene import (
    BOX,
    IMAGE_SHAPE,
    SyntheticObject,
    choose_objects,
    intrinsics_for,
    place_objects,
    random_view,
)


def generate_frames(
    n_frames: int,
    *,
    seed: int = 0,
    catalogue: Sequence[SyntheticObject] = DEMO_CATALOGUE,
    objects_per_bin: tuple[int, int] = (1, 4),
    shape: tuple[int, int] = IMAGE_SHAPE,
) -> list[Frame]:
    """``n_frames`` labelled frames, each a new random bin of 1-4 catalogue objects; frame i
    always holds catalogue object i mod len(catalogue), so any len(catalogue) consecutive frames
    show every object.

    >>> frames = generate_frames(2, seed=1)
    >>> len(frames), frames[0].color.shape, frames[0].has_geometry
    (2, (240, 320, 3), True)
    """
    rng = np.random.default_rng(seed)
    intrinsics = intrinsics_for(shape)
    frames = []
    for index in range(n_frames):
        count = int(rng.integers(objects_per_bin[0], objects_per_bin[1] + 1))
        placements = place_objects(choose_objects(index, catalogue, count, rng), rng)
        bin_from_camera = random_view(rng)
        view = render(placements, bin_from_camera, intrinsics, rng, shape=shape)
        name = f"synthetic-{seed}-{index:04d}"
        frames.append(labelled_frame(name, view, placements, bin_from_camera, intrinsics, BOX))
    return frames
