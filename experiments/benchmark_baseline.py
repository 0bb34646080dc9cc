"""Baseline on the synthetic warehouse benchmark: fit on lab-train, score lab-test and venue-test.

    python experiments/benchmark_baseline.py [--seed 0] [--frames-per-split 100,50,50]
        [--size 640x480] [--relit] [--data DIR] [--json FILE] [--grid FILE] [--force]

Renders the benchmark in memory (``jaxseg.synthetic.generate_benchmark``, the frames that
``jaxseg benchmark`` writes), or reads one written to DIR (``--data``, the generic format). Fits
the paper's configuration with all six features and with colour and edge only on lab-train and
prints, for lab-test and venue-test: mean P, mean R and F0.5 of the means (SPEC section 5), the
lab -> venue drop, the fraction of bin pixels that are black, white or clipped, and a table per
object. ``--relit`` also scores lab-test's own scenes rendered under the venue light (same bins,
objects and views: only the light differs), which separates the light's effect from the
sampling of scenes. ``--json`` also writes all of it; ``--grid`` writes a PNG of example frames
of both regimes: colour, the true masks, the paper configuration's segments (true outlines in
white).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import harness
import numpy as np
from tqdm import tqdm

import jaxseg
from jaxseg.checks import check_png_name
from jaxseg.console import check_new_file, whole_number
from jaxseg.constants import MAX_SEED
from jaxseg.errors import JaxsegError
from jaxseg.features import BLACK, WHITE
from jaxseg.files import write_png
from jaxseg.synthetic import benchmark
from jaxseg.viz.overlay import overlay_image

CONFIGS = {"all six features": jaxseg.FEATURES, "colour and edge": ("color", "edge")}
TESTS = ("lab-test", "venue-test")
RELIT = "lab-test-as-venue"


def load_splits(args) -> dict[str, list[jaxseg.Frame]]:
    if args.data is None:
        sizes = benchmark.parse_split_sizes(args.frames_per_split)
        shape = benchmark.parse_image_size(args.size)
        splits = benchmark.generate_benchmark(seed=args.seed, frames_per_split=sizes, shape=shape)
        if args.relit:
            splits[RELIT] = benchmark.generate_split(
                "lab-test", sizes["lab-test"], seed=args.seed, shape=shape, lighting="venue"
            )
            sizes[RELIT] = sizes["lab-test"]
        return {
            split: list(tqdm(frames, total=sizes[split], desc=split, leave=False))
            for split, frames in splits.items()
        }
    if args.relit:
        raise jaxseg.JaxsegError("--relit renders scenes: it does not go with --data")
    dataset = jaxseg.open_dataset(args.data)
    splits = getattr(dataset, "splits", {})
    missing = [split for split in benchmark.SPLITS if split not in splits]
    if missing:
        raise jaxseg.DataError(f"{args.data} has no split {missing[0]!r}: not a benchmark")
    index = {name: i for i, name in enumerate(dataset.frame_names)}
    return {split: [dataset[index[name]] for name in splits[split]] for split in benchmark.SPLITS}


def pixel_statistics(prepared: jaxseg.Prepared) -> dict[str, float]:
    """Fractions of bin pixels coded black / white, and with a clipped (255) channel."""
    black = white = clipped = total = 0
    for frame, features in zip(prepared.frames, prepared.features):
        inside = features.bin_mask
        colour = features.feature("color")[inside]
        black += int(np.sum(colour == BLACK))
        white += int(np.sum(colour == WHITE))
        clipped += int(np.sum(features.crop_image(frame.color)[inside].max(axis=1) == 255))
        total += int(inside.sum())
    return {"black": black / total, "white": white / total, "clipped": clipped / total}


def object_cell(summary) -> str:
    if summary is None:
        return f"{'-':<18}"
    return f"{summary.f05:.3f} ({summary.precision:.2f}/{summary.recall:.2f})"


def picture_grid(evaluations, prepared, count: int = 4) -> np.ndarray:
    """Rows per regime: colour, true masks, segments of the paper configuration (half size)."""
    blocks = []
    for split in TESTS:
        frames = prepared[split].frames
        chosen = sorted(range(len(frames)), key=lambda i: -len(frames[i].candidates))[:count]
        columns = []
        for i in sorted(chosen):
            frame, result = frames[i], evaluations[split].results[i]
            columns.append(
                np.concatenate(
                    [
                        frame.color,
                        overlay_image(frame.color, frame.masks),
                        overlay_image(frame.color, result.full_masks(), frame.masks),
                    ]
                )
            )
        block = np.concatenate(columns, axis=1)
        header = np.full((60, block.shape[1], 3), 255, np.uint8)
        title = f"{split}: colour / true masks / segments (paper configuration, trained on lab)"
        cv2.putText(header, title, (12, 44), cv2.FONT_HERSHEY_SIMPLEX, 1.4, (0, 0, 0), 3)
        blocks += [header, block]
    grid = np.concatenate(blocks)
    return cv2.resize(grid, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=whole_number(0, MAX_SEED), default=0)
    parser.add_argument("--frames-per-split", default="100,50,50")
    parser.add_argument("--size", default="640x480")
    parser.add_argument("--relit", action="store_true", help="also lab-test under venue light")
    parser.add_argument("--data", help="a benchmark written by `jaxseg benchmark`")
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--grid", metavar="FILE", help="PNG of example frames")
    parser.add_argument("--force", action="store_true", help="overwrite FILEs")
    args = parser.parse_args()
    for path in (args.json, args.grid):
        if path:
            check_new_file(Path(path), args.force)
    if args.json and args.grid and Path(args.json).resolve() == Path(args.grid).resolve():
        raise JaxsegError("--json and --grid name the same file")
    if args.grid:
        try:
            check_png_name(args.grid)
        except JaxsegError as error:
            parser.error(str(error))

    start = time.perf_counter()
    splits = load_splits(args)
    seconds = time.perf_counter() - start
    print(
        f"benchmark: {', '.join(f'{s} {len(f)}' for s, f in splits.items())} frames "
        f"({'read' if args.data else 'rendered'} in {seconds:.0f} s)"
    )
    prepared = {split: jaxseg.prepare(frames) for split, frames in splits.items()}
    report = {"seed": args.seed, "data": args.data, "load_seconds": seconds, "pixels": {}}
    for split in prepared:
        report["pixels"][split] = pixel_statistics(prepared[split])
        stats = report["pixels"][split]
        print(
            f"  {split:<17} bin pixels: black {stats['black']:.3f}, white {stats['white']:.3f}, "
            f"a clipped channel {stats['clipped']:.3f}"
        )
    train = prepared["lab-train"]
    report["configs"] = {}
    kept = None
    for config, features in CONFIGS.items():
        model = jaxseg.fit_model(train.frames, train.features, use_features=features)
        tests = [split for split in (*TESTS, RELIT) if split in prepared]
        evaluations = {split: jaxseg.evaluate(model, prepared[split]) for split in tests}
        kept = kept or evaluations
        report["configs"][config] = {
            split: evaluation.summary._asdict()
            | {"objects": {k: v._asdict() for k, v in evaluation.per_object.items()}}
            for split, evaluation in evaluations.items()
        }
        print(f"\n{config} (fit on lab-train, paper configuration):")
        print(f"  {'split':<17} {'mean P':>7} {'mean R':>7} {'F0.5':>6} {'pairs':>6}")
        for split, evaluation in evaluations.items():
            p, r, f, n = evaluation.summary
            print(f"  {split:<17} {p:7.3f} {r:7.3f} {f:6.3f} {n:6d}")
        for split in tests[1:]:
            drop = evaluations["lab-test"].summary.f05 - evaluations[split].summary.f05
            print(f"  F0.5 drop lab-test -> {split}: {drop:.3f}")
        print(f"\n  per object, F0.5 (mean P / mean R): {' | '.join(tests)}")
        for name in sorted(set().union(*(e.per_object for e in evaluations.values()))):
            cells = [
                object_cell(evaluation.per_object.get(name)) for evaluation in evaluations.values()
            ]
            print(f"  {name:<42} {' | '.join(cells)}")
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1))
    if args.grid:
        write_png(args.grid, picture_grid(kept, prepared))
        print(f"\npicture grid -> {args.grid}")


if __name__ == "__main__":
    harness.run(main)
