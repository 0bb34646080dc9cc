"""The figures behind the depth plausibility thresholds (``jaxseg.checks``): on every third
frame of the real MIT-Princeton scenes, the share of depth points within 10 cm of the bin box
and the median depth over the camera's distance to the box, for the depth and pose as given,
for depth 8x and 10x too deep (MIT's bit rotation read as plain numbers; millimetres with a
scale of 0.01) and for the pose given the other way round.

    python experiments/depth_plausibility.py [SCENE ...]

Prints one line per frame and case, then each case's range.
"""

from __future__ import annotations

import argparse

import numpy as np

import jaxseg
from jaxseg.checks import depth_in_box

SCENES = ("apc2016-mit-binB", "apc2016-mit-pencilcup")


def cases(frame):
    """(name, depth, bin_from_camera) of the frame as given and as a user might get it wrong."""
    pose = frame.bin_from_camera
    return [
        ("as given", frame.depth, pose),
        ("depth x8", frame.depth * 8, pose),
        ("depth x10", frame.depth * 10, pose),
        ("inverse pose", frame.depth, np.linalg.inv(pose)),
    ]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="*", default=SCENES)
    args = parser.parse_args()
    ranges: dict[str, list[tuple[float, float]]] = {}
    for scene in args.scenes:
        data = jaxseg.open_dataset(scene)
        for index in range(0, len(data), 3):
            frame = data[index]
            for name, depth, pose in cases(frame):
                share, distance = depth_in_box(depth, frame.intrinsics, pose, frame.bin_box)
                ratio = float(np.nanmedian(depth)) / distance
                ranges.setdefault(name, []).append((share, ratio))
                print(
                    f"{scene} {frame.name} {name:12}: {share:4.0%} in the box, ratio {ratio:5.2f}"
                )
    for name, figures in ranges.items():
        shares, ratios = zip(*figures)
        print(
            f"{name:12}: in the box {min(shares):.0%}-{max(shares):.0%}, median depth / "
            f"distance {min(ratios):.2f}-{max(ratios):.2f}"
        )


if __name__ == "__main__":
    main()
