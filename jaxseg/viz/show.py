"""Pictures: what a loader delivers (colour, bin mask, labels and the six feature images) and
what a model's likelihood tables say (``frame_figure``, ``tables_figure``; matplotlib without
pyplot or a global backend).
"""

from __future__ import annotations

import cv2
import numpy as np

from ..core.params import Params, constrain
from ..errors import JaxsegError
from ..features import (
    BLACK,
    FEATURES,
    GRAY,
    MAX_DIST2SHELF_MM,
    N_BINS,
    NO_VALUE,
    WHITE,
    FeatureImages,
)
from ..frame import SHELF, Frame
from .overlay import overlay_image

NO_VALUE_RGB = (190, 190, 190)
HEIGHT_LOW, HEIGHT_STEP = -0.10, 0.002  # features.height_code: c covers [-0.1 + 0.002 c, +2 mm)
TITLES = {
    "color": "color code (hue; white/gray/black = unsaturated)",
    "edge": "edge",
    "miss3d": "miss3D (1 = no depth)",
    "dist2shelf": "dist2shelf (mm)",
    "height3d": "height3D (m above floor)",
    "height2d": "height2D (m, pixels without depth)",
}


def _colormap(name: str = "viridis"):
    try:
        from matplotlib import colormaps
    except ImportError:
        raise JaxsegError("pictures need matplotlib: pip install matplotlib") from None
    return colormaps[name]


def feature_rgb(name: str, codes: np.ndarray) -> np.ndarray:
    """(h, w, 3) uint8 picture of one feature's codes: the colour code as its hue (white, gray,
    black for the unsaturated codes), the others through viridis over their code range;
    ``NO_VALUE`` is ``NO_VALUE_RGB``.

    >>> feature_rgb("color", np.array([[0, WHITE, BLACK]])).tolist()
    [[[255, 0, 0], [255, 255, 255], [0, 0, 0]]]
    >>> feature_rgb("edge", np.array([[NO_VALUE]]))[0, 0].tolist()
    [190, 190, 190]
    """
    codes = np.asarray(codes)
    if name == "color":
        hsv = np.stack(
            [np.clip(codes, 0, 179), np.full_like(codes, 255), np.full_like(codes, 255)], -1
        ).astype(np.uint8)
        rgb = cv2.cvtColor(hsv, cv2.COLOR_HSV2RGB)
        for code, value in ((WHITE, 255), (GRAY, 128), (BLACK, 0)):
            rgb[codes == code] = value
    else:
        table = _colormap()(np.linspace(0, 1, N_BINS[name]))[:, :3]
        rgb = (255 * table[np.clip(codes, 0, N_BINS[name] - 1)] + 0.5).astype(np.uint8)
    rgb[codes == NO_VALUE] = NO_VALUE_RGB
    return rgb


def _physical(name: str, codes: np.ndarray) -> np.ndarray:
    return HEIGHT_LOW + HEIGHT_STEP * codes if name.startswith("height") else codes


def _feature_title(name: str, codes: np.ndarray, bin_mask: np.ndarray) -> str:
    inside = codes[bin_mask]
    defined = inside[inside != NO_VALUE]
    share = f"{100 * defined.size / max(inside.size, 1):.0f}% of bin defined"
    if defined.size == 0 or name in ("color", "edge", "miss3d"):
        return f"{TITLES[name]}\n{share}"
    low, high = _physical(name, np.array([defined.min(), defined.max()]))
    unit = "{:.3f}" if name.startswith("height") else "{:.0f}"
    return f"{TITLES[name]}\n{share}, {unit.format(low)}..{unit.format(high)}"


def _outline(rgb: np.ndarray, mask: np.ndarray, color=(255, 0, 0)) -> np.ndarray:
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return cv2.drawContours(rgb.copy(), contours, -1, color, 1)


def _below(axis, handles) -> None:
    axis.legend(
        handles=handles,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=len(handles),
        fontsize=8,
        frameon=False,
    )


def _legend(axis, name: str) -> None:
    from matplotlib.cm import ScalarMappable
    from matplotlib.colors import Normalize
    from matplotlib.patches import Patch

    no_value = [Patch(color=np.array(NO_VALUE_RGB) / 255, label="no value")]
    if name in ("edge", "miss3d"):
        cmap = _colormap()
        handles = [Patch(color=cmap(0.0), label="0"), Patch(color=cmap(1.0), label="1")]
        _below(axis, handles + no_value)
        return
    if name == "color":
        return
    _below(axis, no_value)
    if name == "dist2shelf":
        norm = Normalize(0, MAX_DIST2SHELF_MM)
    else:
        norm = Normalize(HEIGHT_LOW, HEIGHT_LOW + HEIGHT_STEP * N_BINS[name])
    axis.figure.colorbar(ScalarMappable(norm, _colormap()), ax=axis, fraction=0.046, pad=0.02)


def frame_figure(frame: Frame, features: FeatureImages, *, title: str = "") -> np.ndarray:
    """(H, W, 3) uint8 picture of a frame: colour with the bin outline, the bin mask, the labels,
    and the six feature images of the crop (bin outline in red, ``NO_VALUE`` grey)."""
    _colormap()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    bin_mask = features.uncrop(features.bin_mask)
    labels = overlay_image(frame.color, frame.masks or {})
    if frame.shelf_mask is not None:
        labels = _outline(labels, frame.shelf_mask, (255, 255, 255))
    panels = [
        ("colour", _outline(frame.color, bin_mask)),
        (f"bin mask ({int(bin_mask.sum())} px)", np.repeat(bin_mask[..., None] * 255, 3, -1)),
        (_labels_title(frame), labels),
    ]
    for index, name in enumerate(FEATURES):
        codes = features.codes[index]
        picture = _outline(feature_rgb(name, codes), features.bin_mask)
        panels.append((_feature_title(name, codes, features.bin_mask), picture, name))
    figure = Figure(figsize=(15, 12.5), dpi=80, layout="constrained")
    FigureCanvasAgg(figure)
    for position, (caption, picture, *name) in enumerate(panels):
        axis = figure.add_subplot(3, 3, position + 1)
        axis.imshow(picture.astype(np.uint8), interpolation="nearest")
        axis.set_title(caption, fontsize=9)
        axis.set_axis_off()
        if name:
            _legend(axis, name[0])
    figure.suptitle(f"{title or frame.name}\n{frame_summary(frame)}", fontsize=11)
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()


def _labels_title(frame: Frame) -> str:
    if frame.masks is None:
        return "no labels"
    visible = sum(bool(mask.any()) for mask in frame.masks.values())
    shelf = ", explicit shelf mask (white)" if frame.shelf_mask is not None else ""
    return f"labels: {visible} of {len(frame.masks)} masks non-empty{shelf}"


def frame_summary(frame: Frame) -> str:
    """Two lines on what a frame carries: candidates, then depth, geometry and labelling."""
    if frame.has_geometry:
        geometry = "poses + bin box" + (" (pose is an estimate)" if frame.pose_is_estimate else "")
    elif frame.precomputed:
        geometry = "precomputed " + ", ".join(frame.precomputed)
    else:
        geometry = "none (colour features only)"
    depth = (
        "no depth"
        if frame.depth is None
        else f"depth on {100 * np.isfinite(frame.depth).mean():.0f}% of pixels"
    )
    labelled = (
        "unlabelled"
        if frame.masks is None
        else "fully labelled"
        if frame.fully_labelled
        else "partly labelled"
    )
    return (
        f"candidates: {', '.join(frame.candidates)}\n{depth}; 3D geometry: {geometry}; {labelled}"
    )


def _table_axis(name: str) -> tuple[np.ndarray, str]:
    """The x values of a feature's bins and their label."""
    codes = np.arange(N_BINS[name])
    if name == "color":
        return codes, "hue code 0-179, then white, gray, black"
    if name == "dist2shelf":
        return codes * MAX_DIST2SHELF_MM / (N_BINS[name] - 1), "mm from the shelf"
    if name.startswith("height"):
        return _physical(name, codes), "m above the floor"
    return codes, "0 or 1"


def tables_figure(
    model, reference: Params, *, names: tuple[str, str] = ("paper", "model"), title: str = ""
) -> np.ndarray:
    """(H, W, 3) uint8 picture: per object (rows, shelf first) and feature (columns), the
    likelihood p(bin | object) under ``reference`` (dashed) and the model's parameters (solid),
    log scale; column titles give both trust exponents, and say where a feature is not used."""
    _colormap()
    import jax
    import jax.numpy as jnp
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from ..core.tables import likelihood_tables

    rows = [model.shelf_row] + [i for i, name in enumerate(model.objects) if name != SHELF]
    is_shelf = jnp.arange(len(model.objects)) == model.shelf_row
    counts = jnp.asarray(model.counts, jnp.float32)
    tables = [
        np.exp(np.asarray(jax.jit(likelihood_tables)(params, counts, is_shelf)))
        for params in (reference, model.params)
    ]
    trust = [np.asarray(constrain(params).trust) for params in (reference, model.params)]
    height = 1.9 * len(rows) + 1.2  # inches: a row per object, a margin for titles and units
    figure = Figure(figsize=(16, height), dpi=72)  # fixed margins: a layout engine takes 15 s
    FigureCanvasAgg(figure)  # for 26 rows
    figure.subplots_adjust(
        left=0.12, right=0.99, top=1 - 0.85 / height, bottom=0.45 / height, wspace=0.3, hspace=0.3
    )
    grid = figure.subplots(len(rows), len(FEATURES), squeeze=False, sharex="col")
    for f, name in enumerate(FEATURES):
        x, unit = _table_axis(name)
        used = "" if name in model.features else " (not used)"
        trusts = f"trust {trust[0][f]:.2g} / {trust[1][f]:.2g}"
        grid[0, f].set_title(f"{name}{used}\n{trusts}", fontsize=9)
        grid[-1, f].set_xlabel(unit, fontsize=8)
        for r, row in enumerate(rows):
            axis = grid[r, f]
            before, after = (table[row, f, : len(x)] for table in tables)
            if len(x) == 2:  # edge, miss3d: two bars per bin, linear
                axis.bar(x - 0.2, before, 0.4, color="0.75", edgecolor="0.45", ls="--")
                axis.bar(x + 0.2, after, 0.4, color="tab:blue")
                axis.set_xticks(x)
                axis.set_ylim(0, 1)
            else:
                axis.step(x, before, "--", where="mid", color="0.45", lw=1)
                axis.step(x, after, where="mid", color="tab:blue", lw=1.2)
                axis.set_yscale("log")
            axis.tick_params(labelsize=7)
            if f == 0:
                axis.set_ylabel(model.objects[row], fontsize=8, rotation=0, ha="right")
    figure.legend(grid[0, 0].lines, list(names), loc="upper right", fontsize=9)
    figure.suptitle(title or "likelihood tables p(bin | object)", fontsize=11)
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba())[..., :3].copy()
