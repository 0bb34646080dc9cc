"""Reading and writing a frame, step by step, as `jaxseg segment` does them: for this checkout
and optionally another, interleaved.

    python experiments/profile_io.py [--repeats 7] [--baseline-repo PATH] [--out DIR]

Each jaxseg (this checkout, and the one at ``--baseline-repo``, run with its own ``.venv``)
runs in a worker process; the parent asks them for one round in turn. A round reads
apc2016-mit-binB frames 8-14 (the MIT scene, and a generic-format copy of them, as `jaxseg
segment` reads both) and writes their segments (a model fitted on 0-7) as ``write_segments``
does: the mask PNGs, the overlay with its legend, the record. Medians in ms per frame, CPU and
wall time. Writes ``io.json`` to ``--out`` (default: print only).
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

HERE = Path(__file__).resolve()
SOURCE = "apc2016-mit-binB"
ROWS = {
    "read.mit": "read a MIT frame (colour, depth, labels)",
    "read.generic": "read a generic-format frame (colour, depth, masks)",
    "write": "write a frame (write_segments: masks, overlay, record)",
    "write.masks": "  mask PNGs (uncropping, encoding, writing)",
    "write.overlay": "  overlay with legend, drawing",
    "write.overlay_png": "  overlay PNG, encoding and writing",
}


def worker() -> None:
    import numpy as np

    import jaxseg
    from jaxseg.files import write_png
    from jaxseg.io.generic.write import write_generic_dataset
    from jaxseg.runs.records import frame_overlay, write_segments
    from jaxseg.viz.overlay import object_colors

    dataset = jaxseg.open_dataset(SOURCE)
    train = jaxseg.prepare([dataset[i] for i in range(8)])
    model = jaxseg.fit_model(train.frames, train.features)
    test = jaxseg.prepare([dataset[i] for i in range(8, 15)])
    segmenter = jaxseg.Segmenter(model)
    results = segmenter.segment(test.features, [f.candidates for f in test.frames])
    work = Path(tempfile.mkdtemp(prefix="jaxseg-io-"))
    generic = jaxseg.open_dataset(write_generic_dataset(test.frames, work / "generic"))
    colors = object_colors(model.objects)
    settings = {"code_sha256": "x", "model_sha256": "y"}
    out = work / "out"
    out.mkdir()
    frames, n = test.frames, len(test.frames)
    masks = [r.full_masks() for r in results]
    pictures = [frame_overlay(f, m, colors=colors) for f, m in zip(frames, masks)]

    def write_masks():
        for k, result in enumerate(results):
            for name, mask in result.full_masks().items():
                write_png(out / f"{k}-{name}.png", mask.astype(np.uint8) * 255)

    stages = {
        "read.mit": lambda: [dataset[i] for i in range(8, 15)],
        "read.generic": lambda: [generic[i] for i in range(n)],
        "write": lambda: write_segments(out, frames, results, settings, colors=colors),
        "write.masks": write_masks,
        "write.overlay": lambda: [
            frame_overlay(f, m, colors=colors) for f, m in zip(frames, masks)
        ],
        "write.overlay_png": lambda: [
            write_png(out / f"{k}-overlay.png", p) for k, p in enumerate(pictures)
        ],
    }

    def timed(function):
        start, cpu = time.perf_counter(), time.process_time()
        function()
        return (time.perf_counter() - start) / n, (time.process_time() - cpu) / n

    print(json.dumps({"ready": n}), flush=True)
    for line in sys.stdin:
        if line.strip() != "round":
            break
        print(json.dumps({key: timed(function) for key, function in stages.items()}), flush=True)


def start_worker(repo: Path | None) -> subprocess.Popen:
    python, env = sys.executable, dict(os.environ)
    if repo is not None:
        python, env["PYTHONPATH"] = str(repo / ".venv" / "bin" / "python"), str(repo)
    process = subprocess.Popen(
        [python, str(HERE), "--worker"],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
        cwd=str(repo or HERE.parents[1]),
    )
    json.loads(process.stdout.readline())
    return process


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--baseline-repo", type=Path)
    parser.add_argument("--out", type=Path)
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker:
        return worker()
    workers = {}
    if args.baseline_repo is not None:
        workers["before"] = start_worker(args.baseline_repo.resolve())
    workers["after" if workers else "this checkout"] = start_worker(None)
    rounds = defaultdict(list)
    for _ in range(args.repeats):
        for name, process in workers.items():
            process.stdin.write("round\n")
            process.stdin.flush()
            rounds[name].append(json.loads(process.stdout.readline()))
    for process in workers.values():
        process.stdin.close()
        process.wait()
    figures = {
        f"{name}, {kind}": {
            key: 1000 * statistics.median(r[key][which] for r in runs) for key in ROWS
        }
        for kind, which in (("CPU", 1), ("wall", 0))
        for name, runs in rounds.items()
    }
    columns = list(figures)
    print("| ms per frame | " + " | ".join(columns) + " |")
    print("|---" * (len(columns) + 1) + "|")
    for key, label in ROWS.items():
        cells = " | ".join(f"{figures[c][key]:.2f}" for c in columns)
        print(f"| {label} | {cells} |")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        report = {"repeats": args.repeats, "load_average": os.getloadavg(), "ms": figures}
        (args.out / "io.json").write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
