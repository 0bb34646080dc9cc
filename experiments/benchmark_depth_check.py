"""Times the depth plausibility check (``jaxseg.checks.check_depth_plausible``) that every
generic frame read and every imported depth image pass through, on frame 0 of binB.

    python experiments/benchmark_depth_check.py [--repeats 200]

Prints milliseconds per 640x480 frame and the load average beside it.
"""

from __future__ import annotations

import argparse
import os
import time

import jaxseg
from jaxseg.checks import check_depth_plausible


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=200)
    args = parser.parse_args()
    frame = jaxseg.open_dataset("apc2016-mit-binB")[0]
    geometry = {
        "intrinsics": frame.intrinsics,
        "bin_from_camera": frame.bin_from_camera,
        "box": frame.bin_box,
    }
    for _ in range(3):
        check_depth_plausible(frame.depth, "warm-up", **geometry)
    start = time.perf_counter()
    for _ in range(args.repeats):
        check_depth_plausible(frame.depth, "timed", **geometry)
    milliseconds = (time.perf_counter() - start) / args.repeats * 1000
    print(
        f"check_depth_plausible: {milliseconds:.2f} ms per {frame.shape[1]}x{frame.shape[0]} "
        f"frame (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)"
    )


if __name__ == "__main__":
    main()
