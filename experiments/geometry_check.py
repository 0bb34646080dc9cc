"""Geometry before/after check: the feature codes, bin mask and crop of every frame of the two
real MIT scenes (a SHA-256 each), the shelf stage's bin poses, boxes and ICP corrections (the
bytes of their float64 numbers), and the features stage's time on binB (the median of
``--repeats`` passes over its frames; with ``--shelf``, pencilcup's shelf stage's too).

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


def features_seconds(repeats: int) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds of ``compute_features`` over all of binB's frames, per repeat."""
    frames = list(jaxseg.open_dataset(SCENES[0]))
    jaxseg.compute_features(frames[0])  # warm caches
    walls, cpus = [], []
    for _ in range(repeats):
        start, cpu = time.perf_counter(), time.process_time()
        for frame in frames:
            jaxseg.compute_features(frame)
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return walls, cpus


def shelf_seconds(repeats: int) -> tuple[list[float], list[float]]:
    """Wall and CPU seconds of pencilcup's shelf stage (reading, box fit, ICP), per repeat after
    a first one that compiles the ICP solver."""
    walls, cpus = [], []
    for _ in range(repeats + 1):
        start, cpu = time.perf_counter(), time.process_time()
        jaxseg.open_dataset(SCENES[1]).shelf_report
        walls.append(time.perf_counter() - start)
        cpus.append(time.process_time() - cpu)
    return walls[1:], cpus[1:]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="write the fingerprints and times to this JSON file")
    parser.add_argument("--compare", help="compare the fingerprints with this JSON file")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--time-only", action="store_true", help="no fingerprints")
    parser.add_argument("--shelf", action="store_true", help="time the shelf stage too")
    args = parser.parse_args()
    prints = {} if args.time_only else fingerprints()
    times, cpus = features_seconds(args.repeats)
    load = os.getloadavg()
    print(
        f"features of binB's 15 frames: median {1000 * np.median(times):.1f} ms wall "
        f"(min {1000 * min(times):.1f}), {1000 * np.median(cpus):.1f} ms CPU, over "
        f"{args.repeats} passes (load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f})"
    )
    if args.shelf:
        walls, cpus = shelf_seconds(args.repeats)
        print(
            f"pencilcup's shelf stage: median {np.median(walls):.2f} s wall, "
            f"{np.median(cpus):.2f} s CPU over {args.repeats} runs (load average "
            f"{os.getloadavg()[0]:.2f})"
        )
    if args.out:
        with open(args.out, "w") as file:
            record = {"fingerprints": prints, "seconds": times, "cpu_seconds": cpus}
            json.dump(record, file, indent=1)
    if args.compare:
        with open(args.compare) as file:
            old = json.load(file)["fingerprints"]
        changed = sorted(k for k in old.keys() | prints.keys() if old.get(k) != prints.get(k))
        print(f"{len(prints)} fingerprints, {len(changed)} changed: {changed}")
        return 1 if changed else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
