"""`jaxseg segment` end to end on many frames: frames per second (wall and per CPU second), time
to the first frame written and peak memory, for this checkout and optionally another.

    python experiments/profile_end_to_end.py [--counts 15,500] [--baseline-repo PATH]
        [--work DIR] [--out DIR]

Builds (once, in ``--work``, default a folder in /tmp) generic-format data sets of N frames that
repeat apc2016-mit-binB frames 8-14, fits a model on binB 0-7 with each checkout's ``jaxseg
fit``, then runs each checkout's ``jaxseg segment`` on each set (once before the timed runs, so
that JAX's compilation cache is warm), the checkouts taking turns. Writes
``end_to_end.json`` and ``end_to_end.md`` to ``--out`` (default experiments/results/benchmark).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import provenance

HERE = Path(__file__).resolve()


SOURCE, FRAMES = "apc2016-mit-binB", range(8, 15)


def build_sets(work: Path, counts: list[int]) -> dict[int, Path]:
    """Generic data sets of ``count`` frames each, repeating the source frames."""
    import jaxseg
    from jaxseg.io.generic.write import write_generic_dataset

    sets = {count: work / f"binB-x{count}" for count in counts}
    missing = [count for count, path in sets.items() if not (path / "dataset.json").exists()]
    if missing:
        dataset = jaxseg.open_dataset(SOURCE)
        frames = [dataset[i] for i in FRAMES]
        for count in missing:
            copies = (
                dataclasses.replace(frames[k % len(frames)], name=f"frame-{k:04d}")
                for k in range(count)
            )
            write_generic_dataset(copies, sets[count], overwrite=True)
    return sets


def jaxseg_command(repo: Path | None) -> list[str]:
    if repo is None:
        return [str(Path(sys.executable).with_name("jaxseg"))]
    return [str(repo / ".venv" / "bin" / "jaxseg")]


def timed_run(command: list[str], output: Path) -> dict:
    """Run ``command``; wall seconds, CPU seconds, peak RSS and time to the first frame out."""
    first = {}
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)

    def watch():
        while process.poll() is None and "at" not in first:
            if output.exists() and any(output.glob("*/settings.json")):
                first["at"] = time.perf_counter() - start
            time.sleep(0.02)

    watcher = threading.Thread(target=watch)
    watcher.start()
    _, status, usage = os.wait4(process.pid, 0)
    wall = time.perf_counter() - start
    process.returncode = os.waitstatus_to_exitcode(status)
    watcher.join()
    if process.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed: {process.stderr.read()[-2000:]}")
    return {
        "wall_s": wall,
        "cpu_s": usage.ru_utime + usage.ru_stime,
        "peak_rss_mib": usage.ru_maxrss / 1024,
        "first_frame_s": first.get("at"),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default="15,500")
    parser.add_argument("--baseline-repo", type=Path)
    parser.add_argument("--evaluate-repeats", type=int, default=5)
    parser.add_argument("--work", type=Path, default=Path(tempfile.gettempdir()) / "jaxseg-e2e")
    parser.add_argument("--out", type=Path, default=HERE.parent / "results" / "benchmark")
    args = parser.parse_args()
    started = time.perf_counter()
    counts = [int(count) for count in args.counts.split(",")]
    args.work.mkdir(parents=True, exist_ok=True)
    sets = build_sets(args.work, counts)
    repos = {"this checkout": None}
    if args.baseline_repo is not None:
        repos = {"before": args.baseline_repo.resolve(), "after": None}
    models = {}
    for name, repo in repos.items():
        models[name] = args.work / f"model-{name.replace(' ', '-')}.json"
        fit = [*jaxseg_command(repo), "fit", SOURCE, "--frames", "0-7", "-o", str(models[name])]
        subprocess.run([*fit, "-q", "--force"], check=True, capture_output=True, cwd=repo or None)
    evaluations = {name: [] for name in repos}
    for _ in range(args.evaluate_repeats):
        for name, repo in repos.items():
            record = args.work / f"evaluate-{name.replace(' ', '-')}.json"
            command = [*jaxseg_command(repo), "evaluate", str(models[name]), SOURCE]
            command += ["--frames", "8-14", "--json", str(record), "-q", "--force"]
            subprocess.run(command, check=True, capture_output=True, cwd=repo or None)
            evaluations[name].append(json.loads(record.read_text()))
    evaluate = {
        name: {
            key: 1000 * statistics.median(run[key] for run in runs)
            for key in ("seconds_per_frame", "feature_seconds_per_frame")
        }
        for name, runs in evaluations.items()
    }
    for name, figures in evaluate.items():
        print(f"jaxseg evaluate, {name}: ms per frame {figures}", flush=True)
    results = {name: {} for name in repos}
    runs = [(min(counts), True)] + [(count, False) for count in counts]
    for count, warm in runs:
        for name, repo in repos.items():
            output = args.work / f"out-{name.replace(' ', '-')}-{count}"
            shutil.rmtree(output, ignore_errors=True)
            command = [*jaxseg_command(repo), "segment", str(models[name]), str(sets[count])]
            command += ["-o", str(output), "-q", "--no-refine-shelf"]
            run = timed_run(command, output)
            if not warm:
                results[name][count] = run | {
                    "frames": count,
                    "frames_per_second": count / run["wall_s"],
                    "frames_per_cpu_second": count / run["cpu_s"],
                }
                print(name, count, json.dumps(results[name][count]), flush=True)
    lines = [
        "| jaxseg segment | frames | wall s | frames/s | frames per CPU s | first frame s "
        "| peak MiB |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, runs in results.items():
        for count, r in runs.items():
            lines.append(
                f"| {name} | {count} | {r['wall_s']:.1f} | {r['frames_per_second']:.1f} | "
                f"{r['frames_per_cpu_second']:.1f} | {r['first_frame_s'] or float('nan'):.1f} | "
                f"{r['peak_rss_mib']:.0f} |"
            )
    lines += [
        "",
        "| jaxseg evaluate binB 8-14, median ms per frame | seconds_per_frame | "
        "feature_seconds_per_frame |",
        "|---|---|---|",
    ]
    for name, figures in evaluate.items():
        lines.append(
            f"| {name} | {figures['seconds_per_frame']:.1f} | "
            f"{figures['feature_seconds_per_frame']:.1f} |"
        )
    text = "\n".join(lines)
    print(text)
    report = {
        "source": f"{SOURCE} frames 8-14 repeated",
        "cpu_count": os.cpu_count(),
        "load_average": os.getloadavg(),
        "runs": results,
    }
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "end_to_end.json").write_text(json.dumps(report, indent=1) + "\n")
    (args.out / "end_to_end.md").write_text(provenance.header(started) + text + "\n")


if __name__ == "__main__":
    main()
