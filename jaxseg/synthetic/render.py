"""A ray caster in NumPy: one view of a box-shaped bin and its objects, with their masks.

A shiny metal floor, cardboard walls and a dark front frame; see-through objects blend over what
lies behind; depth drops out on shiny, transparent and dark surfaces and at random, as on real
sensors. Not modelled: inter-reflections, refraction, registration errors, motion blur.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..frame import Frame
from ..geometry import BinBox, pixel_rays
from .scene import (
    BOX,
    IMAGE_SHAPE,
    WORLD_FROM_BIN,
    Lighting,
    Placement,
    SyntheticObject,
    object_parts,
)

FLOOR_RGB, WALL_RGB, FRAME_RGB = (150, 150, 155), (150, 110, 72), (60, 60, 64)
FLOOR_SHINE, WALL_SHINE, FRAME_SHINE = 0.6, 0.0, 0.3
HIGHLIGHT_EXPONENT = 30


def _plane_hits(origin, rays, axis, level, extents):
    """Ray parameters where rays (N, 3) from ``origin`` ((3,) or (N, 3)) meet the plane
    ``axis == level`` inside ``extents``; inf elsewhere."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (level - origin[..., axis]) / rays[:, axis]
        inside = t > 1e-6
        for other, (low, high) in extents:
            coordinate = origin[..., other] + t * rays[:, other]
            inside &= (coordinate >= low) & (coordinate <= high)
    return np.where(inside, t, np.inf)


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (..., 3) arrays (broadcasting)."""
    return np.einsum("...i,...i->...", a, b)


def _norm(a: np.ndarray) -> np.ndarray:
    return np.sqrt(_dot(a, a))


def _box_hit(origin, rays, part):
    rotation, half = part.rotation, part.half
    local_origin = (origin - part.centre) @ rotation
    local_rays = rays @ rotation
    with np.errstate(divide="ignore", invalid="ignore"):
        t1 = (-half - local_origin) / local_rays
        t2 = (half - local_origin) / local_rays
    near, far = np.minimum(t1, t2), np.maximum(t1, t2)
    t_near, t_far = np.nanmax(near, axis=1), np.nanmin(far, axis=1)
    hit = (t_far >= t_near) & (t_near > 1e-6)
    axis = np.argmax(near, axis=1)
    normal_local = np.zeros_like(rays)
    normal_local[np.arange(len(rays)), axis] = -np.sign(local_rays[np.arange(len(rays)), axis])
    local_points = local_origin + t_near[:, None] * local_rays
    return np.where(hit, t_near, np.inf), normal_local @ rotation.T, local_points + half


def _cylinder_hit(origin, rays, part):
    radius, height = part.half[0], 2 * part.half[2]
    centre = part.centre[:2]
    offset = origin[..., :2] - centre
    a = _dot(rays[:, :2], rays[:, :2])
    b = 2 * _dot(rays[:, :2], offset)
    c = _dot(offset, offset) - radius**2
    disc = b * b - 4 * a * c
    with np.errstate(invalid="ignore", divide="ignore"):
        t_side = (-b - np.sqrt(disc)) / (2 * a)
    z_side = origin[..., 2] + t_side * rays[:, 2]
    side_ok = (disc >= 0) & (t_side > 1e-6) & (z_side >= 0) & (z_side <= height)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_top = (height - origin[..., 2]) / rays[:, 2]
    top_points = origin[..., :2] + t_top[:, None] * rays[:, :2]
    top_ok = (t_top > 1e-6) & (_dot(top_points - centre, top_points - centre) <= radius**2)
    t_side = np.where(side_ok, t_side, np.inf)
    t_top = np.where(top_ok, t_top, np.inf)
    t = np.minimum(t_side, t_top)
    points = origin + np.where(np.isfinite(t), t, 0)[:, None] * rays
    normal = np.zeros_like(rays)
    normal[:, :2] = (points[:, :2] - centre) / radius
    normal[t_top < t_side] = [0, 0, 1]
    angle = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    surface = np.stack([angle * radius, np.zeros_like(angle), points[:, 2]], axis=1)
    return t, normal, surface


def _bump_radius(unit, bumps):
    """Radius (1 + bumps) of a bumpy unit sphere in directions ``unit`` (N, 3), and its
    gradient with respect to the direction."""
    amplitude, waves, phases = bumps
    angles = unit @ waves.T + phases
    radius = 1 + amplitude * np.mean(np.sin(angles), axis=1)
    gradient = amplitude * np.cos(angles) @ waves / len(phases)
    return radius, gradient


def _sphere_trace(origin, rays, start, stop, bumps, steps: int = 64, tolerance: float = 1e-3):
    """First crossing of rays (N, 3) from ``origin`` (N, 3), in the unit coordinates of a bumpy
    sphere, with its surface between ray parameters ``start`` and ``stop``; inf where none is
    found in ``steps`` steps. Each step moves by the distance to the surface divided by the
    bumps' Lipschitz bound, so it never passes a crossing."""
    speed = _norm(rays)
    safety = 1 + bumps[0] * np.max(_norm(bumps[1]))
    along = start.copy()
    hit = np.full(len(rays), np.inf)
    active = np.arange(len(rays))
    for _ in range(steps):
        point = origin[active] + along[active, None] * rays[active]
        length = _norm(point)
        gap = length - _bump_radius(point / length[:, None], bumps)[0]
        done = gap < tolerance
        hit[active[done]] = along[active[done]]
        along[active] += gap / (speed[active] * safety)
        active = active[~done & (along[active] <= stop[active])]
        if active.size == 0:
            break
    return np.where((hit <= stop) & (hit > 1e-6), hit, np.inf)


def _ellipsoid_hit(origin, rays, part):
    """An ellipsoid, or a bumpy one (sphere tracing from its bounding ellipsoid)."""
    rotation, half = part.rotation, part.half
    local_origin = np.broadcast_to(((origin - part.centre) @ rotation) / half, rays.shape)
    local_rays = (rays @ rotation) / half
    outer = 1.0 if part.bumps is None else 1.0 + part.bumps[0]
    a = _dot(local_rays, local_rays)
    b = 2 * _dot(local_origin, local_rays)
    disc = b * b - 4 * a * (_dot(local_origin, local_origin) - outer**2)
    with np.errstate(invalid="ignore"):
        root = np.sqrt(disc)
    t_near, t_far = (-b - root) / (2 * a), (-b + root) / (2 * a)
    t = np.full(len(rays), np.inf)
    candidates = np.flatnonzero((disc >= 0) & (t_far > 1e-6))
    if part.bumps is None:
        near = t_near[candidates]
        t[candidates[near > 1e-6]] = near[near > 1e-6]
    else:
        t[candidates] = _sphere_trace(
            local_origin[candidates],
            local_rays[candidates],
            np.maximum(t_near[candidates], 0.0),
            t_far[candidates],
            part.bumps,
        )
    points = local_origin + np.where(np.isfinite(t), t, 0)[:, None] * local_rays
    length = np.maximum(_norm(points), 1e-9)
    unit = points / length[:, None]
    gradient = unit
    if part.bumps is not None:
        _, tangent = _bump_radius(unit, part.bumps)
        tangent -= _dot(tangent, unit)[:, None] * unit
        gradient = unit - tangent / length[:, None]
    normal = (gradient / half) @ rotation.T
    normal /= np.maximum(_norm(normal), 1e-12)[:, None]
    world_z = part.centre[2] + (points * half) @ rotation.T[:, 2]
    angle = np.arctan2(unit[:, 1], unit[:, 0]) * float(np.mean(half[:2]))
    surface = np.stack([angle, np.zeros_like(angle), world_z], axis=1)
    return t, normal, surface


HITS = {"box": _box_hit, "cylinder": _cylinder_hit, "ellipsoid": _ellipsoid_hit}


def _near_part(origin, rays, part) -> np.ndarray:
    """Indices of the rays that pass through the part's bounding sphere."""
    bound = float(np.linalg.norm(part.half)) * (1.0 if part.bumps is None else 1 + part.bumps[0])
    offset = part.centre - origin
    squared = _dot(rays, rays)
    along = _dot(offset, rays) / squared
    miss = _dot(offset, offset) - along**2 * squared
    return np.flatnonzero((miss <= bound**2) & (along * np.sqrt(squared) > -bound))


def object_hit(origin, rays, placement: Placement):
    """Nearest hit of rays (N, 3) from ``origin`` ((3,) or (N, 3)) with any piece of a placed
    object: ray parameter (inf = miss), unit normal and surface coordinates (for patterns).
    Only rays through a piece's bounding sphere are traced."""
    hit = HITS[placement.obj.shape]
    t = np.full(len(rays), np.inf)
    normal, surface = np.zeros_like(rays), np.zeros_like(rays)
    for part in object_parts(placement):
        near = _near_part(origin, rays, part)
        part_t, part_normal, part_surface = hit(
            origin if origin.ndim == 1 else origin[near], rays[near], part
        )
        closer = part_t < t[near]
        chosen = near[closer]
        t[chosen], normal[chosen], surface[chosen] = (
            part_t[closer],
            part_normal[closer],
            part_surface[closer],
        )
    return t, normal, surface


def _pattern_mask(obj: SyntheticObject, surface: np.ndarray) -> np.ndarray:
    if obj.pattern == "stripes":
        return np.sin(2 * np.pi * surface[:, 2] / 0.03) > 0.3
    if obj.pattern == "checker":
        cells = np.floor(surface[:, 0] / 0.025) + np.floor(surface[:, 2] / 0.025)
        return (cells % 2) == 0
    height = obj.size[2]
    if obj.pattern == "band":
        return np.abs(surface[:, 2] - 0.5 * height) < 0.2 * height
    if obj.pattern == "text":  # rows of letter-sized blocks, half of them inked
        column, row = np.floor(surface[:, 0] / 0.006), np.floor(surface[:, 2] / 0.008)
        ink = np.sin(12.9898 * column + 78.233 * row) * 43758.5453 % 1 < 0.5
        return ink & (row % 2 == 0) & (surface[:, 2] > 0.15 * height)
    return np.zeros(len(surface), bool)


def object_albedo(obj: SyntheticObject, surface: np.ndarray) -> np.ndarray:
    """(N, 3) RGB of an object's surface points from their surface coordinates."""
    return np.where(_pattern_mask(obj, surface)[:, None], obj.second_color, obj.color)


def light_reaching(points, normals, box: BinBox, placements: Sequence[Placement], direction):
    """Fraction (N,) of a directional light that reaches points (N, 3) of the bin frame: 0 where
    the shelf (any face but the open front) or an opaque object is in the way; see-through
    objects pass (1 - opacity) of it. The shelf shades no point outside the bin."""
    direction = np.asarray(direction, np.float64)
    rays = np.broadcast_to(direction, points.shape)
    lit = np.ones(len(points))
    inside = points[:, 0] > 1e-6
    if direction[0] >= 0:
        lit[inside] = 0.0
    else:
        crossing = points - (points[:, 0] / direction[0])[:, None] * direction  # at x = 0
        through = (crossing[:, 1] > box.right) & (crossing[:, 1] < box.left)
        through &= (crossing[:, 2] > box.floor) & (crossing[:, 2] < box.ceiling)
        lit[inside & ~through] = 0.0
    start = points + 1e-3 * normals
    for placement in placements:
        blocked = np.isfinite(object_hit(start, rays, placement)[0])
        lit[blocked] *= 1 - placement.obj.opacity
    return lit


def shade(albedo, normals, rays, shine, lit, lighting: Lighting) -> np.ndarray:
    """(N, 3) linear pixel values (before noise and clipping) of surface points; see Lighting."""
    direction = np.asarray(lighting.direction, np.float64)
    diffuse = lighting.ambient + lighting.key * lit * np.clip(normals @ direction, 0, 1)
    color = albedo * (lighting.gain * diffuse)[:, None]
    if lighting.specular > 0:
        view = -rays / _norm(rays)[:, None]
        halfway = view + direction
        halfway /= np.maximum(_norm(halfway), 1e-12)[:, None]
        facing = np.clip(_dot(normals, halfway), 0, 1)
        highlight = lighting.specular * shine * lit * facing**HIGHLIGHT_EXPONENT
        color = color + (255 * lighting.gain * highlight)[:, None]
    return color * np.asarray(lighting.tint)


class Rendering(NamedTuple):
    color: np.ndarray  # (H, W, 3) uint8 RGB
    depth: np.ndarray  # (H, W) float32 metres, NaN where missing
    labels: np.ndarray  # (H, W) int: 0 bin/shelf, i + 1 for placement i


def _shelf_surfaces(origin, rays, box):
    """Ray parameters (6, N) of the bin's five faces and the shelf's front around the opening,
    and per face: normal, albedo, depth-dropout probability and shine."""
    along, across, vertical = (0.0, box.depth), (box.right, box.left), (box.floor, box.ceiling)
    front = _plane_hits(origin, rays, 0, 0.0, [])
    points = origin + np.where(np.isfinite(front), front, 0)[:, None] * rays
    in_opening = (points[:, 1] > box.right) & (points[:, 1] < box.left)
    in_opening &= (points[:, 2] > box.floor) & (points[:, 2] < box.ceiling)
    t = np.stack(
        [
            _plane_hits(origin, rays, 2, box.floor, [(0, along), (1, across)]),
            _plane_hits(origin, rays, 2, box.ceiling, [(0, along), (1, across)]),
            _plane_hits(origin, rays, 1, box.right, [(0, along), (2, vertical)]),
            _plane_hits(origin, rays, 1, box.left, [(0, along), (2, vertical)]),
            _plane_hits(origin, rays, 0, box.depth, [(1, across), (2, vertical)]),
            np.where(in_opening, np.inf, front),
        ]
    )
    normals = np.array([(0, 0, 1), (0, 0, -1), (0, 1, 0), (0, -1, 0), (-1, 0, 0), (-1, 0, 0)])
    albedo = np.array([FLOOR_RGB, WALL_RGB, WALL_RGB, WALL_RGB, WALL_RGB, FRAME_RGB])
    dropout = np.array([0.85, 0.1, 0.1, 0.1, 0.1, 0.3])
    shine = np.array([FLOOR_SHINE, *[WALL_SHINE] * 4, FRAME_SHINE])
    return t, normals, albedo, dropout, shine


def render(
    placements: Sequence[Placement],
    bin_from_camera: np.ndarray,
    intrinsics: np.ndarray,
    rng: np.random.Generator,
    *,
    shape: tuple[int, int] = IMAGE_SHAPE,
    box: BinBox = BOX,
    lighting: Lighting = Lighting(),
) -> Rendering:
    """Ray-cast one view of the bin (all geometry in the bin frame). See-through objects are
    blended over what lies behind them (farthest first) and carry the label where they are in
    front. Depth depends on ``lighting`` through its washout only: dark surfaces lose it as they
    look under the default light (an active sensor brings its own)."""
    rays = pixel_rays(intrinsics, shape).reshape(-1, 3) @ bin_from_camera[:3, :3].T
    origin = bin_from_camera[:3, 3]
    n = len(rays)
    surfaces, normals, albedos, dropouts, shines = _shelf_surfaces(origin, rays, box)
    face = np.argmin(surfaces, axis=0)
    best_t = surfaces[face, np.arange(n)]
    normal, albedo = normals[face].astype(np.float64), albedos[face].astype(np.float64)
    dropout, shine = dropouts[face], shines[face]
    labels = np.zeros(n, np.int32)
    clear = []
    for index, placement in enumerate(placements):
        if placement.obj.opacity < 1:
            clear.append(index)
            continue
        t, object_normal, surface = object_hit(origin, rays, placement)
        closer = t < best_t
        best_t[closer], labels[closer] = t[closer], index + 1
        normal[closer] = object_normal[closer]
        albedo[closer] = object_albedo(placement.obj, surface[closer])
        dropout[closer] = 1.0 if placement.obj.no_depth else 0.03
        shine[closer] = placement.obj.shine

    def lit_at(t, normals, where):
        """Light reaching the surfaces hit at ``t[where]`` (0 where they face away from it)."""
        if not lighting.shadows:
            return 1.0
        facing = normals @ np.asarray(lighting.direction) > 0
        chosen = np.flatnonzero(where)[facing]
        points = origin + np.where(np.isfinite(t[chosen]), t[chosen], 0)[:, None] * rays[chosen]
        lit = np.zeros(len(normals))
        lit[facing] = light_reaching(points, normals[facing], box, placements, lighting.direction)
        return lit

    lit = lit_at(best_t, normal, np.ones(n, bool))
    color = shade(albedo, normal, rays, shine, lit, lighting)
    direct = lit * np.clip(normal @ np.asarray(lighting.direction), 0, 1)
    dropout = dropout + (1 - dropout) * lighting.washout * direct
    sensor = shade(albedo, normal, rays, shine, 1.0, Lighting())
    hits = {index: object_hit(origin, rays, placements[index]) for index in clear}
    for index in sorted(clear, key=lambda i: -np.min(hits[i][0])):
        obj = placements[index].obj
        t, object_normal, surface = hits[index]
        front = t < best_t
        own = shade(
            object_albedo(obj, surface[front]),
            object_normal[front],
            rays[front],
            obj.shine,
            lit_at(t, object_normal[front], front),
            lighting,
        )
        color[front] = obj.opacity * own + (1 - obj.opacity) * color[front]
        labels[front], best_t[front] = index + 1, t[front]
        dropout[front] = 1.0 if obj.no_depth else 0.03
    noise = rng.normal(0, 1, (n, 3))  # the same sensor noise under any light, scaled
    sensor = np.clip(sensor + Lighting().noise * noise, 0, 255)
    color = color + lighting.noise * noise
    color = np.clip(color, 0, 255).astype(np.uint8)
    depth = best_t * (rays @ bin_from_camera[:3, 2])  # distance along the optical axis
    depth += rng.normal(0, 0.0015, n) * (depth / 0.5) ** 2
    dark = sensor.astype(np.uint8).max(axis=1) < 45
    missing = ~np.isfinite(depth) | dark | (rng.random(n) < dropout) | (rng.random(n) < 0.05)
    depth = np.where(missing, np.nan, depth).astype(np.float32)
    height, width = shape
    return Rendering(color.reshape(height, width, 3), depth.reshape(shape), labels.reshape(shape))


def labelled_frame(
    name: str, view: Rendering, placements: Sequence[Placement], bin_from_camera, intrinsics, box
) -> Frame:
    """The ``Frame`` of a rendered view, with its exact geometry and masks."""
    return Frame(
        name=name,
        color=view.color,
        candidates=tuple(p.obj.name for p in placements),
        depth=view.depth,
        intrinsics=intrinsics,
        camera_pose=WORLD_FROM_BIN @ bin_from_camera,
        bin_pose=WORLD_FROM_BIN,
        bin_box=box,
        masks={p.obj.name: view.labels == i + 1 for i, p in enumerate(placements)},
    )
