"""Plays a user's own files for docs/own-frames.md: frames of apc2016-mit-binB written as plain
colour PNGs, 16-bit millimetre depth PNGs, a camera_info-style intrinsics JSON, one label PNG per
object per frame, the camera's pose in the bin frame per frame, and the bin's measured box.

    python experiments/make_own_frames_example.py OUT [--frames 0-14]

Writes OUT/color/, OUT/depth/, OUT/labels/, OUT/camera_info.json, OUT/camera_poses.json (the
camera's pose in the bin frame per frame) and OUT/bin.json (the bin's measured width, height and
depth in metres with those poses), then prints the ``jaxseg import`` command.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import jaxseg
from jaxseg.files import write_png, write_text

DATA = "apc2016-mit-binB"


def user_files(frames, out: Path) -> str:
    """Write the frames as a user would have them; returns the box as "width,height,depth"."""
    for folder in ("color", "depth", "labels"):
        (out / folder).mkdir(parents=True, exist_ok=True)
    box = frames[0].bin_box
    # the measured box's bin frame: origin in the middle of the opening's bottom edge
    shift = np.eye(4)
    shift[1, 3], shift[2, 3] = -(box.left + box.right) / 2, -box.floor
    poses = {}
    for frame in frames:
        write_png(out / "color" / f"{frame.name}.png", frame.color)
        millimetres = np.where(np.isfinite(frame.depth), np.round(frame.depth * 1000), 0)
        write_png(out / "depth" / f"{frame.name}.png", millimetres.astype(np.uint16))
        for obj, mask in (frame.masks or {}).items():
            if mask.any():
                write_png(out / "labels" / f"{frame.name}_{obj}.png", mask.astype(np.uint8) * 255)
        poses[frame.name] = (shift @ frame.bin_from_camera).tolist()
    K = frames[0].intrinsics
    camera_info = {
        "width": frames[0].shape[1],
        "height": frames[0].shape[0],
        "K": K.ravel().tolist(),
    }
    write_text(out / "camera_info.json", json.dumps(camera_info, indent=1))
    write_text(out / "camera_poses.json", json.dumps(poses, indent=1))
    sizes = [
        round(value, 3) for value in (box.left - box.right, box.ceiling - box.floor, box.depth)
    ]
    measured = dict(zip(("width", "height", "depth"), sizes))
    write_text(out / "bin.json", json.dumps({"box": measured, "camera_in_bin": poses}, indent=1))
    return ",".join(map(str, sizes))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("output", type=Path)
    parser.add_argument("--frames", default="0-14")
    args = parser.parse_args()
    data = jaxseg.open_dataset(DATA)
    indices = jaxseg.select_frames(data, args.frames)
    sizes = user_files([data[i] for i in indices], args.output)
    out = args.output
    print(f"{len(indices)} frames of {DATA} as a user's files -> {out}/")
    print(
        f"jaxseg import own-data --color {out}/color --depth {out}/depth --depth-scale 0.001 "
        f"--intrinsics {out}/camera_info.json --labels '{out}/labels/{{frame}}_{{object}}.png' "
        f"--bin {out}/bin.json  (or --bin-box {sizes} --camera-pose {out}/camera_poses.json)"
    )


if __name__ == "__main__":
    main()
