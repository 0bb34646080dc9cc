"""Where a frame's time goes: every stage and sub-step of reading, features, segmentation and
writing, on real frames, optionally side by side with another checkout of jaxseg.

    python experiments/profile_segmentation.py [DATA] [--train 0-7] [--test 8-14] [--repeats 7]
        [--baseline-repo PATH] [--out DIR]

Each jaxseg (this checkout, and the one at ``--baseline-repo``, run with its own ``.venv``)
runs in a worker process; the parent asks them for one round of every stage in turn, so the
two are measured interleaved on the same machine. Figures are medians over the rounds, in ms
per frame (all targets of a frame). Writes ``profile.json`` and ``profile.md`` to ``--out``
(default experiments/results/benchmark).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import provenance

HERE = Path(__file__).resolve()


ROWS = {  # key: label; sub-steps are indented
    "read": "read a frame (colour, depth, labels)",
    "read.color": "  colour PNG",
    "read.depth": "  depth PNG",
    "features": "features (all six)",
    "features.crop": "  bin mask and crop",
    "features.geometry": "  back-projection (into the bin frame)",
    "features.color": "  color",
    "features.edge": "  edge",
    "features.miss3d": "  miss3d",
    "features.dist2shelf": "  dist2shelf",
    "features.height3d": "  height3d",
    "features.height2d": "  height2d",
    "canvas": "canvas building",
    "dense": "dense stage (JAX: tables, lookups, blur)",
    "dense.tables": "  table folding",
    "dense.lookups": "  per-pixel lookups (Bayes)",
    "dense.blur": "  posterior smoothing",
    "host": "host post-processing",
    "host.labelling": "  labelling",
    "host.selection": "  selection",
    "host.hull": "  hull",
    "host.shrinking": "  shrinking (lowering)",
    "host.greedy": "  greedy (re-smoothing)",
    "write": "writing",
    "write.masks": "  mask PNGs",
    "write.overlay": "  overlay (drawing and PNG)",
    "segment": "segmentation, all targets (evaluate's seconds_per_frame)",
    "segment.batch": "  the same, all test frames in one batch",
    "all": "end to end: read + features + segmentation + writing",
}


# ---------------------------------------------------------------- the worker (any jaxseg)


def worker(args) -> None:
    """Answer each line "round" on stdin with one JSON line of stage seconds per frame."""
    import cv2
    import jax
    import numpy as np

    import jaxseg
    from jaxseg import features as F
    from jaxseg import pipeline
    from jaxseg.core import posterior
    from jaxseg.files import read_image, write_png
    from jaxseg.segments import shapes as segment
    from jaxseg.viz.overlay import overlay_image

    dataset = jaxseg.open_dataset(args.data)
    scene = dataset.scene if hasattr(dataset, "scene") else dataset

    def frames(selection):
        return [dataset[i] for i in jaxseg.select_frames(dataset, selection)]

    train = jaxseg.prepare(frames(args.train))
    model = jaxseg.fit_model(train.frames, train.features)
    test_indices = list(jaxseg.select_frames(dataset, args.test))
    test = jaxseg.prepare([dataset[i] for i in test_indices])
    segmenter = jaxseg.Segmenter(model)
    feats, cands = test.features, [f.candidates for f in test.frames]
    segmenter.warm_up(feats, cands)
    n = len(feats)
    batched = jaxseg.Segmenter(model, batch_size=n)
    batched.warm_up(feats, cands)
    rows = [model.rows(names) for names in cands]
    step = [pipeline.SEGMENT_CANVAS_STEP] if hasattr(pipeline, "SEGMENT_CANVAS_STEP") else []
    canvases = [
        pipeline.build_canvas([f], [r], pipeline.canvas_shape(f.bin_mask.shape, *step))
        for f, r in zip(feats, rows)
    ]
    params, counts, weights = model.params, segmenter.counts, segmenter.weights

    @jax.jit
    def tables_only(canvas):
        is_shelf = jax.numpy.arange(counts.shape[0]) == model.shelf_row
        tables = posterior.likelihood_tables(params, counts, is_shelf)[canvas.candidates]
        return posterior.batch_joint_tables(params, tables, weights, canvas.candidate_valid)

    lookups = jax.jit(
        lambda canvas: posterior.canvas_posteriors(params, counts, model.shelf_row, weights, canvas)
    )
    sigma = segmenter.sigma
    blur = jax.jit(lambda p: posterior.smooth(p, sigma))
    raw = [lookups(c) for c in canvases]
    for c, p in zip(canvases, raw):
        jax.block_until_ready((tables_only(c), blur(p)))
    outputs = list(segmenter.posteriors(feats, cands))
    geometry = [F.geometry_images(f) for f in test.frames]
    names = [scene.frame_names[i] if hasattr(scene, "frame_names") else None for i in test_indices]
    path = Path(getattr(scene, "path", "."))
    out = Path(tempfile.mkdtemp(prefix="jaxseg-profile-"))
    results = segmenter.segment(feats, cands)

    # host sub-steps: time spent inside these functions while segment_frame runs
    spent = defaultdict(float)
    host_steps = {
        "host.labelling": [(segment, "label_pixels"), (segment, "beats_others")],
        "host.selection": [(segment, "select_region")],
        "host.hull": [(segment, "convex_hull")],
        "host.shrinking": [(segment._Posteriors, "lower")],
        "host.greedy": [(segment._Posteriors, "keep_inside")],
    }

    def timed(key, function):
        def wrapper(*a, **k):
            start = time.perf_counter()
            try:
                return function(*a, **k)
            finally:
                spent[key] += time.perf_counter() - start

        return wrapper

    originals = {}
    for key, places in host_steps.items():
        for owner, name in places:
            if hasattr(owner, name):
                originals[owner, name] = getattr(owner, name)

    def stage(function):
        start, cpu = time.perf_counter(), time.process_time()
        function()
        return (time.perf_counter() - start) / n, (time.process_time() - cpu) / n

    def block(x):
        jax.block_until_ready(x)

    def host_round():
        spent.clear()
        cpu = time.process_time()
        for (owner, name), function in originals.items():
            key = next(k for k, places in host_steps.items() if (owner, name) in places)
            setattr(owner, name, timed(key, function))
        try:
            start = time.perf_counter()
            for index, p, s in outputs:
                sizes = [None] + [model.size_stats(x) for x in cands[index]]
                segment.segment_frame(p, s, feats[index].bin_mask, sizes, segmenter.smooth)
            total = (time.perf_counter() - start) / n
            total_cpu = (time.process_time() - cpu) / n
        finally:
            for (owner, name), function in originals.items():
                setattr(owner, name, function)
        share = total_cpu / max(total, 1e-9)  # the sub-steps' CPU time: their wall time's share
        return {"host": (total, total_cpu)} | {
            key: (value / n, share * value / n) for key, value in spent.items()
        }

    def write_masks():
        for k, result in enumerate(results):
            for name, mask in result.full_masks().items():
                write_png(out / f"{k}-{name}.png", mask.astype(np.uint8) * 255)

    def write_overlays():
        for k, (frame, result) in enumerate(zip(test.frames, results)):
            picture = overlay_image(frame.color, result.full_masks(), frame.masks)
            write_png(out / f"{k}-overlay.png", picture)

    def code(function, key):
        return lambda: [function(np.asarray(g[key], np.float64)) for g in geometry]

    crops = [F.bin_mask_crop(g["bin_mask"]) for g in geometry]
    windows = [(slice(top, bottom), slice(left, right)) for top, left, bottom, right in crops]

    def miss3d():
        for f, window in zip(test.frames, windows):
            (~np.isfinite(f.depth[window] if crop_only else f.depth)).astype(np.int16)

    crop_only = hasattr(F, "_geometry_codes")  # features computed on the crop
    if crop_only:  # the steps of compute_features, one by one
        from jaxseg.geometry import (
            distance_to_shelf,
            front_plane_hits,
            ray_steps,
            transform_coordinates,
        )

        def hits(f):
            return front_plane_hits(f.bin_box, f.intrinsics, f.bin_from_camera, f.shape)

        def camera_points(f, crop):
            top, left, bottom, right = crop
            depth = f.depth[top:bottom, left:right]
            rows, columns = np.nonzero(np.isfinite(depth))
            across, down = ray_steps(f.intrinsics, f.shape)
            z = depth[rows, columns]
            camera = (across[left:right][columns] * z, down[top:bottom][rows] * z, z.astype(float))
            return transform_coordinates(f.bin_from_camera, camera)

        points = [camera_points(f, c) for f, c in zip(test.frames, crops)]
        heights = [hits(f)[1][w] for f, w in zip(test.frames, windows)]
        hsvs = [cv2.cvtColor(f.color, cv2.COLOR_RGB2HSV) for f in test.frames]
        feature_steps = {
            "features.crop": lambda: [F.bin_mask_crop(hits(f)[0]) for f in test.frames],
            "features.geometry": lambda: [camera_points(f, c) for f, c in zip(test.frames, crops)],
            "features.color": lambda: [
                F._color_from_hsv(cv2.cvtColor(f.color, cv2.COLOR_RGB2HSV)[w])
                for f, w in zip(test.frames, windows)
            ],
            "features.edge": lambda: [F._edges_in(h[..., 2], c) for h, c in zip(hsvs, crops)],
            "features.dist2shelf": lambda: [
                F.dist2shelf_code(1000.0 * distance_to_shelf(f.bin_box, p))
                for f, p in zip(test.frames, points)
            ],
            "features.height3d": lambda: [
                F.height_code(p[2] - f.bin_box.floor) for f, p in zip(test.frames, points)
            ],
            "features.height2d": lambda: [
                F.height_code(h[~np.isfinite(f.depth[w])])
                for f, h, w in zip(test.frames, heights, windows)
            ],
        }
    else:
        feature_steps = {
            "features.crop": lambda: [F.bin_mask_crop(g["bin_mask"]) for g in geometry],
            "features.geometry": lambda: [F.geometry_images(f) for f in test.frames],
            "features.color": lambda: [F.color_code(f.color) for f in test.frames],
            "features.edge": lambda: [F.edge_code(f.color) for f in test.frames],
            "features.dist2shelf": code(F.dist2shelf_code, "dist2shelf"),
            "features.height3d": code(F.height_code, "height3d"),
            "features.height2d": code(F.height_code, "height2d"),
        }

    def whole():
        frames_read = [dataset[i] for i in test_indices]
        prepared = jaxseg.prepare(frames_read)
        done = segmenter.segment(prepared.features, [f.candidates for f in frames_read])
        for k, (frame, result) in enumerate(zip(frames_read, done)):
            masks = result.full_masks()
            for name, mask in masks.items():
                write_png(out / f"all-{k}-{name}.png", mask.astype(np.uint8) * 255)
            write_png(out / f"all-{k}-overlay.png", overlay_image(frame.color, masks, frame.masks))

    stages = {
        "read": lambda: [dataset[i] for i in test_indices],
        "read.color": lambda: [
            read_image(path / f"{m}.color.png", cv2.IMREAD_COLOR) for m in names
        ],
        "read.depth": lambda: [
            read_image(path / f"{m}.depth.png", cv2.IMREAD_UNCHANGED) for m in names
        ],
        "features": lambda: [F.compute_features(f) for f in test.frames],
        **feature_steps,
        "features.miss3d": miss3d,
        "canvas": lambda: [
            pipeline.build_canvas([f], [r], pipeline.canvas_shape(f.bin_mask.shape, *step))
            for f, r in zip(feats, rows)
        ],
        "dense": lambda: [block(segmenter._dispatch(c)) for c in canvases],
        "dense.tables": lambda: [block(tables_only(c)) for c in canvases],
        "dense.lookups": lambda: [block(lookups(c)) for c in canvases],
        "dense.blur": lambda: [block(blur(p)) for p in raw],
        "write.masks": write_masks,
        "write.overlay": write_overlays,
        "segment": lambda: segmenter.segment(feats, cands),
        "segment.batch": lambda: batched.segment(feats, cands),
        "all": whole,
    }
    print(json.dumps({"ready": n, "objects": len(cands[0])}), flush=True)
    for line in sys.stdin:
        if line.strip() != "round":
            break
        seconds = {key: stage(function) for key, function in stages.items()}
        seconds |= host_round()
        seconds["write"] = tuple(
            a + b for a, b in zip(seconds["write.masks"], seconds["write.overlay"])
        )
        print(json.dumps(seconds), flush=True)


# ---------------------------------------------------------------- the parent


def start_worker(repo: Path | None, args) -> subprocess.Popen:
    python = sys.executable
    env = dict(os.environ)
    if repo is not None:
        venv = repo / ".venv" / "bin" / "python"
        python = str(venv) if venv.exists() else python
        env["PYTHONPATH"] = str(repo)
    command = [python, str(HERE), args.data, "--train", args.train, "--test", args.test]
    process = subprocess.Popen(
        [*command, "--worker"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        cwd=str(repo or HERE.parents[1]),
    )
    json.loads(process.stdout.readline())  # ready
    return process


def ask_round(process: subprocess.Popen) -> dict:
    process.stdin.write("round\n")
    process.stdin.flush()
    line = process.stdout.readline()
    if not line:
        raise SystemExit("a worker ended early")
    return json.loads(line)


def medians(rounds: list[dict], which: int) -> dict:
    """Median ms per frame of each stage: wall time (``which`` 0) or CPU time (1)."""
    return {key: 1000 * statistics.median(r[key][which] for r in rounds) for key in rounds[0]}


def table(columns: dict[str, dict]) -> str:
    names = list(columns)
    header = "| stage, ms per frame | " + " | ".join(names) + " |"
    if len(names) == 2:
        header += " speed-up |"
    lines = [header, "|---" * (len(names) + 1 + (len(names) == 2)) + "|"]
    for key, label in ROWS.items():
        values = [columns[name].get(key) for name in names]
        cells = ["-" if v is None else f"{v:.2f}" for v in values]
        row = f"| {label.replace('  ', '&nbsp;&nbsp;')} | " + " | ".join(cells) + " |"
        if len(names) == 2:
            a, b = values
            row += f" {a / b:.1f}x |" if a and b else " - |"
        lines.append(row)
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", default="apc2016-mit-binB")
    parser.add_argument("--train", default="0-7")
    parser.add_argument("--test", default="8-14")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--baseline-repo", type=Path, help="another jaxseg checkout to compare")
    parser.add_argument("--out", type=Path, default=HERE.parent / "results" / "benchmark")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    started = time.perf_counter()
    if args.worker:
        return worker(args)
    workers = {}
    if args.baseline_repo is not None:
        workers["before"] = start_worker(args.baseline_repo.resolve(), args)
    workers["after" if workers else "this checkout"] = start_worker(None, args)
    rounds = defaultdict(list)
    for _ in range(args.repeats):
        for name, process in workers.items():
            rounds[name].append(ask_round(process))
    for process in workers.values():
        process.stdin.close()
        process.wait()
    columns = {f"{name}, CPU": medians(r, 1) for name, r in rounds.items()}
    walls = {f"{name}, wall": medians(r, 0) for name, r in rounds.items()}
    text = table(columns) + "\n\nWall time (the same rounds):\n\n" + table(walls)
    print(text)
    report = {
        "data": args.data,
        "train": args.train,
        "test": args.test,
        "repeats": args.repeats,
        "baseline_repo": str(args.baseline_repo) if args.baseline_repo else None,
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "cpu_ms_per_frame": columns,
        "wall_ms_per_frame": walls,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "profile.json").write_text(json.dumps(report, indent=1) + "\n")
    title = f"{args.data} frames {args.test} (model fitted on {args.train}), "
    title += f"medians of {args.repeats} interleaved rounds, ms per frame"
    (args.out / "profile.md").write_text(f"{provenance.header(started)}{title}\n\n{text}\n")


if __name__ == "__main__":
    main()
