"""Pictures a person can look at: segments drawn over the colour image."""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from .errors import JaxsegError
from .frame import SHELF

PALETTE = [
    (230, 25, 75),
    (60, 180, 75),
    (255, 225, 25),
    (0, 130, 200),
    (245, 130, 48),
    (145, 30, 180),
    (70, 240, 240),
    (240, 50, 230),
    (210, 245, 60),
    (250, 190, 212),
    (0, 128, 128),
    (220, 190, 255),
    (170, 110, 40),
    (255, 250, 200),
    (128, 0, 0),
]


def object_color(index: int) -> tuple[int, int, int]:
    return PALETTE[index % len(PALETTE)]


def overlay_image(
    color: np.ndarray,
    segments: Mapping[str, np.ndarray],
    truth: Mapping[str, np.ndarray] | None = None,
    *,
    alpha: float = 0.45,
) -> np.ndarray:
    """RGB picture: each object's segment tinted in its colour and outlined, named at its centre;
    the true outlines (when given) drawn as thin white lines. The shelf is not drawn.

    >>> image = overlay_image(np.zeros((20, 20, 3), np.uint8), {"a": np.eye(20, dtype=bool)})
    >>> image.shape, image.dtype
    ((20, 20, 3), dtype('uint8'))
    """
    if not 0 <= alpha <= 1:
        raise JaxsegError(f"alpha must lie in [0, 1], got {alpha}")
    segments = {name: _frame_mask(mask, color, name) for name, mask in segments.items()}
    truth = None if truth is None else {n: _frame_mask(m, color, n) for n, m in truth.items()}
    picture = color.astype(np.float32)
    names = [name for name in segments if name != SHELF]
    for index, name in enumerate(names):
        mask = segments[name]
        tint = np.array(object_color(index), np.float32)
        picture[mask] = (1 - alpha) * picture[mask] + alpha * tint
    picture = picture.astype(np.uint8)
    if truth is not None:
        for name in names:
            if name in truth:
                _outline(picture, truth[name], (255, 255, 255), 1)
    for index, name in enumerate(names):
        _outline(picture, segments[name], object_color(index), 2)
        _label(picture, segments[name], name, object_color(index))
    return picture


def _frame_mask(mask, color: np.ndarray, name: str) -> np.ndarray:
    """``mask`` as bool (non-zero: inside), refused unless it has the colour image's size."""
    mask = np.asarray(mask)
    if mask.shape != color.shape[:2]:
        raise JaxsegError(f"the mask of {name!r} is {mask.shape}, the image {color.shape[:2]}")
    return mask.astype(bool)


def _outline(picture, mask, rgb, thickness):
    contours, _ = cv2.findContours(
        mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE
    )
    cv2.drawContours(picture, contours, -1, rgb, thickness)


def _label(picture, mask, text, rgb):
    rows, columns = np.nonzero(mask)
    if rows.size == 0:
        return
    scale = max(picture.shape[0] / 960, 0.35)
    (width, height), _ = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    x = int(np.clip(columns.mean() - width / 2, 0, max(picture.shape[1] - width, 0)))
    y = int(np.clip(rows.mean() + height / 2, height, picture.shape[0] - 1))
    cv2.putText(picture, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(picture, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, scale, rgb, 1, cv2.LINE_AA)
