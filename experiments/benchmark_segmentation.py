"""Segmentation speed per frame on a real scene, by stage (medians of repeated runs).

    python experiments/benchmark_segmentation.py [DATA] [--train 0-7] [--test 8-14] [--repeats 7]

Prints: feature extraction, canvas building, the JAX dense stage (posteriors + blur), the host
stage (labelling, selection, hull, shrink, greedy) and the whole pipeline as ``evaluate``
times it (all targets of a frame, after compilation, excluding reading and features).
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import harness
import numpy as np

import jaxseg
from jaxseg.console import whole_number
from jaxseg.constants import MAX_REPEATS
from jaxseg.pipeline import build_canvas, canvas_shape
from jaxseg.segments.shapes import segment_frame


def median_ms(function, repeats: int, per: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return 1000 * statistics.median(times) / per


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", default="apc2016-mit-binB")
    parser.add_argument("--train", default="0-7")
    parser.add_argument("--test", default="8-14")
    parser.add_argument("--repeats", type=whole_number(1, MAX_REPEATS), default=7)
    parser.add_argument("--batch-size", type=whole_number(1), default=jaxseg.pipeline.BATCH_SIZE)
    args = parser.parse_args()

    dataset = jaxseg.open_dataset(args.data)

    def frames(selection):
        return [dataset[i] for i in jaxseg.select_frames(dataset, selection)]

    train, test = jaxseg.prepare(frames(args.train)), jaxseg.prepare(frames(args.test))
    model = jaxseg.fit_model(train.frames, train.features)
    segmenter = jaxseg.Segmenter(model, batch_size=args.batch_size)
    features, candidates = test.features, [frame.candidates for frame in test.frames]
    n = len(features)
    segmenter.warm_up(features, candidates)

    rows = [model.rows(names) for names in candidates]

    def canvases():
        return [
            build_canvas([f], [r], canvas_shape(f.bin_mask.shape)) for f, r in zip(features, rows)
        ]

    built = canvases()
    outputs = list(segmenter.posteriors(features, candidates))

    def host():
        for index, posterior, smoothed in outputs:
            sizes = [None] + [model.size_stats(name) for name in candidates[index]]
            segment_frame(posterior, smoothed, features[index].bin_mask, sizes, segmenter.smooth)

    def dense():
        for canvas in built:
            np.asarray(segmenter._dispatch(canvas)[1])

    print(
        f"{args.data} frames {args.test}: {n} frames, {len(candidates[0])} objects + shelf, "
        f"XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}"
    )
    print(f"features          {1000 * test.feature_seconds_per_frame:7.1f} ms/frame")
    print(f"canvas building   {median_ms(canvases, args.repeats, n):7.1f} ms/frame")
    print(f"dense (JAX)       {median_ms(dense, args.repeats, n):7.1f} ms/frame")
    print(f"host (OpenCV)     {median_ms(host, args.repeats, n):7.1f} ms/frame")
    total = median_ms(lambda: segmenter.segment(features, candidates), args.repeats, n)
    print(f"whole pipeline    {total:7.1f} ms/frame (batch size {args.batch_size})")


if __name__ == "__main__":
    harness.run(main)
