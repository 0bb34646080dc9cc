"""``jaxseg import``: a user's colour, depth, intrinsics, bin and labels -> a generic data set
(``jaxseg.io.importer.import_frames``)."""

from __future__ import annotations

from pathlib import Path

from ..checks import counted
from ..errors import JaxsegError
from .output import check_dataset_folder
from .parser import parse_names
from .progress import progress_bar, warn


def intrinsics_option(text: str | None):
    """``--intrinsics``: four numbers, or a JSON file (``read_intrinsics``)."""
    from ..io.rig import parse_intrinsics_numbers, read_intrinsics

    if text is None:
        return None
    if Path(text).is_file() or "," not in text:
        return read_intrinsics(text)
    return parse_intrinsics_numbers(text, "--intrinsics")


def bin_option(args):
    """``--bin``, or ``--bin-box`` with ``--camera-pose`` or ``--bin-in-camera``; None without a
    box."""
    from ..io.rig import parse_box_numbers, place_bin, read_bin_file

    poses = args.camera_pose or args.bin_in_camera
    if args.bin is not None:
        if args.bin_box or poses:
            raise JaxsegError("--bin holds the box and the pose: give it alone")
        placement = read_bin_file(args.bin)
        return placement._replace(
            pose_is_estimate=placement.pose_is_estimate or args.pose_is_estimate
        )
    if args.bin_box is None:
        if poses or args.pose_is_estimate:
            raise JaxsegError("a camera or bin pose needs --bin-box W,H,D (the bin's size)")
        return None
    if args.camera_pose and args.bin_in_camera:
        raise JaxsegError("give --camera-pose or --bin-in-camera, not both")
    if not poses:
        raise JaxsegError(
            "--bin-box needs the camera's pose to the bin: --camera-pose JSON (the camera in "
            "the bin frame) or --bin-in-camera JSON (the bin in the camera frame)"
        )
    return place_bin(
        parse_box_numbers(args.bin_box, "--bin-box"),
        camera_in_bin=args.camera_pose,
        bin_in_camera=args.bin_in_camera,
        pose_is_estimate=args.pose_is_estimate,
    )


def labels_option(args):
    from ..io.importer import Labels, read_label_values

    if args.labels is None:
        if args.label_names:
            raise JaxsegError("--label-names needs --labels PATTERN (the instance PNGs)")
        return None
    values = read_label_values(args.label_names) if args.label_names else None
    return Labels(args.labels, values)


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
            **options,
        )
    for note in imported.notes:
        warn(note)
    labelled = f"{len(imported.labelled)} labelled" if imported.labelled else "none labelled"
    print(f"imported {counted(len(imported.frames), 'frame')} ({labelled}) -> {imported.folder}")
    if imported.labelled and len(imported.labelled) < len(imported.frames):
        print("  splits: labelled, unlabelled (e.g. jaxseg fit DEST --frames labelled)")
