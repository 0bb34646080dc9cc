"""Argument groups of single verbs: learn's options, fit's ``--params``, import's inputs and
the cluster options of segment and evaluate; and the data and seed arguments several verbs
share. Imports no JAX, no NumPy (the parser's rule)."""

from __future__ import annotations

import argparse

from ..console import whole_number
from ..constants import (
    FEATURES,
    LEARN_BATCH_SIZE,
    MAX_BATCH_SIZE,
    MAX_SEED,
    MAX_STEPS,
    TEMPERATURE,
)

MAX_LOCAL_WORKERS = 512  # worker processes --workers may start on one machine


def add_data_arguments(parser, frames_help: str, *, many: bool = False) -> None:
    where = (
        "a data set folder (its format is detected), or a folder name under $JAXSEG_DATA "
        "(default ../shared/data)"
    )
    if many:  # learn: one scene, or several that learn one parameter set
        parser.add_argument(
            "data",
            nargs="+",
            metavar="DATA[:FRAMES]",
            help=where + "; several learn one parameter set, each scene its own histograms",
        )
    else:
        parser.add_argument("data", help=where)
    parser.add_argument(
        "--frames", help=frames_help + "; or a split, e.g. lab-train or lab-test:0-24"
    )
    add_shelf_arguments(parser)


def add_shelf_arguments(parser) -> None:
    """``--shelf-models`` and ``--refine-shelf``: where the bin models are, and ICP on or off."""
    parser.add_argument(
        "--shelf-models",
        metavar="DIR",
        help="folder of bin models (default: apc2016-mit-bins next to DATA)",
    )
    parser.add_argument(
        "--refine-shelf",
        action=argparse.BooleanOptionalAction,
        help="refine the bin pose by ICP against the bin model (default: only where the data "
        "set marks the pose as an estimate or it evidently is one)",
    )


def add_seed(parser, seeded: str) -> None:
    """``--seed`` (0 to ``MAX_SEED``, default 0) of what is ``seeded``."""
    parser.add_argument(
        "--seed",
        type=whole_number(0, MAX_SEED),
        default=0,
        help=f"seed of {seeded} (default %(default)s)",
    )


def add_cluster_arguments(parser, verb: str) -> None:
    """``--workers N`` or ``--scheduler ADDRESS``: run on a Dask cluster (docs/distributed.md)."""
    group = parser.add_argument_group(
        "on a Dask cluster (needs jaxseg[distributed]; docs/distributed.md)"
    )
    where = group.add_mutually_exclusive_group()
    where.add_argument(
        "--workers",
        type=whole_number(1, MAX_LOCAL_WORKERS),
        metavar="N",
        help=f"{verb} on N single-threaded Dask worker processes started on this machine",
    )
    where.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"{verb} on the Dask cluster whose scheduler is at ADDRESS (e.g. tcp://host:8786)",
    )


def add_params_argument(fit) -> None:
    from ..parameter_sets import DEFAULT, NAMES

    fit.add_argument(
        "--params",
        metavar="NAME|MODEL",
        default=DEFAULT,
        help=f"the parameters: {' or '.join(NAMES)} (shipped sets), or a model file's "
        "(default %(default)s)",
    )


def add_scene_arguments(learning) -> None:
    learning.add_argument(
        "--val-scene",
        action="append",
        metavar="DATA[:FRAMES]",
        help="a scene held out for early stopping (cross-validated on its frames); repeat for "
        "several",
    )
    learning.add_argument(
        "--augment",
        metavar="KINDS",
        help="alter copies of the scored frames: all, photometric, geometric, or some of "
        "exposure,cast,saturation,highlights,shadows,pose,box,dropout",
    )
    learning.add_argument(
        "--augment-copies",
        type=whole_number(1, 16),
        default=1,
        metavar="N",
        help="altered copies per training frame (default %(default)s)",
    )
    add_seed(learning, "the augmentation")


def add_learning_arguments(learning) -> None:
    add_data_arguments(learning, "training frames, e.g. 0-7 (default: all)", many=True)
    from ..learn.config import CHECKPOINTS, FOLDS, LEARNING_RATE, SELECTIONS, STEPS

    learning.add_argument("--val-frames", help="validation frames for early stopping, e.g. 6-7")
    learning.add_argument(
        "--select",
        choices=SELECTIONS,
        default=SELECTIONS[0],
        help="how far to move from the start: cv (the default: the steps, or the start kept, "
        f"chosen by {FOLDS}-fold cross-validation of the training frames over "
        f"{','.join(map(str, CHECKPOINTS))} steps) or early-stop (the best step of one descent, "
        "validated every 10 steps; with --val-frames always)",
    )
    add_scene_arguments(learning)
    learning.add_argument(
        "--init",
        metavar="MODEL",
        help="start from this model's parameters (and its features, unless --features)",
    )
    learning.add_argument("--features", help=f"comma-separated subset of {','.join(FEATURES)}")
    learning.add_argument(
        "--steps",
        type=whole_number(1, MAX_STEPS),
        default=STEPS,
        help="at most this many steps (default %(default)s)",
    )
    learning.add_argument(
        "--batch-size",
        type=whole_number(1, MAX_BATCH_SIZE),
        default=LEARN_BATCH_SIZE,
        help="frames per step (default %(default)s)",
    )
    learning.add_argument(
        "--learning-rate",
        type=float,
        default=LEARNING_RATE,
        help="Adam's step size (default %(default)s)",
    )
    learning.add_argument(
        "--temperature",
        type=float,
        default=TEMPERATURE,
        help="softness of the labelling softmax (default %(default)s)",
    )
    learning.add_argument(
        "--l2",
        type=float,
        default=0.0,
        metavar="WEIGHT",
        help="pull the parameters towards their starting values: WEIGHT times their squared "
        "distance (unconstrained) is added to the loss (default 0)",
    )
    learning.add_argument(
        "--trust", action="store_true", help="also learn a trust exponent per feature"
    )
    learning.add_argument(
        "--freeze",
        metavar="NAMES",
        help="comma-separated parameters that keep their starting values, e.g. "
        "sigma_hue,sigma_achromatic (names as the printed table gives them)",
    )
    learning.add_argument("-o", "--output", required=True, metavar="MODEL")
    learning.add_argument("--force", action="store_true", help="overwrite MODEL and its curve")


def add_import_arguments(parser) -> None:
    """``jaxseg import``'s options (docs/own-frames.md)."""
    parser.add_argument("dest", metavar="DEST", help="the generic data set folder to write")
    parser.add_argument("--color", required=True, help="colour images: a folder or a glob")
    parser.add_argument("--depth", help="depth images registered to colour: a folder or a glob")
    parser.add_argument(
        "--depth-scale", type=float, help="metres per depth unit (0.001 for millimetre PNGs)"
    )
    parser.add_argument(
        "--intrinsics",
        metavar="FX,FY,CX,CY|FILE",
        help="four numbers, or a file: an MIT cam.info.txt, a ROS camera_info YAML or JSON (K), "
        "a 3x3 matrix (JSON or .npy), a BOP camera.json or scene_camera.json",
    )
    parser.add_argument(
        "--accept-implausible-depth",
        action="store_true",
        help="keep depth that looks wrong (a median far from the camera's distance to the bin, "
        "most points outside the bin box); the data set records it",
    )
    parser.add_argument(
        "--pair",
        choices=("stem", "order"),
        default="stem",
        help="pair colour and depth files by name (less color/rgb/depth) or by sorted order "
        "(default %(default)s)",
    )
    parser.add_argument(
        "--labels",
        metavar="PATTERN",
        help="label PNGs: labels/{frame}_{object}.png (one per object), or labels/{frame}.png "
        "(an instance PNG) with --label-names",
    )
    parser.add_argument(
        "--label-names",
        metavar="JSON",
        help='an instance PNG\'s values -> object names: inline (\'{"1": "cup"}\') or a file',
    )
    parser.add_argument(
        "--objects", help="the objects in the bin, comma-separated (default: those labelled)"
    )
    parser.add_argument(
        "--bin",
        metavar="JSON",
        help="the bin in one file: box (width, height, depth) and camera_in_bin or bin_in_camera",
    )
    parser.add_argument(
        "--bin-box",
        metavar="W,H,D|auto",
        help="the bin's inside width, height, depth in metres, or auto: estimated from the depth",
    )
    parser.add_argument(
        "--camera-pose",
        "--camera-in-bin",
        metavar="JSON",
        help="the camera's pose in the bin frame: one 4x4, or frame name -> 4x4",
    )
    parser.add_argument(
        "--bin-to-world",
        metavar="JSON|CAM_INFO",
        help="the bin's pose in the world (one 4x4, or frame name -> 4x4; or a cam.info.txt), "
        "with --camera-to-world",
    )
    parser.add_argument(
        "--camera-to-world",
        metavar="JSON|CAM_INFO",
        help="the camera's pose in the world (one 4x4, or frame name -> 4x4; or a cam.info.txt)",
    )
    parser.add_argument(
        "--bin-in-camera", metavar="JSON", help="the bin's pose in the camera frame (one 4x4)"
    )
    parser.add_argument(
        "--pose-is-estimate",
        action="store_true",
        help="the pose is only an estimate: refine it by ICP when the frames are read",
    )
    parser.add_argument("--name", help="the data set's name (default: DEST's)")
    parser.add_argument("--force", action="store_true", help="replace DEST's data set")


MAX_RESAMPLES = 100_000  # compare's bootstrap resamples at most


def add_compare_arguments(parser) -> None:
    """``jaxseg compare``'s arguments."""
    parser.add_argument("model_a", metavar="MODEL_A", help="the model compared against (A)")
    parser.add_argument("model_b", metavar="MODEL_B", help="the model compared (B): B - A")
    parser.add_argument(
        "data",
        nargs="+",
        metavar="DATA[:FRAMES]",
        help="labelled data sets (a folder, or a name under $JAXSEG_DATA); several are several "
        "scenes, resampled first, then their frames",
    )
    parser.add_argument(
        "--frames", help="the frames of every DATA (instead of DATA:FRAMES), e.g. 8-14"
    )
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--force", action="store_true", help="overwrite the JSON file")
    parser.add_argument(
        "--resamples",
        type=whole_number(100, MAX_RESAMPLES),
        default=2000,
        metavar="N",
        help="bootstrap resamples (default %(default)s)",
    )
    add_seed(parser, "the bootstrap")
    add_shelf_arguments(parser)
