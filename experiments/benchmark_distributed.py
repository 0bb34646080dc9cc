"""Frames per second of ``jaxseg segment`` in one local process and on 1, 2 local Dask workers,
with a cold and a warm compilation cache, interleaved; start-up reported apart.

    python experiments/benchmark_distributed.py [--frames 120] [--repeats 2] [--workers 1,2]

The data set: the frames of DATA (default apc2016-mit-binB) converted to the generic format and
repeated to ``--frames`` frames, in a temporary folder; the model is fitted on DATA's frames
0-7. Each run is a ``jaxseg -q segment`` command of its own; a frame is done when its
``settings.json`` is written (its modification time). The steady rate counts the frames after
the first ``SKIP`` (a local run reads and prepares 32 frames before it writes any), start-up is
the wall time beyond what the steady rate would take. Writes
experiments/results/benchmark/distributed.{json,md}.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness
import provenance

import jaxseg
from jaxseg.console import CACHE_ENV, whole_number
from jaxseg.runs import FRAME_SETTINGS
from jaxseg.runs.plan import SEGMENT_CHUNK

OUT = harness.RESULTS / "benchmark"
FIGURE = "distributed"
GOAL = 1.6  # 2 workers against one local process, warm cache, start-up paid


def write_data(data: str, frames: int, folder: Path) -> tuple[Path, Path]:
    """DATA's frames repeated to ``frames`` frames as a generic data set, and a model file."""
    dataset = jaxseg.open_dataset(data)
    source = [dataset[index] for index in range(len(dataset))]
    copies = [
        dataclasses.replace(source[i % len(source)], name=f"{source[i % len(source)].name}-{i:04d}")
        for i in range(frames)
    ]
    path = jaxseg.write_generic_dataset(copies, folder / "data")
    train = jaxseg.prepare(source[:8])
    model = folder / "model.json"
    jaxseg.save_model(jaxseg.fit_model(train.frames, train.features), model)
    return path, model


def skipped(frames: int) -> int:
    """Frames left out of the steady rate: a local run's first chunk where there are more."""
    return SEGMENT_CHUNK if frames >= SEGMENT_CHUNK + 8 else frames // 4


def run_once(model: Path, data: Path, output: Path, cache: Path, workers: int) -> dict:
    """One ``jaxseg segment`` command, timed: wall seconds, steady frames/s, start-up."""
    command = [
        sys.executable,
        "-m",
        "jaxseg",
        "-q",
        "segment",
        str(model),
        str(data),
        "-o",
        str(output),
    ]
    if workers:
        command += ["--workers", str(workers)]
    environ = {**os.environ, CACHE_ENV: str(cache)}
    start = time.time()
    done = subprocess.run(command, env=environ, capture_output=True, text=True)
    wall = time.time() - start
    if done.returncode != 0:
        raise SystemExit(f"{shlex.join(command)} failed:\n{done.stderr}")
    times = sorted(path.stat().st_mtime for path in output.glob(f"*/{FRAME_SETTINGS}"))
    skip = skipped(len(times))
    steady = (len(times) - skip) / max(times[-1] - times[skip - 1], 1e-9)
    return {
        "wall_s": round(wall, 2),
        "first_frame_s": round(times[0] - start, 2),
        "steady_fps": round(steady, 2),
        "startup_s": round(wall - len(times) / steady, 2),
        "frames": len(times),
    }


def plan(workers: list[int], repeats: int) -> list[tuple[int, int, str]]:
    """(repeat, workers, cache) in the order run: each set-up cold then warm, the set-ups'
    order reversed every other repeat (0 workers: one local process)."""
    order = []
    for repeat in range(repeats):
        setups = [0, *workers]
        for count in setups if repeat % 2 == 0 else setups[::-1]:
            order += [(repeat, count, "cold"), (repeat, count, "warm")]
    return order


def label(workers: int) -> str:
    return "1 local process" if workers == 0 else f"{workers} worker{'s' * (workers > 1)}"


def summarize(runs: list[dict]) -> dict:
    """Medians per (set-up, cache) and the speed-ups over one local process, warm."""
    rows = {}
    for run in runs:
        rows.setdefault((run["workers"], run["cache"]), []).append(run)
    table = {}
    for (workers, cache), group in sorted(rows.items()):
        table[f"{label(workers)}, {cache}"] = {
            key: statistics.median(run[key] for run in group)
            for key in ("steady_fps", "startup_s", "first_frame_s", "wall_s")
        } | {"workers": workers, "cache": cache, "runs": len(group)}
    local = table.get(f"{label(0)}, warm", {}).get("steady_fps")
    for row in table.values():
        row["speedup"] = round(row["steady_fps"] / local, 2) if local else None
    return table


def markdown(table: dict, frames: int, data: str, skip: int) -> str:
    lines = [
        f"{frames} frames ({data} repeated), 640 x 480; steady rate after the first {skip} "
        "frames; medians over the repeats",
        "",
        "| set-up, compilation cache | frames/s (steady) | x one local process (warm) | "
        "start-up s | first frame s | wall s |",
        "|---|---|---|---|---|---|",
    ]
    for name, row in table.items():
        lines.append(
            f"| {name} | {row['steady_fps']:.2f} | {row['speedup']:.2f} | "
            f"{row['startup_s']:.1f} | {row['first_frame_s']:.1f} | {row['wall_s']:.1f} |"
        )
    two = table.get("2 workers, warm")
    if two:
        verdict = "reached" if two["speedup"] >= GOAL else "not reached"
        lines += ["", f"2 workers, warm: {two['speedup']:.2f}x (goal {GOAL}x: {verdict})"]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="apc2016-mit-binB")
    parser.add_argument("--frames", type=whole_number(8, 100_000), default=120)
    parser.add_argument("--repeats", type=whole_number(1, 100), default=2)
    parser.add_argument("--workers", default="1,2", help="worker counts, comma-separated")
    parser.add_argument("--out", type=Path, default=OUT)
    args = parser.parse_args()
    workers = [int(count) for count in args.workers.split(",")]
    started = time.perf_counter()
    runs = []
    with tempfile.TemporaryDirectory(prefix="jaxseg-distributed-") as scratch:
        scratch = Path(scratch)
        data, model = write_data(args.data, args.frames, scratch)
        for index, (repeat, count, cache) in enumerate(plan(workers, args.repeats)):
            folder = scratch / f"cache-{repeat}-{count}"  # cold: new; warm: the cold run's
            output = scratch / f"out-{index}"
            run = run_once(model, data, output, folder, count)
            runs.append({"repeat": repeat, "workers": count, "cache": cache, **run})
            print(f"{label(count)}, {cache}: {run}", flush=True)
    table = summarize(runs)
    text = markdown(table, args.frames, args.data, skipped(args.frames))
    seconds = time.perf_counter() - started
    command = provenance.command()
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / f"{FIGURE}.md").write_text(provenance.header(started) + text + "\n")
    record = {
        "figure": FIGURE,
        "command": command.strip(),
        "frames": args.frames,
        "data": args.data,
        "cores": os.cpu_count(),
        "load_average_at_end": os.getloadavg(),
        "seconds": round(seconds, 1),
        "commit": provenance.commit(),
        "summary": table,
        "runs": runs,
    }
    (args.out / f"{FIGURE}.json").write_text(json.dumps(record, indent=1) + "\n")
    print(text)


if __name__ == "__main__":
    main()
