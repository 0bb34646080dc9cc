"""A frame's trip after the dense stage, step by step, with the file sets `jaxseg segment` can
write: reading, host post-processing, making the files (``jaxseg.runs.frame_files``) and
writing them (``write_frame``), each in ms per frame and in blurs (one cv2 5-channel 31 x 31
Gaussian blur of 640 x 480 float32, timed in the same run).

    python experiments/profile_frame_files.py [--repeats 5] [--json OUT]

apc2016-mit-binB: a model fitted on frames 0-7, frames 8-14 timed; medians over the repeats of
the per-frame mean. Prints the load average: on a busy machine the figures are high.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import tempfile
import time
from pathlib import Path

SOURCE = "apc2016-mit-binB"
FILE_SETS = {  # label -> FileOptions fields
    "masks per object + overlay (0.1.0's files)": {"masks": "objects"},
    "masks per object + label image + overlay (default)": {"masks": "both"},
    "label image + overlay": {"masks": "labels"},
    "label image only (--masks labels --no-overlay)": {"masks": "labels", "overlay": False},
}


def blur_ms(repeats: int) -> float:
    """One cv2 5-channel 31 x 31 Gaussian blur of 640 x 480 float32, median ms."""
    import cv2
    import numpy as np

    image = np.random.default_rng(0).random((480, 640, 5), np.float32)
    times = []
    for _ in range(max(repeats, 5) * 4):
        start = time.perf_counter()
        cv2.GaussianBlur(image, (31, 31), 4.0, borderType=cv2.BORDER_REFLECT_101)
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times)


def per_frame_ms(work, items, repeats: int) -> float:
    """Median over ``repeats`` of the mean ms of ``work(item)`` over ``items``."""
    rounds = []
    for _ in range(repeats):
        start = time.perf_counter()
        for item in items:
            work(item)
        rounds.append((time.perf_counter() - start) / len(items))
    return 1000 * statistics.median(rounds)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", type=Path, help="write the figures here too")
    args = parser.parse_args()

    import jaxseg
    from jaxseg import runs
    from jaxseg.segments.shapes import segment_frame
    from jaxseg.viz.overlay import object_colors

    dataset = jaxseg.open_dataset(SOURCE)
    train = jaxseg.prepare([dataset[i] for i in range(8)])
    model = jaxseg.fit_model(train.frames, train.features)
    test = jaxseg.prepare([dataset[i] for i in range(8, 15)])
    segmenter = jaxseg.Segmenter(model)
    candidates = [frame.candidates for frame in test.frames]
    results = segmenter.segment(test.features, candidates)
    posteriors = list(segmenter.posteriors(test.features, candidates))
    settings = {"code_sha256": "x", "model_sha256": "y"}
    colors = object_colors(model.objects)
    pairs = list(zip(test.frames, results, strict=True))

    def post_process(entry):
        index, posterior, smoothed = entry
        names = candidates[index]
        sizes = [None] + [model.size_stats(name) for name in names]
        feats = test.features[index]
        segment_frame(posterior, smoothed, feats.bin_mask, sizes, segmenter.smooth)

    rows = {"blur (the unit)": blur_ms(args.repeats)}
    rows["read a frame (colour, depth, labels)"] = per_frame_ms(
        lambda index: dataset[index], range(8, 15), args.repeats
    )
    rows["host post-processing (segment_frame)"] = per_frame_ms(
        post_process, posteriors, args.repeats
    )
    with tempfile.TemporaryDirectory(prefix="jaxseg-files-") as folder:
        for label, fields in FILE_SETS.items():
            options = runs.FileOptions(settings, colors, objects=model.objects, **fields)
            made = {}

            def make(pair, options=options, made=made):
                made[pair[0].name] = runs.frame_files(pair[0], pair[1], options)

            rows[f"make: {label}"] = per_frame_ms(make, pairs, args.repeats)
            rows[f"write: {label}"] = per_frame_ms(
                lambda name, made=made: runs.write_frame(Path(folder), name, made[name]),
                list(made),
                args.repeats,
            )
            sizes = [sum(len(data) for data in files.values()) for files in made.values()]
            rows[f"kB a frame: {label}"] = statistics.mean(sizes) / 1000
    load = os.getloadavg()
    unit = rows["blur (the unit)"]
    print(f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}; {SOURCE} frames 8-14")
    print(f"{'step':<72} {'ms':>8} {'blurs':>6}")
    for name, value in rows.items():
        if name.startswith("kB"):
            print(f"{name:<72} {value:8.0f}")
        else:
            print(f"{name:<72} {value:8.2f} {value / unit:6.2f}")
    if args.json:
        args.json.write_text(json.dumps({"load_average": load, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
