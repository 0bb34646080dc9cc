"""Pictures a person can look at: segments drawn over the colour image, with a legend naming
each object's colour and its scores, and an error map of where the segments are wrong."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from ..errors import JaxsegError
from ..frame import SHELF
from ..scores.metrics import score_pair, summarize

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
LABEL_BOX, LABEL_TEXT = (12, 12, 12), (255, 255, 255)  # a name over the picture: contrast 19:1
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
    boxes = {name: mask_box(segments[name]) for name in names}
    picture = tinted(color, [segments[n] for n in names], [colors[n] for n in names], alpha)
    if truth is not None:
        for name in names:
            if name in truth:
                _dashed_outline(picture, truth[name], colors[name])
    for name in names:
        _outline(picture, segments[name], boxes[name], colors[name], 2)
        _label(picture, segments[name], boxes[name], name, colors[name])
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
    for name, mask in segments.items():
        if name == SHELF or name not in truth:
            continue
        picture[mask & ~truth[name]] = FALSE_POSITIVE
        picture[truth[name] & ~mask] = FALSE_NEGATIVE
        picture[mask & truth[name]] = CORRECT
    if not legend:
        return picture
    counts = error_counts(segments, truth)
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


def tinted(
    color: np.ndarray, masks: Sequence[np.ndarray], rgbs: Sequence[tuple], alpha: float
) -> np.ndarray:
    """``color`` as uint8 with each mask's pixels, in turn, ``(1 - alpha) * pixel + alpha *
    rgb`` in float32 (truncated once, at the end). For a uint8 image, a pixel in one mask only
    is looked up in a 256-entry table per channel (on the mask's bounding box); only the pixels
    in several masks are blended in float32, mask by mask: the same values."""
    if color.dtype != np.uint8:
        picture = color.astype(np.float32)
        for mask, rgb in zip(masks, rgbs, strict=True):
            picture[mask] = (1 - alpha) * picture[mask] + alpha * np.array(rgb, np.float32)
        return picture.astype(np.uint8)
    picture = np.array(color, np.uint8, order="C")
    coverage = np.zeros(color.shape[:2], np.int32)
    for mask in masks:
        coverage += mask
    shared = coverage > 1
    levels = np.arange(256, dtype=np.float32)[:, None]
    for mask, rgb in zip(masks, rgbs, strict=True):
        box = mask_box(mask)
        if box is None:
            continue
        top, left, bottom, right = box
        window = picture[top:bottom, left:right]
        alone = mask[top:bottom, left:right] & ~shared[top:bottom, left:right]
        table = (1 - alpha) * levels + alpha * np.array(rgb, np.float32)
        table = table.astype(np.float32).astype(np.uint8)  # as stored, then as truncated
        np.copyto(window, cv2.LUT(window, table.reshape(256, 1, 3)), where=alone[..., None])
    rows, columns = np.nonzero(shared)
    if rows.size:
        values = color[rows, columns].astype(np.float32)
        for mask, rgb in zip(masks, rgbs, strict=True):
            inside = mask[rows, columns]
            values[inside] = (1 - alpha) * values[inside] + alpha * np.array(rgb, np.float32)
        picture[rows, columns] = values.astype(np.uint8)
    return picture


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """(top, left, bottom, right) of the pixels of a bool ``mask``; None if it has none.

    >>> mask_box(np.eye(4, dtype=bool)[1:])
    (0, 1, 3, 4)
    """
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    top, bottom = int(rows[0]), int(rows[-1]) + 1
    columns = np.flatnonzero(mask[top:bottom].any(axis=0))
    return top, int(columns[0]), bottom, int(columns[-1]) + 1


def _contours(mask: np.ndarray, box, mode: int, method: int):
    """``cv2.findContours`` of a bool mask whose pixels lie in ``box`` (``mask_box``), run on
    the box and a margin of one pixel: the same contours as on the whole mask."""
    if box is None:
        return ()
    top, left, bottom, right = box
    top, left = max(top - 1, 0), max(left - 1, 0)
    window = mask[top : bottom + 1, left : right + 1].astype(np.uint8)
    contours, _ = cv2.findContours(window, mode, method, offset=(left, top))
    return contours


def _outline(picture, mask, box, rgb, thickness):
    contours = _contours(mask, box, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(picture, contours, -1, rgb, thickness)


def _dashed_outline(picture, mask, rgb):
    """The outline of ``mask``, 2 pixels wide, in dashes of ``rgb`` and white."""
    contours = _contours(mask, mask_box(mask), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    rows, columns, white = dash_pixels(contours, picture.shape[:2])
    picture[rows[~white], columns[~white]] = rgb
    picture[rows[white], columns[white]] = (255, 255, 255)


DASH_OFFSETS = ((0, 0), (1, 0), (0, 1))  # (dx, dy): each contour point and its neighbours


def dash_pixels(contours, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The pixels of the dashed outlines of ``contours`` in an image of ``shape`` (rows,
    columns, and whether each is white), each pixel once, in the colour of the last stroke
    over it when the contours are drawn one by one, each point and its ``DASH_OFFSETS``
    neighbours, the coloured dashes of an offset before its white ones."""
    if not len(contours):
        return (np.zeros(0, int),) * 2 + (np.zeros(0, bool),)
    height, width = shape
    lengths = np.array([len(contour) for contour in contours])
    points = np.concatenate(contours)[:, 0, :].astype(np.int64)
    along = np.arange(len(points)) - np.repeat(np.cumsum(lengths) - lengths, lengths)
    white = (along // DASH) % 2
    contour = np.repeat(np.arange(len(contours)), lengths)
    strokes = 2 * len(DASH_OFFSETS)  # per contour: per offset, coloured then white
    keys = []
    for place, (dx, dy) in enumerate(DASH_OFFSETS):
        x = np.clip(points[:, 0] + dx, 0, width - 1)
        y = np.clip(points[:, 1] + dy, 0, height - 1)
        stroke = contour * strokes + 2 * place + white
        keys.append((y * width + x) * (strokes * len(contours)) + stroke)
    keys = np.sort(np.concatenate(keys))  # by pixel, then by stroke: the last stroke last
    pixel, stroke = np.divmod(keys, strokes * len(contours))
    last = np.append(pixel[1:] != pixel[:-1], True)
    pixel, white = pixel[last], stroke[last] % 2 == 1
    return pixel // width, pixel % width, white


def mask_centre(mask: np.ndarray, box: tuple[int, int, int, int]) -> tuple[float, float]:
    """The mean row and column of the pixels of ``mask``, all in ``box`` (``mask_box``): sums
    of integers, exact, divided once (the values of ``np.nonzero(mask)``'s means).

    >>> mask_centre(np.eye(4, dtype=bool), (0, 0, 4, 4))
    (1.5, 1.5)
    """
    top, left, bottom, right = box
    rows, columns = np.nonzero(mask[top:bottom, left:right])
    count = rows.size
    return (int(rows.sum()) + top * count) / count, (int(columns.sum()) + left * count) / count


def label_scale(height: int) -> float:
    """The font scale of the names drawn over a picture ``height`` pixels high (0.7 at 480:
    letters about 15 pixels high).

    >>> label_scale(480), label_scale(100)
    (0.7, 0.5)
    """
    return round(max(height / 480 * 0.7, 0.5), 3)


def _label(picture, mask, box, text, rgb):
    """``text`` at the centre of the pixels of ``mask`` (in ``box``, ``mask_box``): white
    letters on a near-black box framed in the object's colour ``rgb``, readable over any
    colour."""
    if box is None:
        return
    row, column = mask_centre(mask, box)
    scale = label_scale(picture.shape[0])
    thickness = max(1, round(scale * 2.5))
    (width, height), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, thickness)
    pad = max(2, round(5 * scale))
    x = int(np.clip(column - width / 2, pad, max(picture.shape[1] - width - pad, pad)))
    y = int(np.clip(row + height / 2, height + pad, max(picture.shape[0] - base - pad, height)))
    corners = (x - pad, y - height - pad), (x + width + pad, y + base + pad)
    cv2.rectangle(picture, *corners, LABEL_BOX, -1)
    cv2.rectangle(picture, *corners, rgb, 1)
    font = cv2.FONT_HERSHEY_SIMPLEX
    cv2.putText(picture, text, (x, y), font, scale, LABEL_TEXT, thickness, cv2.LINE_AA)
