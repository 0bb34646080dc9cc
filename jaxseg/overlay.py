"""Pictures a person can look at: segments drawn over the colour image, with a legend naming
each object's colour and its scores, and an error map of where the segments are wrong."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from .errors import JaxsegError
from .frame import SHELF
from .metrics import score_pair, summarize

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
CORRECT, FALSE_POSITIVE, FALSE_NEGATIVE = (0, 158, 115), (230, 159, 0), (0, 114, 178)
PANEL = (32, 32, 32)  # the legend's background
TEXT = (235, 235, 235)
DASH = 4  # pixels per dash of a ground-truth outline


def object_color(index: int) -> tuple[int, int, int]:
    return PALETTE[index % len(PALETTE)]


def object_colors(objects: Sequence[str]) -> dict[str, tuple[int, int, int]]:
    """Object -> colour by its place among ``objects`` (e.g. a model's), the shelf left out: the
    same object has the same colour in every frame of a run.

    >>> object_colors(["shelf", "a", "b"])
    {'a': (230, 25, 75), 'b': (60, 180, 75)}
    """
    names = [name for name in objects if name != SHELF]
    return {name: object_color(index) for index, name in enumerate(names)}


def overlay_image(
    color: np.ndarray,
    segments: Mapping[str, np.ndarray],
    truth: Mapping[str, np.ndarray] | None = None,
    *,
    colors: Mapping[str, tuple[int, int, int]] | None = None,
    alpha: float = 0.45,
    legend: bool = False,
) -> np.ndarray:
    """RGB picture: each object's segment tinted in its colour and outlined, named at its centre;
    the true outlines (when given) dashed in the object's colour and white. The shelf is not
    drawn. ``colors``: object -> RGB (default: by place among the segments; see
    ``object_colors``). ``legend``: a panel on the right naming each colour, with the frame's
    and each object's precision, recall and F0.5 where ``truth`` is given.

    >>> image = overlay_image(np.zeros((20, 20, 3), np.uint8), {"a": np.eye(20, dtype=bool)})
    >>> image.shape, image.dtype
    ((20, 20, 3), dtype('uint8'))
    """
    if not 0 <= alpha <= 1:
        raise JaxsegError(f"alpha must lie in [0, 1], got {alpha}")
    segments = {name: _frame_mask(mask, color, name) for name, mask in segments.items()}
    truth = None if truth is None else {n: _frame_mask(m, color, n) for n, m in truth.items()}
    names = [name for name in segments if name != SHELF]
    colors = {**object_colors(names), **(colors or {})}
    picture = color.astype(np.float32)
    for name in names:
        mask = segments[name]
        picture[mask] = (1 - alpha) * picture[mask] + alpha * np.array(colors[name], np.float32)
    picture = picture.astype(np.uint8)
    if truth is not None:
        for name in names:
            if name in truth:
                _dashed_outline(picture, truth[name], colors[name])
    for name in names:
        _outline(picture, segments[name], colors[name], 2)
        _label(picture, segments[name], name, colors[name])
    if not legend:
        return picture
    return with_panel(picture, legend_lines(segments, truth, colors))


def error_image(
    color: np.ndarray,
    segments: Mapping[str, np.ndarray],
    truth: Mapping[str, np.ndarray],
    *,
    legend: bool = False,
) -> np.ndarray:
    """RGB error map over the dimmed grey image: per candidate object (not the shelf), pixels
    of its segment that are its true pixels (correct), that are not (false positives), and its
    true pixels outside its segment (false negatives); ``legend`` names the colours and counts
    the pixels."""
    segments = {name: _frame_mask(mask, color, name) for name, mask in segments.items()}
    truth = {name: _frame_mask(mask, color, name) for name, mask in truth.items()}
    grey = cv2.cvtColor(np.ascontiguousarray(color, np.uint8), cv2.COLOR_RGB2GRAY)
    picture = np.repeat((grey // 2)[..., None], 3, axis=2)
    counts = error_counts(segments, truth)
    for name, mask in segments.items():
        if name == SHELF or name not in truth:
            continue
        picture[mask & ~truth[name]] = FALSE_POSITIVE
        picture[truth[name] & ~mask] = FALSE_NEGATIVE
        picture[mask & truth[name]] = CORRECT
    if not legend:
        return picture
    lines = [
        ("error map", None),
        (f"correct: {counts[0]} px", CORRECT),
        (f"false positive: {counts[1]} px", FALSE_POSITIVE),
        ("  (segment, not true)", None),
        (f"false negative: {counts[2]} px", FALSE_NEGATIVE),
        ("  (true, not segmented)", None),
    ]
    return with_panel(picture, lines)


def error_counts(
    segments: Mapping[str, np.ndarray], truth: Mapping[str, np.ndarray]
) -> tuple[int, int, int]:
    """Pixels correct, false positive and false negative over the candidate objects that have
    labels (summed over objects: a pixel two segments claim counts twice).

    >>> error_counts({"a": np.array([1, 1, 0], bool)}, {"a": np.array([0, 1, 1], bool)})
    (1, 1, 1)
    """
    correct = false_positive = false_negative = 0
    for name, mask in segments.items():
        if name == SHELF or name not in truth:
            continue
        true = np.asarray(truth[name], bool)
        mask = np.asarray(mask, bool)
        correct += int((mask & true).sum())
        false_positive += int((mask & ~true).sum())
        false_negative += int((true & ~mask).sum())
    return correct, false_positive, false_negative


def legend_lines(segments, truth, colors) -> list[tuple[str, tuple[int, int, int] | None]]:
    """The legend's lines (text, swatch colour or None): the frame's scores where labelled, then
    per object its name and its scores (or that it is not labelled / not in view)."""
    names = [name for name in segments if name != SHELF]
    pairs = {
        name: score_pair("", name, segments[name], truth[name])
        for name in names
        if truth is not None and name in truth and truth[name].any()
    }
    lines = []
    if truth is not None:
        total = summarize(list(pairs.values()))
        lines.append((f"frame F0.5 {total.f05:.3f}", None))
        lines.append((f"  P {total.precision:.3f}  R {total.recall:.3f}", None))
    for name in names:
        lines.append((name, colors[name]))
        if name in pairs:
            pair = pairs[name]
            scores = f"P {pair.precision:.2f} R {pair.recall:.2f}"
            lines.append((f"  {scores}  {pair.predicted} px, truth {pair.true}", None))
        elif truth is not None:
            lines.append(("  not in view" if name in truth else "  not labelled", None))
    lines.append(("fill, solid line: segment", None))
    if truth is not None:
        lines.append(("dashed line: ground truth", None))
    return lines


def with_panel(picture: np.ndarray, lines) -> np.ndarray:
    """``picture`` with a legend panel on its right: one row per line, a colour swatch before
    the lines that have one (taller than the picture if the lines need it)."""
    height = picture.shape[0]
    scale = max(height / 960, 0.4)
    row = int(round(30 * scale)) + 4
    widths = [cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)[0][0] for text, _ in lines]
    swatch = row - 6
    width = max(widths, default=0) + swatch + 24
    panel = np.full((max(height, row * len(lines) + 12), width, 3), PANEL, np.uint8)
    for place, (text, rgb) in enumerate(lines):
        y = 8 + row * place
        if rgb is not None:
            cv2.rectangle(panel, (8, y + 2), (8 + swatch, y + swatch), rgb, -1)
        x = 16 + swatch
        cv2.putText(
            panel, text, (x, y + row - 8), cv2.FONT_HERSHEY_SIMPLEX, scale, TEXT, 1, cv2.LINE_AA
        )
    canvas = np.zeros((panel.shape[0], picture.shape[1] + width, 3), np.uint8)
    canvas[:height, : picture.shape[1]] = picture
    canvas[:, picture.shape[1] :] = panel
    return canvas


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


def _dashed_outline(picture, mask, rgb):
    """The outline of ``mask``, 2 pixels wide, in dashes of ``rgb`` and white."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    height, width = picture.shape[:2]
    for contour in contours:
        points = contour[:, 0, :]
        white = (np.arange(len(points)) // DASH) % 2 == 1
        for dx, dy in ((0, 0), (1, 0), (0, 1)):
            x = np.clip(points[:, 0] + dx, 0, width - 1)
            y = np.clip(points[:, 1] + dy, 0, height - 1)
            picture[y[~white], x[~white]] = rgb
            picture[y[white], x[white]] = (255, 255, 255)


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
