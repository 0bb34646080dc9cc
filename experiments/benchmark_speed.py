"""The speed figures of issue 31, the fast dense path and the exact one side by side in one run,
each in ms and in "blurs" (one cv2 5-channel 31 x 31 Gaussian blur of 640 x 480 float32, timed
in the same rounds), and the fast path's tolerance against the exact one.

    python experiments/benchmark_speed.py [--data SCENE ...] [--train 0-7] [--test 8-14]
        [--rounds 7] [--synthetic 25,8,8] [--out experiments/results/speed] [--docs]

Per scene (model fitted on ``--train``): the dense stage alone (tables, lookups, blur) per
frame; segmentation of all targets per frame (evaluate's ``seconds_per_frame``: dense + host);
the same with all test frames in one batch; features per frame; the first frame of a fresh
process (warm compilation cache); and per (frame, object) mask IoU and F0.5 of the fast path
against the exact one, on the test frames and on all frames, and on the synthetic benchmark's
test splits. Fast and exact alternate within each round (their order swapped every round), so
their ratio is fair on a loaded machine; the load averages are recorded per round. Writes
``speed.json`` and ``speed.md`` to ``--out``; ``--docs`` puts the table into
docs/performance.md between its ``speed-table`` markers; ``--table JSON [--docs]`` makes the
table again from a result file without measuring.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import provenance

HERE = Path(__file__).resolve()
ROOT = HERE.parents[1]
PATHS = ("fast", "exact")
START, END = "<!-- speed-table start -->", "<!-- speed-table end -->"

FIRST_FRAME = """
import time; start = time.perf_counter()
import os, jaxseg, numpy as np
from jaxseg.console import compilation_cache_dir, use_compilation_cache
from jaxseg.segments.shapes import SegmentConfig
use_compilation_cache(compilation_cache_dir(os.environ))  # as the jaxseg command does
model = jaxseg.load_model({model!r}); dataset = jaxseg.open_dataset({data!r})
frame = dataset[{index}]; prepared = jaxseg.prepare([frame])
result = jaxseg.Segmenter(model, SegmentConfig(dense={dense!r})).segment(
    prepared.features, [frame.candidates])[0]
masks = result.full_masks(); print(time.perf_counter() - start)
"""


def blur_seconds(image) -> float:
    import cv2

    start = time.perf_counter()
    cv2.GaussianBlur(image, (31, 31), 4.0)
    return time.perf_counter() - start


def timed(function, count: int) -> float:
    """Wall seconds per item of one call of ``function`` over ``count`` items."""
    start = time.perf_counter()
    function()
    return (time.perf_counter() - start) / count


def iou(a, b) -> float:
    import numpy as np

    union = np.count_nonzero(a | b)
    return 1.0 if union == 0 else np.count_nonzero(a & b) / union


def f05(frames, results, indices) -> float:
    from jaxseg.scores.metrics import score_pair, summarize

    pairs = []
    for index in indices:
        frame, predicted = frames[index], results[index].full_masks()
        for name, truth in (frame.masks or {}).items():
            if name != "shelf" and truth.any():
                pairs.append(score_pair(frame.name, name, predicted[name], truth))
    return summarize(pairs).f05


def agreement(model, prepared, test) -> dict:
    """Per (frame, object) mask IoU of the fast path against the exact one, and both F0.5s on
    the ``test`` frames and on all frames."""
    import jaxseg

    candidates = [frame.candidates for frame in prepared.frames]
    results = {
        path: jaxseg.Segmenter(model, jaxseg.SegmentConfig(dense=path)).segment(
            prepared.features, candidates
        )
        for path in PATHS
    }
    ious = [
        iou(exact.segments[name], fast.segments[name])
        for exact, fast in zip(results["exact"], results["fast"])
        for name in exact.segments
        if name != "shelf"
    ]
    every = range(len(prepared.frames))
    scores = {
        f"f05_{part}_{path}": f05(prepared.frames, results[path], indices)
        for part, indices in (("test", test), ("all", every))
        for path in PATHS
    }
    return (
        {"min_iou": min(ious), "pairs": len(ious), "pairs_below_1": int(sum(i < 1 for i in ious))}
        | {
            "f05_test_difference": scores["f05_test_fast"] - scores["f05_test_exact"],
            "f05_all_difference": scores["f05_all_fast"] - scores["f05_all_exact"],
        }
        | scores
    )


def first_frame(model_path: Path, data: str, index: int, dense: str) -> float:
    """Seconds from a fresh process's start to its first frame's masks (compilation cache warm:
    run twice, the second counted)."""
    code = FIRST_FRAME.format(model=str(model_path), data=data, index=index, dense=dense)
    environment = os.environ | {"PYTHONPATH": str(ROOT)}
    seconds = []
    for _ in range(2):
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, env=environment
        )
        if done.returncode != 0:
            raise RuntimeError(done.stderr[-2000:])
        seconds.append(float(done.stdout.split()[-1]))
    return seconds[-1]


def swap_paths(key: str) -> str:
    """ "dense.fast" <-> "dense.exact"."""
    return key.replace("fast", "@").replace("exact", "fast").replace("@", "exact")


def scene_figures(data: str, args, image) -> dict:
    """Every timed figure of one scene, medians over the interleaved rounds."""
    import jax
    import numpy as np

    import jaxseg

    dataset = jaxseg.open_dataset(data)
    train_frames = [dataset[i] for i in jaxseg.select_frames(dataset, args.train)]
    train = jaxseg.prepare(train_frames)
    model = jaxseg.fit_model(train.frames, train.features)
    test_indices = list(jaxseg.select_frames(dataset, args.test))
    test_frames = [dataset[i] for i in test_indices]
    test = jaxseg.prepare(test_frames)
    features, candidates = test.features, [frame.candidates for frame in test.frames]
    n = len(features)
    single = {p: jaxseg.Segmenter(model, jaxseg.SegmentConfig(dense=p)) for p in PATHS}
    batched = {
        p: jaxseg.Segmenter(model, jaxseg.SegmentConfig(dense=p), batch_size=n) for p in PATHS
    }
    batches = {p: list(s._batches(features, candidates)) for p, s in single.items()}
    for segmenter in (*single.values(), *batched.values()):
        segmenter.warm_up(features, candidates)
        segmenter.segment(features, candidates)

    def dense(path):
        segmenter = single[path]
        return lambda: [jax.block_until_ready(segmenter._dispatch(c)) for _, c in batches[path]]

    def segment(segmenters, path):
        return lambda: segmenters[path].segment(features, candidates)

    tasks = {"blur": None, "features": lambda: [jaxseg.compute_features(f) for f in test_frames]}
    for path in PATHS:
        tasks[f"dense.{path}"] = dense(path)
        tasks[f"segment.{path}"] = segment(single, path)
        tasks[f"batch.{path}"] = segment(batched, path)
    samples = {key: [] for key in tasks}
    loads = []
    for round_index in range(args.rounds):
        loads.append(os.getloadavg()[0])
        print(f"{Path(data).name}: round {round_index + 1}, load {loads[-1]:.1f}", file=sys.stderr)
        keys = list(tasks)
        if round_index % 2:  # exact before fast every other round
            keys = [
                k.replace("fast", "@").replace("exact", "fast").replace("@", "exact") for k in keys
            ]
        for key in keys:
            if key == "blur":
                samples[key].append(statistics.median(blur_seconds(image) for _ in range(5)))
            else:
                samples[key].append(timed(tasks[key], n))
    figures = {key: statistics.median(values) for key, values in samples.items()}
    model_path = Path(args.out) / f"model-{Path(data).name}.json"
    jaxseg.save_model(model, model_path)
    for path in PATHS:
        figures[f"first.{path}"] = first_frame(model_path, data, test_indices[0], path)
    model_path.unlink()
    every = jaxseg.prepare([dataset[i] for i in range(len(dataset))])
    full_model = jaxseg.fit_model(
        every.frames[: len(train_frames)], every.features[: len(train_frames)]
    )
    tolerance = agreement(full_model, every, test_indices)
    return {
        "frames": n,
        "load_average_1min": loads,
        "seconds": figures,
        "blurs": {key: value / figures["blur"] for key, value in figures.items()},
        "tolerance": tolerance,
        "rounds": {key: values for key, values in samples.items()},
        "crop_shapes": [list(np.shape(f.bin_mask)) for f in features],
    }


def synthetic_agreement(sizes: str) -> dict:
    import jaxseg
    from jaxseg.synthetic.benchmark import parse_split_sizes

    splits = jaxseg.generate_benchmark(seed=0, frames_per_split=parse_split_sizes(sizes))
    frames = {name: list(split) for name, split in splits.items()}
    train = jaxseg.prepare(frames.pop("lab-train"))
    model = jaxseg.fit_model(train.frames, train.features)
    result = {}
    for name, split in frames.items():
        prepared = jaxseg.prepare(split)
        result[name] = agreement(model, prepared, range(len(split)))
    return result


ROWS = (  # (label, figure key pattern)
    ("dense stage per frame (tables, lookups, blur)", "dense.{}"),
    ("segmentation per frame, all targets (dense + host)", "segment.{}"),
    ("the same, all test frames in one batch", "batch.{}"),
    ("first frame of a fresh process, warm cache", "first.{}"),
)


def markdown(result: dict) -> str:
    lines = [
        "| scene | figure | fast ms | fast blurs | exact ms | exact blurs |",
        "|---|---|---|---|---|---|",
    ]
    for scene, figures in result["scenes"].items():
        seconds, blurs = figures["seconds"], figures["blurs"]
        name = Path(scene).name
        lines.append(f"| {name} | one blur (the unit) | {seconds['blur'] * 1e3:.1f} | 1 | | |")
        for label, key in ROWS:
            fast, exact = key.format("fast"), key.format("exact")
            lines.append(
                f"| {name} | {label} | {seconds[fast] * 1e3:.1f} | {blurs[fast]:.2f} "
                f"| {seconds[exact] * 1e3:.1f} | {blurs[exact]:.2f} |"
            )
        lines.append(
            f"| {name} | features per frame (one path) | {seconds['features'] * 1e3:.1f} "
            f"| {blurs['features']:.2f} | | |"
        )
    lines += [
        "",
        "| data (F0.5 on these frames) | pairs (all frames) | min IoU fast vs exact | "
        "pairs not identical | F0.5 exact | F0.5 fast - exact |",
        "|---|---|---|---|---|---|",
    ]
    tolerance = {
        **{
            f"{Path(s).name} {part}": (f["tolerance"], part)
            for s in result["scenes"]
            for f in [result["scenes"][s]]
            for part in ("test", "all")
        },
        **{f"synthetic {s}": (t, "all") for s, t in result["synthetic"].items()},
    }
    for name, (t, part) in tolerance.items():
        lines.append(
            f"| {name} | {t['pairs']} | {t['min_iou']:.4f} | {t['pairs_below_1']} "
            f"| {t[f'f05_{part}_exact']:.4f} | {t[f'f05_{part}_difference']:+.4f} |"
        )
    loads = [load for f in result["scenes"].values() for load in f["load_average_1min"]]
    lines += [
        "",
        f"Medians of {result['rounds']} interleaved rounds; 1-minute load average "
        f"{min(loads):.1f}-{max(loads):.1f} during the rounds on {os.cpu_count()} cores; "
        f"commit {result['commit']}.",
    ]
    return "\n".join(lines) + "\n"


def plain(value):
    """NumPy scalars as Python numbers, for the JSON file."""
    return value.item()


def update_docs(table: str) -> None:
    page = ROOT / "docs" / "performance.md"
    text = page.read_text()
    before, rest = text.split(START, 1)
    _, after = rest.split(END, 1)
    page.write_text(f"{before}{START}\n{table}{END}{after}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", nargs="+", default=["apc2016-mit-binB", "apc2016-mit-pencilcup"])
    parser.add_argument("--train", default="0-7")
    parser.add_argument("--test", default="8-14")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--synthetic", default="25,8,8", help="benchmark frames per split")
    parser.add_argument("--out", default=str(HERE.parent / "results" / "speed"))
    parser.add_argument("--docs", action="store_true", help="update docs/performance.md")
    parser.add_argument("--table", metavar="JSON", help="only print (and --docs) a result's table")
    args = parser.parse_args()
    if args.table:
        table = markdown(json.loads(Path(args.table).read_text()))
        print(table)
        if args.docs:
            update_docs(table)
        return
    started = time.perf_counter()
    Path(args.out).mkdir(parents=True, exist_ok=True)
    import numpy as np

    image = np.random.default_rng(0).random((480, 640, 5)).astype(np.float32)
    result = {
        "command": provenance.command(),
        "commit": provenance.commit(),
        "rounds": args.rounds,
        "cpus": os.cpu_count(),
        "scenes": {data: scene_figures(data, args, image) for data in args.data},
        "synthetic": synthetic_agreement(args.synthetic),
    }
    result["seconds"] = time.perf_counter() - started
    out = Path(args.out)
    (out / "speed.json").write_text(json.dumps(result, indent=1, default=plain) + "\n")
    table = markdown(result)
    (out / "speed.md").write_text(provenance.header(started) + table)
    print(table)
    if args.docs:
        update_docs(table)


if __name__ == "__main__":
    main()
