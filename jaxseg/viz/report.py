"""An evaluation as one self-contained HTML page (pictures inlined, no server, nothing fetched):
the summary, per-object scores, where each object's true pixels went, and the frames worst first
with their overlays, error maps and per-object scores."""

from __future__ import annotations

import base64
import html
import shlex
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence

import cv2
import numpy as np

from ..errors import JaxsegError
from ..frame import SHELF
from ..scores.metrics import f_beta
from ..version import __version__
from .overlay import (
    CORRECT,
    FALSE_NEGATIVE,
    FALSE_POSITIVE,
    error_image,
    object_colors,
    overlay_image,
)

THUMBNAIL_WIDTH = 1000  # pixels: a frame's overlay and error map side by side, downscaled
JPEG_QUALITY = 80
SEVERAL = "several segments"  # the confusion matrix's column of pixels two segments claim
MAX_FRAMES = 60  # frames shown (the worst); the page stays a few MB however many were scored


class FrameViews:
    """What a report shows of each labelled frame, gathered chunk by chunk (``add``: e.g. the
    ``also`` of ``jaxseg.runs.evaluate_in_chunks``): a downscaled JPEG of its overlay and
    error map, and the pixel counts of the confusion matrix (truth -> segment, in the bin)."""

    def __init__(self, objects: Sequence[str], *, width: int = THUMBNAIL_WIDTH):
        self.colors = object_colors(objects)
        self.width = width
        self.pictures: dict[str, bytes] = {}
        self.confusion: Counter = Counter()  # (true object or shelf, segment or shelf) -> pixels

    def add(self, prepared, results) -> None:
        for frame, result in zip(prepared.frames, results, strict=True):
            if frame.masks is None:
                continue
            masks = result.full_masks()
            self.pictures[frame.name] = self.picture(frame, masks)
            bin_mask = result.features.uncrop(result.features.bin_mask)
            self.confusion.update(confusion_counts(masks, frame.masks, bin_mask))

    def picture(self, frame, masks) -> bytes:
        overlay = overlay_image(frame.color, masks, frame.masks, colors=self.colors)
        errors = error_image(frame.color, masks, frame.masks)
        gap = np.full((overlay.shape[0], 8, 3), 255, np.uint8)
        both = np.concatenate([overlay, gap, errors], axis=1)
        scale = min(1.0, self.width / both.shape[1])
        size = (round(both.shape[1] * scale), round(both.shape[0] * scale))
        small = cv2.resize(both, size, interpolation=cv2.INTER_AREA)
        ok, data = cv2.imencode(
            ".jpg", cv2.cvtColor(small, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY]
        )
        if not ok:
            raise JaxsegError(f"cannot encode the overlay of frame {frame.name}")
        return data.tobytes()


def confusion_counts(
    segments: Mapping[str, np.ndarray], truth: Mapping[str, np.ndarray], within: np.ndarray
) -> Counter:
    """Pixels of ``within`` (the bin) by (true object, segment): "shelf" for a pixel in no true
    object / no object segment, ``SEVERAL`` for one in two segments or more (so a row adds up
    to the object's true pixels); a pixel of two true objects counts in both rows.

    >>> a = np.array([1, 1, 0, 0], bool); b = np.array([0, 1, 1, 0], bool)
    >>> sorted(confusion_counts({"x": a}, {"x": b}, np.ones(4, bool)).items())
    [(('shelf', 'shelf'), 1), (('shelf', 'x'), 1), (('x', 'shelf'), 1), (('x', 'x'), 1)]
    """
    within = np.asarray(within, bool)
    names = [name for name in segments if name != SHELF]
    stack = np.array([np.asarray(segments[name], bool)[within] for name in names])
    stack = stack.reshape(len(names), int(within.sum()))
    claims = stack.sum(axis=0)
    labels = np.array([*names, SHELF, SEVERAL])
    segment = np.where(claims == 1, stack.argmax(axis=0), len(names) + (claims > 1))
    true_names = [name for name in truth if name != SHELF]
    true_stack = [np.asarray(truth[name], bool)[within] for name in true_names]
    nowhere = ~np.logical_or.reduce(true_stack) if true_stack else np.ones(claims.shape, bool)
    counts = Counter()
    for name, inside in zip([*true_names, SHELF], [*true_stack, nowhere]):
        found = np.bincount(segment[inside], minlength=len(labels))
        counts.update({(name, str(labels[i])): int(n) for i, n in enumerate(found) if n})
    return counts


def run_summary(
    *,
    command: Sequence[str],
    model_path: str,
    model_sha256: str,
    model_info: Mapping,
    data: str,
    frames: str | None,
    settings: Mapping,
) -> dict[str, str]:
    """The rows that head a report, saying what made it: the command line, jaxseg's version,
    the model file (its SHA-256 and what it records of how it was made: its provenance), the
    data set and frames, and the settings (the options, by name).

    >>> rows = run_summary(command=["jaxseg", "evaluate", "m.json", "d"], model_path="m.json",
    ...     model_sha256="ab" * 32, model_info={"data": "d0"}, data="d", frames=None,
    ...     settings={"seed": 0, "labelling": "paper"})
    >>> rows["command"], rows["model"]
    ('jaxseg evaluate m.json d', 'm.json (SHA-256 abababababababab...)')
    >>> rows["model made with"], rows["settings"]
    ('data: d0', 'labelling=paper, seed=0')
    """
    made = "; ".join(f"{key}: {value}" for key, value in model_info.items())
    shown = ", ".join(f"{key}={value}" for key, value in sorted(settings.items()))
    return {
        "command": shlex.join(command),
        "jaxseg": __version__,
        "model": f"{model_path} (SHA-256 {model_sha256[:16]}...)",
        "model made with": made or "not recorded",
        "data set": data,
        "frames": frames or "all",
        "settings": shown or "defaults",
    }


def build_report(
    evaluation,
    views: FrameViews,
    *,
    summary: Mapping[str, str] = (),
    max_frames: int = MAX_FRAMES,
) -> str:
    """The HTML page of ``evaluation`` (a ``jaxseg.runs.Evaluation``) with the pictures and
    pixel counts of ``views``; ``summary``: lines (label -> text) to head it, e.g. the data
    set, the model and the frames."""
    rows = [(label, html.escape(str(text))) for label, text in dict(summary).items()]
    total = evaluation.summary
    rows += [
        ("frames scored", str(len(evaluation.per_frame))),
        ("(frame, object) pairs", str(total.n_pairs)),
        ("mean precision", f"{total.precision:.3f}"),
        ("mean recall", f"{total.recall:.3f}"),
        ("F0.5 of the means", f"<b>{total.f05:.3f}</b>"),
    ]
    if evaluation.coco is not None:
        coco = evaluation.coco
        rows.append(
            ("COCO mask AP / AP50 / AP75", f"{coco.ap:.3f} / {coco.ap50:.3f} / {coco.ap75:.3f}")
        )
    rows.append(("segmentation", f"{evaluation.seconds_per_frame * 1000:.1f} ms per frame"))
    body = [
        "<h1>jaxseg evaluation</h1>",
        _table(
            None, [[f"<th>{html.escape(label)}</th>", value] for label, value in rows], "summary"
        ),
        "<h2>Per object</h2>",
        _object_table(evaluation, views.colors),
        "<h2>Where each object's true pixels went</h2>",
        "<p>Rows: the ground truth (shelf: in no object), columns: the segments; each cell the "
        "share of the row's pixels inside the bin (the count on hover).</p>",
        _confusion_table(views.confusion, views.colors),
        *_frames(evaluation, views, max_frames),
    ]
    return PAGE.format(body="\n".join(body))


def _swatch(name: str, colors) -> str:
    rgb = colors.get(name)
    box = f'<span class="swatch" style="background:rgb{rgb}"></span>' if rgb else ""
    return f"{box}{html.escape(name)}"


def _table(header: Sequence[str] | None, rows, css: str = "") -> str:
    head = "".join(f"<th>{cell}</th>" for cell in header or ())
    lines = [
        "<tr>" + "".join(c if c.startswith("<t") else f"<td>{c}</td>" for c in row) + "</tr>"
        for row in rows
    ]
    head = f"<thead><tr>{head}</tr></thead>" if header else ""
    return f'<table class="{css}">{head}<tbody>{"".join(lines)}</tbody></table>'


def _object_table(evaluation, colors) -> str:
    rows = [
        [
            _swatch(name, colors),
            f"{s.precision:.3f}",
            f"{s.recall:.3f}",
            f"{s.f05:.3f}",
            str(s.n_pairs),
        ]
        for name, s in sorted(evaluation.per_object.items())
    ]
    return _table(["object", "P", "R", "F0.5", "pairs"], rows, "objects")


def _confusion_table(confusion: Counter, colors) -> str:
    seen = {name for pair in confusion for name in pair}
    names = sorted(seen - {SHELF, SEVERAL}) + [SHELF]
    columns = names + ([SEVERAL] if SEVERAL in seen else [])
    rows = []
    for truth in names:
        total = sum(confusion[truth, segment] for segment in columns)
        cells = [f"<th>{_swatch(truth, colors)}</th>"]
        for segment in columns:
            count = confusion[truth, segment]
            share = count / total if total else 0.0
            style = f"background:rgba(0,114,178,{share:.2f})" + (
                ";color:#fff" if share > 0.5 else ""
            )
            mark = " diagonal" if truth == segment else ""
            cells.append(
                f'<td class="share{mark}" style="{style}" title="{count} px">{share:.0%}</td>'
            )
        cells.append(f"<td>{total}</td>")
        rows.append(cells)
    header = ["truth \\ segment", *(_swatch(name, colors) for name in columns), "pixels"]
    return _table(header, rows, "confusion")


def _frames(evaluation, views: FrameViews, max_frames: int) -> list[str]:
    by_frame = defaultdict(list)
    for pair in evaluation.pairs:
        by_frame[pair.frame].append(pair)
    order = sorted(evaluation.per_frame, key=lambda name: (evaluation.per_frame[name].f05, name))
    shown = order[:max_frames]
    note = f" (the {len(shown)} worst of {len(order)})" if len(shown) < len(order) else ""
    parts = [f"<h2>Frames, worst first{note}</h2>"]
    for name in shown:
        scores = evaluation.per_frame[name]
        parts.append(
            f'<section class="frame"><h3>{html.escape(name)}: F0.5 {scores.f05:.3f} '
            f"(P {scores.precision:.3f}, R {scores.recall:.3f})</h3>"
        )
        if name in views.pictures:
            data = base64.b64encode(views.pictures[name]).decode("ascii")
            parts.append(
                f'<img alt="overlay of {html.escape(name)}" src="data:image/jpeg;base64,{data}">'
            )
            parts.append(KEY)
        rows = [
            [
                _swatch(pair.target, views.colors),
                f"{pair.precision:.3f}",
                f"{pair.recall:.3f}",
                f"{f_beta(pair.precision, pair.recall):.3f}",
                str(pair.predicted),
                str(pair.true),
                str(pair.overlap),
            ]
            for pair in sorted(by_frame[name], key=lambda pair: pair.target)
        ]
        header = ["object", "P", "R", "F0.5", "segment px", "true px", "overlap px"]
        parts.append(_table(header, rows, "pairs") + "</section>")
    return parts


KEY = (
    '<p class="key">Left: the segments (tinted, solid outline) and the ground truth (dashed '
    "outline), in the objects' colours. Right: "
    + ", ".join(
        f'<span class="swatch" style="background:rgb{rgb}"></span>{text}'
        for rgb, text in (
            (CORRECT, "correct"),
            (FALSE_POSITIVE, "false positive (segment, not true)"),
            (FALSE_NEGATIVE, "false negative (true, not segmented)"),
        )
    )
    + ".</p>"
)

PAGE = """<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>jaxseg evaluation</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1000px; color: #222;
  padding: 0 1em; }}
table {{ border-collapse: collapse; margin: 0.5em 0 1.5em; }}
th, td {{ border: 1px solid #ccc; padding: 3px 8px; text-align: right; }}
th:first-child, td:first-child {{ text-align: left; }}
table.summary th {{ background: #f4f4f4; }}
thead th {{ background: #eee; }}
td.diagonal {{ outline: 2px solid #222; outline-offset: -2px; }}
tbody th, td:first-child {{ white-space: nowrap; }}
table.confusion thead th {{ font-size: 0.8em; font-weight: normal; overflow-wrap: anywhere;
  vertical-align: bottom; max-width: 9em; }}
p.key {{ font-size: 0.9em; color: #444; }}
.swatch {{ display: inline-block; width: 0.9em; height: 0.9em; margin-right: 0.4em;
  vertical-align: -0.1em; border: 1px solid #555; }}
section.frame {{ border-top: 1px solid #ccc; margin-top: 1.5em; }}
section.frame img {{ max-width: 100%; display: block; }}
</style></head>
<body>
{body}
</body></html>
"""
