"""Seeded augmentation of the frames scored in training: light (exposure, colour cast,
saturation, clipped highlights, shadows) and geometry (bin pose and box errors, depth dropout),
so that learned parameters do not hinge on one light or one bin pose.

Only the scored copies change; the histograms stay those of the training frames as they are,
as a user fits them on their own frames.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from ..errors import JaxsegError
from ..frame import Frame
from ..geometry import BinBox
from ..runs.evaluation import Prepared, prepare
from .batches import Scored

PHOTOMETRIC = ("exposure", "cast", "saturation", "highlights", "shadows")
GEOMETRIC = ("pose", "box", "dropout")
KINDS = PHOTOMETRIC + GEOMETRIC


class Augmentation(NamedTuple):
    """How much each kind of change may do (each drawn uniformly up to its bound, per copy).

    Attributes:
      kinds: the changes applied (of ``KINDS``).
      exposure: gain on the colour up to this factor either way (1.6: x 0.625 .. x 1.6).
      cast: each channel's gain within 1 +- this.
      saturation: colour distance from grey scaled within 1 +- this.
      highlights: up to this many discs (10-40 px) blended towards white and clipped.
      shadows: a half-plane darkened by up to this fraction (soft edge).
      pose_mm, pose_deg: bin pose error, translation per axis and rotation about each axis.
      box_mm: each face of the bin box moved by up to this.
      dropout: up to this fraction of depth pixels lost (in blobs).
      copies: altered copies per training frame (scored beside the frames themselves).
    """

    kinds: tuple[str, ...] = KINDS
    exposure: float = 1.6
    cast: float = 0.15
    saturation: float = 0.35
    highlights: int = 4
    shadows: float = 0.6
    pose_mm: float = 8.0
    pose_deg: float = 2.0
    box_mm: float = 8.0
    dropout: float = 0.4
    copies: int = 1


def parse_kinds(text: str) -> tuple[str, ...]:
    """Kinds from "all", "photometric", "geometric" or names such as "exposure,pose".

    >>> parse_kinds("geometric")
    ('pose', 'box', 'dropout')
    """
    groups = {"all": KINDS, "photometric": PHOTOMETRIC, "geometric": GEOMETRIC}
    names = []
    for part in filter(None, (p.strip() for p in text.split(","))):
        if part not in groups and part not in KINDS:
            raise JaxsegError(
                f"unknown augmentation {part!r}: give all, photometric, geometric or some of "
                f"{', '.join(KINDS)}"
            )
        names += groups.get(part, (part,))
    if not names:
        raise JaxsegError("no augmentation named: give all, photometric, geometric or kinds")
    return tuple(kind for kind in KINDS if kind in names)


def _luminance(color: np.ndarray) -> np.ndarray:
    return color @ np.array([0.299, 0.587, 0.114])


def photometric(color: np.ndarray, rng: np.random.Generator, aug: Augmentation) -> np.ndarray:
    """An altered copy of an (H, W, 3) uint8 image (``aug.kinds``' photometric changes)."""
    image = color.astype(np.float64)
    kinds = set(aug.kinds)
    if "exposure" in kinds:
        image *= np.exp(rng.uniform(-1, 1) * np.log(aug.exposure))
    if "cast" in kinds:
        image *= 1 + rng.uniform(-aug.cast, aug.cast, 3)
    if "saturation" in kinds:
        grey = _luminance(image)[..., None]
        image = grey + (1 + rng.uniform(-aug.saturation, aug.saturation)) * (image - grey)
    height, width = color.shape[:2]
    rows, cols = np.mgrid[0:height, 0:width]
    if "shadows" in kinds:
        angle, offset = rng.uniform(0, 2 * np.pi), rng.uniform(-0.3, 0.3)
        side = np.cos(angle) * (cols / width - 0.5) + np.sin(angle) * (rows / height - 0.5)
        shade = 1 / (1 + np.exp(-(side - offset) / 0.03))  # 0 .. 1 across a soft edge
        image *= (1 - rng.uniform(0, aug.shadows) * shade)[..., None]
    if "highlights" in kinds:
        for _ in range(int(rng.integers(0, aug.highlights + 1))):
            y, x = rng.uniform(0, height), rng.uniform(0, width)
            radius = rng.uniform(10, 40) * width / 640
            blob = np.exp(-((rows - y) ** 2 + (cols - x) ** 2) / (2 * radius**2))
            image += 1.5 * (255 - image) * blob[..., None]
    return np.clip(np.rint(image), 0, 255).astype(np.uint8)


def _rotation(angles: np.ndarray) -> np.ndarray:
    """Rotation by small angles (radians) about x, y and z in turn."""
    matrix = np.eye(3)
    for axis, angle in enumerate(angles):
        cosine, sine = np.cos(angle), np.sin(angle)
        turn = np.eye(3)
        a, b = [i for i in range(3) if i != axis]
        turn[a, a], turn[a, b], turn[b, a], turn[b, b] = cosine, -sine, sine, cosine
        matrix = turn @ matrix
    return matrix


def geometric(frame: Frame, rng: np.random.Generator, aug: Augmentation) -> dict:
    """The fields of ``frame`` that ``aug.kinds``' geometric changes alter (a pose off by a few
    mm and degrees, a box a few mm off, depth lost in blobs)."""
    kinds, changed = set(aug.kinds), {}
    if "pose" in kinds and frame.bin_pose is not None:
        error = np.eye(4)
        error[:3, :3] = _rotation(np.radians(rng.uniform(-aug.pose_deg, aug.pose_deg, 3)))
        error[:3, 3] = rng.uniform(-aug.pose_mm, aug.pose_mm, 3) / 1000
        changed["bin_pose"] = frame.bin_pose @ error
    if "box" in kinds and frame.bin_box is not None:
        moved = rng.uniform(-aug.box_mm, aug.box_mm, 5) / 1000
        changed["bin_box"] = BinBox(*(np.asarray(frame.bin_box) + moved).tolist())
    if "dropout" in kinds and frame.depth is not None:
        fraction = rng.uniform(0, aug.dropout)
        height, width = frame.shape
        coarse = rng.random((height // 16 + 1, width // 16 + 1)) < fraction
        lost = np.kron(coarse, np.ones((16, 16), bool))[:height, :width]
        changed["depth"] = np.where(lost, np.nan, frame.depth).astype(np.float32)
    return changed


def augment_frame(
    frame: Frame, rng: np.random.Generator, aug: Augmentation, copy: int = 0
) -> Frame:
    """An altered copy of ``frame`` (the same masks and candidates), named ``<name>-augC``."""
    color = photometric(frame.color, rng, aug) if set(aug.kinds) & set(PHOTOMETRIC) else None
    changed = geometric(frame, rng, aug)
    if color is not None:
        changed["color"] = color
    return dataclasses.replace(frame, name=f"{frame.name}-aug{copy}", **changed)


def augmented(prepared: Prepared, aug: Augmentation, seed: int | Sequence[int] = 0) -> Scored:
    """The training frames and ``aug.copies`` altered copies of each (frame k's copy c drawn
    from its own stream ``(*seed, k, c)``), with their features: what training scores."""
    check_kinds(aug.kinds)
    frames: list[Frame] = []
    sources: list[int] = []
    for copy in range(aug.copies):
        for index, frame in enumerate(prepared.frames):
            rng = np.random.default_rng([*np.atleast_1d(seed).tolist(), index, copy])
            frames.append(augment_frame(frame, rng, aug, copy))
            sources.append(index)
    copies = prepare(frames)
    return Scored(
        Prepared(
            [*prepared.frames, *copies.frames],
            [*prepared.features, *copies.features],
            prepared.feature_seconds_per_frame,
        ),
        [*range(len(prepared.frames)), *sources],
    )


def check_kinds(kinds: Sequence[str]) -> None:
    """Raise ``JaxsegError`` unless every kind is one of ``KINDS``."""
    unknown = [kind for kind in kinds if kind not in KINDS]
    if unknown:
        raise JaxsegError(f"unknown augmentation {unknown[0]!r}; kinds: {', '.join(KINDS)}")
