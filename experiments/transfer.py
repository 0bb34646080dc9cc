"""Transfer of learned parameters to scenes they were not learned on: learn-on -> test-on,
for the paper's parameters, single-scene learning and multi-scene learning with augmentation.

    python experiments/transfer.py [--benchmark WAREHOUSE] [--steps 50] [--relearn]

Every cell fits the histograms on the test scene's own training frames (real scenes 0-7, the
benchmark's lab-train, a synthetic scene's frames 0-7) and scores the hard pipeline on its test
frames (8-14, lab-test / venue-test, 8-14). Single-scene models are the committed ones
(experiments/models/{binB,pencilcup,benchmark}-learned.json). Multi-scene sets are learned here
(``jaxseg.learn_scenes``) on the real scenes but the one tested, 24 lab-train frames and
synthetic scenes of their own seeds (``jaxseg.synthetic.generate_scene``), early-stopped on two
held-out synthetic scenes (cross-validated on their frames); which augmentation they use is
chosen first, by the same held-out scenes (never a test frame). Learned sets are kept in
experiments/models/transfer-*.json and reused unless --relearn.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import harness
import matplotlib.pyplot as plt
import numpy as np

import jaxseg
from jaxseg.learn import LearnConfig
from jaxseg.learn.augment import GEOMETRIC, KINDS, PHOTOMETRIC, Augmentation
from jaxseg.learn.scenes import Scene, learn_scenes
from jaxseg.parameter_sets.sets import save_parameter_set, shipped_path
from jaxseg.synthetic import generate_split
from jaxseg.synthetic.scenes import generate_scene

MODELS = Path(__file__).resolve().parent / "models"
BINB, PENCILCUP = "apc2016-mit-binB", "apc2016-mit-pencilcup"
TRAIN_SEEDS, VAL_SEEDS, TEST_SEEDS = (1, 2, 3), (50, 51), (100, 101)
SCENE_FRAMES = 6  # frames of each synthetic training and validation scene
ARMS = {"none": (), "photometric": PHOTOMETRIC, "geometric": GEOMETRIC, "all": KINDS}
SINGLE = {"binB": "binB-learned.json", "pencilcup": "pencilcup-learned.json"}
SINGLE["lab"] = "benchmark-learned.json"


def prepared(frames) -> jaxseg.Prepared:
    return jaxseg.prepare(list(frames))


def real(name: str, selection: str) -> jaxseg.Prepared:
    data = jaxseg.open_dataset(name)
    return prepared(data[i] for i in jaxseg.select_frames(data, selection))


def benchmark_split(args, split: str, count: int) -> jaxseg.Prepared:
    if args.benchmark:
        data = jaxseg.open_dataset(args.benchmark)
        indices = jaxseg.select_frames(data, split)[:count]
        return prepared(data[i] for i in indices)
    return prepared(generate_split(split, count))


def load_all(args) -> dict[str, jaxseg.Prepared]:
    """Every frame set the experiment uses, by name."""
    sets = {}
    for seed in TRAIN_SEEDS + VAL_SEEDS:
        sets[f"scene-{seed}"] = prepared(generate_scene(SCENE_FRAMES, seed=seed))
    if args.ablation:  # synthetic scenes only
        return sets
    for short, name in (("binB", BINB), ("pencilcup", PENCILCUP)):
        sets[f"{short}:0-7"], sets[f"{short}:8-14"] = real(name, "0-7"), real(name, "8-14")
    sets["lab-train"] = benchmark_split(args, "lab-train", 100)
    sets["lab-train:0-11"] = jaxseg.Prepared(*[x[:12] for x in sets["lab-train"][:2]], 0.0)
    sets["lab-test"] = benchmark_split(args, "lab-test", 50)
    sets["venue-test"] = benchmark_split(args, "venue-test", 50)
    for seed in TEST_SEEDS:
        frames = prepared(generate_scene(15, seed=seed))
        sets[f"scene-{seed}:0-7"] = jaxseg.Prepared(*[x[:8] for x in frames[:2]], 0.0)
        sets[f"scene-{seed}:8-14"] = jaxseg.Prepared(*[x[8:] for x in frames[:2]], 0.0)
    return sets


def learned_set(name: str, args, learn) -> tuple[jaxseg.Params, dict]:
    """The parameters (and info) of experiments/models/transfer-NAME.json, learned by
    ``learn()`` when missing or with --relearn."""
    path = MODELS / f"transfer-{name}.json"
    if path.exists() and not args.relearn:
        model = jaxseg.load_model(path)
        return model.params, model.info
    started = time.perf_counter()
    result = learn()
    info = {
        **result.model.info,
        "history": [list(step) for step in result.history],
        "minutes": round((time.perf_counter() - started) / 60, 1),
    }
    model = dataclasses.replace(result.model, info=info)
    save_parameter_set(model, path)
    print(
        f"{name}: kept step {result.best_step}, held-out F0.5 {info['kept_f05']:.3f} "
        f"(start {result.history[0].val_f05:.3f}), {info['minutes']} min",
        flush=True,
    )
    return model.params, info


def multi(sets, names, args, augmentation, command, steps=None) -> callable:
    train = [Scene(name, sets[name]) for name in names]
    val = [Scene(f"scene-{seed}", sets[f"scene-{seed}"]) for seed in VAL_SEEDS]
    config = LearnConfig(steps=steps or args.steps, batch_size=2, eval_every=10, patience=3)
    info = {"command": command, "data": ", ".join(names)}

    def report(step, best):
        print(f"  step {step.step}: held-out F0.5 {step.val_f05:.3f}", flush=True)

    return lambda: learn_scenes(
        train, config, val=val, augmentation=augmentation, info=info, on_validation=report
    )


def f05(params, train: jaxseg.Prepared, test: jaxseg.Prepared) -> dict:
    model = jaxseg.fit_model(train.frames, train.features, params=params)
    summary = jaxseg.evaluate(model, test).summary
    return {"precision": summary.precision, "recall": summary.recall, "f05": summary.f05}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmark", help="a written `jaxseg benchmark` (else rendered here)")
    parser.add_argument("--steps", type=int, default=30)
    parser.add_argument(
        "--ablation", action="store_true", help="what each kind of augmentation adds, instead"
    )
    parser.add_argument("--relearn", action="store_true")
    parser.add_argument("--out", type=Path, default=harness.RESULTS / "transfer")
    args = parser.parse_args()
    args.started, args.figure, args.train, args.test = time.perf_counter(), "transfer", "", []
    command = "python experiments/transfer.py"
    sets = load_all(args)
    print(f"loaded {len(sets)} frame sets", flush=True)
    synthetic = [f"scene-{seed}" for seed in TRAIN_SEEDS]

    if args.ablation:
        return ablate(sets, synthetic, args, command)
    augmentation = Augmentation()  # every kind: fixed beforehand (the ablation measures each)
    everything = ["binB:0-7", "pencilcup:0-7", "lab-train:0-11", *synthetic]
    runs = {
        "all": everything,
        "no-pencilcup": [n for n in everything if not n.startswith("pencilcup")],
        "no-binB": [n for n in everything if not n.startswith("binB")],
    }
    learned = {
        name: learned_set(name, args, multi(sets, names, args, augmentation, command))
        for name, names in runs.items()
    }
    shipped = jaxseg.load_model(MODELS / "transfer-all.json")  # learned on every scene
    save_parameter_set(shipped, shipped_path("learned"))
    single = {name: jaxseg.load_model(MODELS / file).params for name, file in SINGLE.items()}
    paper = jaxseg.paper_params()
    cells = [  # (test on, held out, histograms, test, single, multi)
        ("pencilcup 8-14", True, "pencilcup:0-7", "pencilcup:8-14", "binB", "no-pencilcup"),
        ("binB 8-14", True, "binB:0-7", "binB:8-14", "pencilcup", "no-binB"),
        ("lab-test", False, "lab-train", "lab-test", "lab", "all"),
        ("venue-test", True, "lab-train", "venue-test", "lab", "all"),
        *[
            (f"synthetic scene {s} 8-14", True, f"scene-{s}:0-7", f"scene-{s}:8-14", "lab", "all")
            for s in TEST_SEEDS
        ],
    ]
    rows = []
    for label, held, hist, test, one, many in cells:
        scores = {
            "paper": f05(paper, sets[hist], sets[test]),
            "single-scene": f05(single[one], sets[hist], sets[test]),
            "multi-scene + augmentation": f05(learned[many][0], sets[hist], sets[test]),
        }
        rows.append(
            {
                "cell": label,
                "held_out": held,
                "single_from": one,
                "multi_set": many,
                **{k: v["f05"] for k, v in scores.items()},
                "scores": scores,
            }
        )
        print(rows[-1]["cell"], {k: round(v["f05"], 3) for k, v in scores.items()}, flush=True)
    write(args, rows, learned)


def ablate(sets, synthetic, args, command) -> None:
    """Each kind of augmentation alone and all together, learned on the synthetic training
    scenes and measured on the held-out synthetic scenes (their frames cross-validated)."""
    ablation = {}
    for arm, kinds in ARMS.items():
        augmentation = Augmentation(kinds=kinds) if kinds else None
        learn = multi(sets, synthetic, args, augmentation, command + " --ablation")
        _, info = learned_set(f"ablation-{arm}", args, learn)
        ablation[arm] = {"start": info["history"][0][2], "kept": info["kept_f05"]}
    arms = harness.table(
        ["augmentation", "held-out scenes F0.5, paper (start)", "learned (kept step)", "gain"],
        [[n, a["start"], a["kept"], a["kept"] - a["start"]] for n, a in ablation.items()],
    )
    markdown = (
        "**Augmentation** (learned on synthetic scenes "
        f"{', '.join(synthetic)}; F0.5 on held-out scenes "
        f"{', '.join(f'scene-{s}' for s in VAL_SEEDS)}, cross-validated)\n\n{arms}"
    )
    fig, ax = plt.subplots(figsize=(5, 3.4))
    ax.bar(list(ablation), [a["kept"] for a in ablation.values()], color="tab:green")
    ax.axhline(next(iter(ablation.values()))["start"], color="gray", ls=":", label="paper")
    ax.set_ylabel("held-out F0.5")
    ax.legend(fontsize=8)
    args.figure = "augmentation"
    harness.write_outputs(args, fig, markdown, {"arms": ablation})


def write(args, rows, learned) -> None:
    columns = ("paper", "single-scene", "multi-scene + augmentation")
    held = [row for row in rows if row["held_out"]]
    means = {c: float(np.mean([row[c] for row in held])) for c in columns}
    table = harness.table(
        ["test on", "held out", "single-scene learned on", "multi-scene set", *columns],
        [
            [r["cell"], "yes" if r["held_out"] else "no", r["single_from"], r["multi_set"]]
            + [r[c] for c in columns]
            for r in rows
        ]
        + [["mean over held-out cells", "", "", "", *means.values()]],
    )
    sets = harness.table(
        ["multi-scene set", "learned on", "held-out F0.5 start", "kept", "kept step"],
        [
            [n, info["data"], info["history"][0][2], info["kept_f05"], info["kept_step"]]
            for n, (_, info) in learned.items()
        ],
    )
    markdown = (
        f"**Transfer** (F0.5; histograms from the test scene's training frames)\n\n{table}\n\n"
        f"**Multi-scene sets** (early-stopped on held-out synthetic scenes)\n\n{sets}"
    )
    fig, ax = plt.subplots(figsize=(9, 3.8))
    harness.grouped_bars(
        ax, [r["cell"] for r in rows], {c: [r[c] for r in rows] for c in columns}, ylabel="F0.5"
    )
    ax.legend(fontsize=8, ncol=3, loc="upper left")
    ax.set_title("learned parameters on scenes they were not learned on")
    numbers = {"cells": rows, "mean_held_out": means}
    numbers["sets"] = {n: info for n, (_, info) in learned.items()}
    harness.write_outputs(args, fig, markdown, json.loads(json.dumps(numbers, default=float)))


if __name__ == "__main__":
    harness.run(main)
