"""Geometry before/after check: the feature codes, bin mask and crop of every frame of the two
real MIT scenes (a SHA-256 each), the shelf stage's bin poses, boxes and ICP corrections (the
bytes of their float64 numbers), and the features stage's time on binB (the median of
``--repeats`` passes over its frames).

    python experiments/geometry_check.py --out before.json      # on the old code
    python experiments/geometry_check.py --compare before.json  # on the new: exit 1 on a change
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time

import numpy as np

import jaxseg

SCENES = ("apc2016-mit-binB", "apc2016-mit-pencilcup")


def fingerprints() -> dict[str, str]:
    """Per scene and frame, the SHA-256 of its feature codes, bin mask and crop; per scene, of its
    bin pose, its box and its ICP correction (with the report's counts)."""
    result = {}
    for scene in SCENES:
        dataset = jaxseg.open_dataset(scene)
        frames = list(dataset)
        first = frames[0]
        pose = np.ascontiguousarray(first.bin_from_camera, np.float64).tobytes()
        box = np.asarray(tuple(first.bin_box), np.float64).tobytes()
        result[f"{scene}/pose"] = hashlib.sha256(pose).hexdigest()
        result[f"{scene}/box"] = hashlib.sha256(box).hexdigest()
        report = dataset.shelf_report
        if report is not None:  # the ICP correction, and its report less the float residuals
            numbers = np.asarray(report.correction, np.float64).tobytes()
            counts = report.report._replace(residual_before_mm=0.0, residual_after_mm=0.0)
            result[f"{scene}/icp"] = hashlib.sha256(numbers + repr(counts).encode()).hexdigest()
        for frame in frames:
            features = jaxseg.compute_features(frame)
            digest = hashlib.sha256(np.ascontiguousarray(features.codes).tobytes())
            digest.update(np.ascontiguousarray(features.bin_mask).tobytes())
            digest.update(repr(features.crop).encode())
            result[f"{scene}/{frame.name}"] = digest.hexdigest()
    return result


def features_seconds(repeats: int) -> list[float]:
    """Seconds of ``compute_features`` over all of binB's frames, once per repeat."""
    frames = list(jaxseg.open_dataset(SCENES[0]))
    jaxseg.compute_features(frames[0])  # warm caches
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for frame in frames:
            jaxseg.compute_features(frame)
        times.append(time.perf_counter() - start)
    return times


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the fingerprints and times to this JSON file")
    parser.add_argument("--compare", help="compare the fingerprints with this JSON file")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    prints = fingerprints()
    times = features_seconds(args.repeats)
    load = os.getloadavg()
    print(
        f"features of binB's {15} frames: median {1000 * np.median(times):.1f} ms, "
        f"min {1000 * min(times):.1f} ms over {args.repeats} passes "
        f"(load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})"
    )
    if args.out:
        with open(args.out, "w") as file:
            json.dump({"fingerprints": prints, "seconds": times}, file, indent=1)
    if args.compare:
        with open(args.compare) as file:
            old = json.load(file)["fingerprints"]
        changed = sorted(k for k in old.keys() | prints.keys() if old.get(k) != prints.get(k))
        print(f"{len(prints)} fingerprints, {len(changed)} changed: {changed}")
        return 1 if changed else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
