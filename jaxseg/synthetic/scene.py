"""Synthetic scenes: catalogue objects, light, placements on a bin's floor, views, frames.

Objects are boxes, standing cylinders or ellipsoids (optionally bumpy and squashed per
instance, for soft objects), of one or several pieces, opaque or see-through, matte or shiny.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..geometry import BinBox

IMAGE_SHAPE = (240, 320)
BOX = BinBox(depth=0.42, right=-0.15, left=0.15, floor=0.0, ceiling=0.25)
LIGHT = np.array([-0.5, 0.3, 1.0]) / np.linalg.norm([-0.5, 0.3, 1.0])
WORLD_FROM_BIN = np.array([[1, 0, 0, 1.2], [0, 1, 0, 0.1], [0, 0, 1, 0.9], [0, 0, 0, 1.0]])


class SyntheticObject(NamedTuple):
    """A catalogue entry.

    Attributes:
      name, shape: the object's name; "box", "cylinder" (standing) or "ellipsoid".
      size: (length, width, height) in metres; the diameter twice for cylinders.
      color, second_color: RGB; ``pattern`` ("plain", "stripes", "checker", "band" (a label
        across the middle) or "text" (blocks of print)) is drawn in ``second_color``.
      no_depth: shiny or transparent surfaces: the depth sensor sees nothing there.
      shine: strength of specular highlights, 0 (matte) .. 1 (glossy plastic, metal).
      opacity: below 1 the colour of what lies behind shows through.
      parts: (dx, dy) in metres of each separate piece (all of ``shape`` and ``size``) in the
        object's frame: several entries make one object of loosely coupled parts.
      deform: soft objects: each instance's size varies by up to this fraction per axis, and
        ellipsoids get bumps of this relative height.
    """

    name: str
    shape: str
    size: tuple[float, float, float]
    color: tuple[int, int, int]
    second_color: tuple[int, int, int] = (0, 0, 0)
    pattern: str = "plain"
    no_depth: bool = False
    shine: float = 0.0
    opacity: float = 1.0
    parts: tuple[tuple[float, float], ...] = ((0.0, 0.0),)
    deform: float = 0.0


class Lighting(NamedTuple):
    """How a view is lit. Pixel value = gain * tint * (albedo * (ambient + key * lit * cos) +
    255 * specular * shine * lit * cos_h^30) + noise, clipped to 0..255, where ``lit`` is 0 in
    the shadow of the shelf or of an object (``shadows``) and 1 elsewhere. ``washout`` is the
    chance that a surface facing the light squarely loses its depth (a strong lamp drowns the
    sensor's own infrared light; it scales with lit * cos). The defaults are the demo's soft
    light."""

    direction: tuple[float, float, float] = tuple(LIGHT)  # towards the light, bin frame
    ambient: float = 0.5
    key: float = 0.6
    specular: float = 0.0
    gain: float = 1.0
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    noise: float = 4.0  # standard deviation of the sensor noise, grey levels
    shadows: bool = False
    washout: float = 0.0


class Placement(NamedTuple):
    """An object instance in a bin: floor position and yaw; ``scale`` and ``variant`` (the
    seed of its bumps) give a soft object's shape in this instance."""

    obj: SyntheticObject
    x: float
    y: float
    yaw: float
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    variant: int = 0


class Part(NamedTuple):
    """One piece of a placed object: centre (bin frame), rotation, half extents (m), bumps."""

    centre: np.ndarray
    rotation: np.ndarray
    half: np.ndarray
    bumps: tuple[float, np.ndarray, np.ndarray] | None  # amplitude, (K, 3) waves, (K,) phases


def intrinsics_for(shape: tuple[int, int] = IMAGE_SHAPE) -> np.ndarray:
    height, width = shape
    focal = 0.95 * width
    return np.array([[focal, 0, width / 2 - 0.5], [0, focal, height / 2 - 0.5], [0, 0, 1]])


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """bin_from_camera for an OpenCV camera at ``eye`` looking at ``target`` (z up)."""
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([right, down, forward], axis=1)
    pose[:3, 3] = eye
    return pose


def _footprint(obj: SyntheticObject, scale: Sequence[float] = (1.0, 1.0, 1.0)) -> float:
    reach = max(float(np.hypot(dx, dy)) for dx, dy in obj.parts)
    return reach + 0.5 * float(np.hypot(obj.size[0] * scale[0], obj.size[1] * scale[1]))


def _interval(low: float, high: float) -> tuple[float, float]:
    """``(low, high)``, or its midpoint twice when empty (an object wider than the bin)."""
    return (low, high) if low <= high else ((low + high) / 2,) * 2


def instance_shape(
    obj: SyntheticObject, rng: np.random.Generator
) -> tuple[tuple[float, float, float], int]:
    """``(scale, variant)`` of a new instance: random for soft objects, (1, 1, 1) and 0 else."""
    if obj.deform <= 0:
        return (1.0, 1.0, 1.0), 0
    scale = tuple(float(s) for s in 1 + obj.deform * rng.uniform(-1, 1, 3))
    return scale, int(rng.integers(2**31))


def place_objects(
    objects: Sequence[SyntheticObject], rng: np.random.Generator, box: BinBox = BOX
) -> list[Placement]:
    """Random floor positions whose footprint circles do not overlap (at most 200 tries per
    object, then skip it)."""
    placed: list[Placement] = []
    for obj in objects:
        scale, variant = instance_shape(obj, rng)
        radius = _footprint(obj, scale)
        for _ in range(200):
            x = rng.uniform(*_interval(0.04 + radius, box.depth - 0.02 - radius))
            y = rng.uniform(*_interval(box.right + 0.01 + radius, box.left - 0.01 - radius))
            distances = [np.hypot(x - p.x, y - p.y) - _footprint(p.obj, p.scale) for p in placed]
            if all(distance > radius for distance in distances):
                placed.append(Placement(obj, x, y, rng.uniform(-0.6, 0.6), scale, variant))
                break
    return placed


def _rotation(yaw: float) -> np.ndarray:
    cosine, sine = np.cos(yaw), np.sin(yaw)
    return np.array([[cosine, -sine, 0], [sine, cosine, 0], [0, 0, 1]])


def object_parts(placement: Placement) -> list[Part]:
    """The pieces of a placed object, each resting on the floor."""
    obj = placement.obj
    rotation = _rotation(placement.yaw)
    half = np.array(obj.size) * np.array(placement.scale) / 2
    parts = []
    for number, (dx, dy) in enumerate(obj.parts):
        centre = np.array([placement.x, placement.y, half[2]]) + rotation @ [dx, dy, 0.0]
        bumps = None
        if obj.shape == "ellipsoid" and obj.deform > 0:
            waves = np.random.default_rng([placement.variant, number])
            directions = waves.normal(size=(4, 3))
            directions *= (waves.uniform(3, 6, 4) / np.linalg.norm(directions, axis=1))[:, None]
            bumps = (obj.deform, directions, waves.uniform(0, 2 * np.pi, 4))
        parts.append(Part(centre, rotation, half, bumps))
    return parts


def covers(placement: Placement, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Whether the object stands on floor points ``(x, y)`` (bin frame, any equal shapes).

    >>> obj = SyntheticObject("card", "box", (0.10, 0.04, 0.01), (255, 255, 255))
    >>> covers(Placement(obj, 0.2, 0.0, 0.0), np.array([0.24, 0.26]), np.array([0.0, 0.0]))
    array([ True, False])
    """
    inside = np.zeros(np.shape(x), bool)
    for part in object_parts(placement):
        dx, dy = x - part.centre[0], y - part.centre[1]
        rotation = part.rotation
        along = (dx * rotation[0, 0] + dy * rotation[1, 0]) / part.half[0]
        across = (dx * rotation[0, 1] + dy * rotation[1, 1]) / part.half[1]
        if placement.obj.shape == "box":
            inside |= (np.abs(along) <= 1) & (np.abs(across) <= 1)
        else:
            reach = 1.0 if part.bumps is None else 1 + part.bumps[0]
            inside |= along**2 + across**2 <= reach**2
    return inside


def random_view(rng: np.random.Generator, box: BinBox = BOX) -> np.ndarray:
    """bin_from_camera of a camera 0.30-0.40 m in front of the opening, aimed into the bin."""
    eye = np.array([-rng.uniform(0.30, 0.40), rng.uniform(-0.05, 0.05), rng.uniform(0.10, 0.17)])
    target = np.array([0.6 * box.depth, rng.uniform(-0.03, 0.03), 0.35 * box.ceiling])
    return look_at(eye, target)


def choose_objects(
    index: int, catalogue: Sequence[SyntheticObject], count: int, rng: np.random.Generator
) -> list[SyntheticObject]:
    """``count`` distinct catalogue objects: object ``index mod len(catalogue)`` and others at
    random."""
    first = index % len(catalogue)
    others = rng.permutation([i for i in range(len(catalogue)) if i != first])
    return [catalogue[i] for i in (first, *others[: count - 1])]
