"""The command line's arguments: the parser and its option types. Imports no JAX, no NumPy: help
and argument errors come at once."""

from __future__ import annotations

import argparse
import difflib

from ..checks import check_path_name
from ..console import whole_number
from ..constants import (
    DEFAULT_FRAMES,
    FEATURES,
    LABELLINGS,
    MAX_COUNT,
    MAX_DEMO_FRAMES,
    MAX_EXTRA_CANDIDATES,
    MAX_FOREST_TREES,
    MIN_SAMPLES_LEAF,
    N_TREES,
    POSTERIORS,
    SELECTIONS,
    SPLITS,
)
from ..errors import JaxsegError
from ..version import __version__
from .options import (
    add_cluster_arguments,
    add_compare_arguments,
    add_data_arguments,
    add_import_arguments,
    add_learning_arguments,
    add_params_argument,
    add_seed,
)

DESCRIPTION = (
    "The jaxseg command: fit, learn, segment, evaluate, demo, convert, import, show, info, "
    "benchmark."
)


PATH_OPTIONS = (  # the arguments that name files or folders: checked by ``check_path_name``
    "output", "dest", "model", "data", "json", "report", "coco", "tables", "against", "color",
    "depth", "bin", "camera_pose", "bin_in_camera", "bin_to_world", "camera_to_world",
    "shelf_models", "forest_train", "params", "init", "val_scene", "intrinsics", "labels",
)  # fmt: skip


def did_you_mean(given: str, known) -> str:
    """`` (did you mean X?)`` for the closest of ``known`` to ``given``, else nothing.

    >>> did_you_mean("--frame", ["--frames", "--force"]), did_you_mean("zzz", ["fit"])
    (' (did you mean --frames?)', '')
    """
    close = difflib.get_close_matches(given, list(known), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


class Parser(argparse.ArgumentParser):
    """argparse with no prefix matching (``--frame`` is not ``--frames``), a "did you mean"
    for unknown commands, choices and options, and path arguments the file system could take
    (``PATH_OPTIONS``)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)

    def _check_value(self, action, value):
        if action.choices is not None and value not in action.choices:
            choices = ", ".join(map(repr, action.choices))
            raise argparse.ArgumentError(
                action,
                f"invalid choice: {value!r}{did_you_mean(value, action.choices)} "
                f"(choose from {choices})",
            )

    def parse_args(self, args=None, namespace=None):
        parsed, extras = self.parse_known_args(args, namespace)
        if extras:
            verb = self._verb_parser(parsed)
            known = [o for p in (self, verb) if p for a in p._actions for o in a.option_strings]
            unknown = next((e for e in extras if e.startswith("-")), extras[0])
            hint = did_you_mean(unknown.split("=", 1)[0], known) if unknown[:1] == "-" else ""
            (verb or self).error(f"unrecognized argument {unknown}{hint}")
        verb = self._verb_parser(parsed) or self
        for action in verb._actions:
            value = getattr(parsed, action.dest, None) if action.dest in PATH_OPTIONS else None
            for text in value if isinstance(value, list) else [value]:
                try:
                    if isinstance(text, str):
                        check_path_name(text, f"argument {argparse._get_action_name(action)}")
                except JaxsegError as error:
                    verb.error(str(error))
        return parsed

    def _verb_parser(self, parsed):
        """The subcommand's parser that ``parsed`` ran, or None."""
        for action in self._actions:
            if isinstance(action, argparse._SubParsersAction):
                return action.choices.get(getattr(parsed, action.dest, None))
        return None


def parse_names(text: str | None) -> tuple[str, ...]:
    """Names from a comma-separated option (None: none).

    >>> parse_names("a, b,,c")
    ('a', 'b', 'c')
    """
    return tuple(name.strip() for name in (text or "").split(",") if name.strip())


def add_variant_arguments(parser) -> None:
    group = parser.add_argument_group("variant (defaults: the paper's configuration)")
    group.add_argument(
        "--labelling",
        choices=LABELLINGS,
        default="max_smooth",
        help="each pixel to the object of highest posterior (max) or smoothed posterior "
        "(max_smooth, the paper's), or a graph cut with uniform or depth-edge weights",
    )
    group.add_argument(
        "--selection",
        choices=SELECTIONS,
        default="max_smooth",
        help="per object keep all its pixels, its largest region, or the region holding its "
        "highest smoothed posterior (max_smooth, the paper's)",
    )
    group.add_argument("--no-convex", action="store_true", help="skip the convex hull")
    group.add_argument("--no-shrink", action="store_true", help="skip shrinking oversized segments")
    group.add_argument("--no-greedy", action="store_true", help="skip greedy relabelling")
    group.add_argument(
        "--exact",
        action="store_true",
        help="the exact dense stage (the reference; the default fast one's smoothing is within "
        "a stated tolerance of it, docs/performance.md)",
    )
    group.add_argument(
        "--features", help=f"use only these of the model's features ({','.join(FEATURES)})"
    )
    group.add_argument(
        "--extra-candidates",
        type=whole_number(0, MAX_EXTRA_CANDIDATES),
        default=0,
        metavar="N",
        help="add N random known objects that are not in the frame to its candidates",
    )
    group.add_argument(
        "--posterior",
        choices=POSTERIORS,
        default="likelihoods",
        help="per-pixel posteriors: the model's likelihoods and Bayes (default), a random "
        "forest per bin on HSV + the other features, or on raw RGB-D (the CRF baseline's)",
    )
    group.add_argument(
        "--forest-train",
        metavar="DATA[:FRAMES]",
        help="the forest's labelled training frames (default: those the model was fitted on)",
    )
    for option, default, most, what in (
        ("--forest-trees", N_TREES, MAX_FOREST_TREES, "trees per forest"),
        ("--forest-leaf", MIN_SAMPLES_LEAF, MAX_COUNT, "the forest's min_samples_leaf"),
    ):
        group.add_argument(
            option,
            type=whole_number(1, most),
            default=default,
            metavar="N",
            help=f"{what} (default %(default)s)",
        )
    add_seed(group, "extra candidates and random forests")


def build_parser() -> argparse.ArgumentParser:
    """The ``jaxseg`` parser; ``verb`` names the command to run."""
    parser = Parser(prog="jaxseg", description=DESCRIPTION)
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    parser.add_argument("--version", action="version", version=f"jaxseg {__version__}")
    quiet = Parser(add_help=False)  # -q after the verb too
    quiet.add_argument(
        "-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress bars"
    )
    verbs = parser.add_subparsers(dest="verb", required=True)

    fit = verbs.add_parser("fit", parents=[quiet], help="learn likelihoods from labelled frames")
    add_data_arguments(fit, "training frames, e.g. 0-7 (default: all)")
    fit.add_argument("--features", help=f"comma-separated subset of {','.join(FEATURES)}")
    add_params_argument(fit)
    fit.add_argument("-o", "--output", required=True, metavar="MODEL")
    fit.add_argument("--force", action="store_true", help="overwrite MODEL")

    segment = verbs.add_parser("segment", parents=[quiet], help="write masks and overlays")
    segment.add_argument("model", help="a model file written by fit or learn")
    add_data_arguments(segment, "frames to segment, e.g. 8-14 (default: all)")
    segment.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    segment.add_argument("--force", action="store_true", help="write into a non-empty OUTDIR")
    segment.add_argument(
        "--resume",
        action="store_true",
        help="go on with a stopped run: skip the frames OUTDIR holds complete and made with "
        "the same jaxseg version, model, data and options (the --frames selection counts only "
        "with --extra-candidates)",
    )
    segment.add_argument(
        "--coco", metavar="FILE", help="also write the segments as COCO instance results (JSON)"
    )
    segment.add_argument(
        "--posteriors",
        action="store_true",
        help="also write each frame's smoothed posteriors (<frame>/posteriors.npz)",
    )
    segment.add_argument(
        "--error-map",
        action="store_true",
        help="labelled frames' overlays also show where the segments are wrong",
    )
    segment.add_argument(
        "--masks",
        choices=("objects", "labels", "both"),
        default="both",
        help="a mask PNG per object and the shelf, one label image per frame "
        "(<frame>/_labels.png: each pixel its object's place in the model, 0 none), or both "
        "(default)",
    )
    segment.add_argument("--no-overlay", action="store_true", help="write no overlay.png (faster)")
    add_variant_arguments(segment)
    add_cluster_arguments(segment, "segment")

    evaluation = verbs.add_parser(
        "evaluate", parents=[quiet], help="score against ground truth (precision, recall, F0.5)"
    )
    evaluation.add_argument("model", help="a model file written by fit or learn")
    add_data_arguments(evaluation, "test frames, e.g. 8-14 (default: all)")
    evaluation.add_argument("--json", metavar="FILE", help="also write the scores as JSON")
    evaluation.add_argument(
        "--report", metavar="FILE", help="also write a self-contained HTML report (.html)"
    )
    evaluation.add_argument("--force", action="store_true", help="overwrite the JSON / HTML file")
    add_variant_arguments(evaluation)
    add_cluster_arguments(evaluation, "evaluate")

    add_compare_arguments(
        verbs.add_parser("compare", parents=[quiet], help="two models on the same frames, B - A")
    )

    demo = verbs.add_parser(
        "demo", parents=[quiet], help="generate synthetic frames, fit, segment, evaluate"
    )
    demo.add_argument(
        "-o",
        "--output",
        default="jaxseg-demo",
        metavar="OUTDIR",
        help="where to write (default %(default)s)",
    )
    demo.add_argument(
        "--frames",
        type=whole_number(1, MAX_DEMO_FRAMES),
        default=24,
        help="frames to generate, half to train on (default %(default)s)",
    )
    add_seed(demo, "the synthetic frames")
    demo.add_argument("--force", action="store_true", help="write into a non-empty OUTDIR")

    learning = verbs.add_parser(
        "learn", parents=[quiet], help="learn the parameters by gradient descent on F0.5"
    )
    add_learning_arguments(learning)

    convert = verbs.add_parser(
        "convert", parents=[quiet], help="write a data set in the generic format"
    )
    add_data_arguments(convert, "frames to convert, e.g. 0-1 (default: all)")
    convert.add_argument(
        "dest", metavar="DEST", help="the generic data set folder (or COCO file) to write"
    )
    convert.add_argument(
        "--to",
        choices=("generic", "coco"),
        default="generic",
        help="generic: a data set folder (default); coco: the labels as a COCO ground-truth file",
    )
    convert.add_argument("--force", action="store_true", help="replace DEST")

    add_import_arguments(
        verbs.add_parser(
            "import", parents=[quiet], help="make a generic data set from your own frames' files"
        )
    )

    show = verbs.add_parser(
        "show", parents=[quiet], help="draw each frame's inputs and six feature images"
    )
    add_data_arguments(show, "frames to draw, e.g. 0 (default: all)")
    show.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    show.add_argument("--force", action="store_true", help="write into a non-empty OUTDIR")

    info = verbs.add_parser(
        "info", help="what a model file holds: objects, features, how it was made, parameters"
    )
    info.add_argument("model", help="a model file written by fit or learn")
    info.add_argument(
        "--tables", metavar="PNG", help="also draw each object's likelihood tables, both ways"
    )
    info.add_argument("--force", action="store_true", help="overwrite PNG")
    info.add_argument(
        "--against",
        metavar="MODEL",
        help="compare the parameters with this model's (default: the paper's)",
    )

    bench = verbs.add_parser(
        "benchmark",
        parents=[quiet],
        help="write the synthetic warehouse benchmark (lab / venue lighting)",
    )
    bench.add_argument("-o", "--output", required=True, metavar="OUTDIR")
    add_seed(bench, "the synthetic frames")
    bench.add_argument(
        "--frames-per-split",
        default=",".join(str(count) for count in DEFAULT_FRAMES.values()),
        metavar="N|TRAIN,TEST,VENUE",
        help=f"frames of {', '.join(SPLITS)} (default %(default)s)",
    )
    bench.add_argument("--size", default="640x480", help="WIDTHxHEIGHT (default %(default)s)")
    bench.add_argument("--force", action="store_true", help="replace a data set in OUTDIR")
    return parser
