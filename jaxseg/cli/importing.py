"""``jaxseg import``: a user's colour, depth, intrinsics, bin and labels -> a generic data set
(``jaxseg.io.importer.import_frames``)."""

from __future__ import annotations

from pathlib import Path

from ..checks import counted
from ..errors import JaxsegError
from ..files import parse_json
from .output import check_dataset_folder
from .parser import parse_names
from .progress import progress_bar, warn


def intrinsics_option(text: str | None):
    """``--intrinsics``: four numbers, or a camera file (``read_intrinsics``)."""
    from ..io.rig import parse_intrinsics_numbers, read_intrinsics

    if text is None:
        return None
    if Path(text).is_file() or "," not in text:
        return read_intrinsics(text)
    return parse_intrinsics_numbers(text, "--intrinsics")


POSE_OPTIONS = ("camera_pose", "bin_in_camera", "bin_to_world", "camera_to_world")


def bin_option(args):
    """``--bin``, or ``--bin-box`` (or ``auto``) with ``--camera-pose``, ``--bin-in-camera``
    or ``--bin-to-world`` with ``--camera-to-world``; None without a box."""
    from ..io.rig import parse_box_numbers, place_bin, read_bin_file

    poses = [name for name in POSE_OPTIONS if getattr(args, name)]
    if args.bin is not None:
        if args.bin_box or poses:
            raise JaxsegError("--bin holds the box and the pose: give it alone")
        placement = read_bin_file(args.bin)
        return placement._replace(
            pose_is_estimate=placement.pose_is_estimate or args.pose_is_estimate
        )
    if args.bin_box is None:
        if poses or args.pose_is_estimate:
            raise JaxsegError("a camera or bin pose needs --bin-box W,H,D (or auto)")
        return None
    world = {"bin_to_world", "camera_to_world"} & set(poses)
    if len(poses) - len(world) + bool(world) != 1 or len(world) == 1:
        raise JaxsegError(
            "--bin-box needs the camera's pose to the bin, one way: --camera-pose JSON (the "
            "camera in the bin frame), --bin-in-camera JSON (the bin in the camera frame), or "
            "--bin-to-world with --camera-to-world (JSON, or a cam.info.txt)"
        )
    auto = args.bin_box.strip().lower() == "auto"
    return place_bin(
        None if auto else parse_box_numbers(args.bin_box, "--bin-box"),
        camera_in_bin=args.camera_pose,
        bin_in_camera=args.bin_in_camera,
        bin_to_world=args.bin_to_world,
        camera_to_world=args.camera_to_world,
        pose_is_estimate=args.pose_is_estimate,
    )


def labels_option(args):
    """``--labels`` with ``--label-names``: inline JSON (``{"1": "cup"}``) or a JSON file."""
    from ..io.importer import Labels, label_values, read_label_values

    if args.labels is None:
        if args.label_names:
            raise JaxsegError("--label-names needs --labels PATTERN (the instance PNGs)")
        return None
    names = args.label_names
    if names is None:
        return Labels(args.labels, None)
    if names.lstrip().startswith("{"):
        return Labels(
            args.labels, label_values(parse_json(names, "--label-names"), "--label-names")
        )
    return Labels(args.labels, read_label_values(names))


def command_import(args) -> None:
    from ..io.importer import import_frames

    dest = Path(args.dest)
    check_dataset_folder(dest, args.force)
    options = {
        "intrinsics": intrinsics_option(args.intrinsics),
        "bin": bin_option(args),
        "labels": labels_option(args),
        "objects": parse_names(args.objects) or None,
    }
    with progress_bar(None, "importing", args.quiet) as step:
        imported = import_frames(
            dest,
            color=args.color,
            depth=args.depth,
            depth_scale=args.depth_scale,
            pairing=args.pair,
            name=args.name,
            overwrite=args.force,
            progress=step,
            accept_implausible_depth=args.accept_implausible_depth,
            **options,
        )
    for note in imported.notes:
        warn(note)
    labelled = f"{len(imported.labelled)} labelled" if imported.labelled else "none labelled"
    print(f"imported {counted(len(imported.frames), 'frame')} ({labelled}) -> {imported.folder}")
    if imported.labelled and len(imported.labelled) < len(imported.frames):
        print("  splits: labelled, unlabelled (e.g. jaxseg fit DEST --frames labelled)")
