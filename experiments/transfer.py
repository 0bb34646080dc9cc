"""Transfer of learned parameters to scenes they were not learned on: learn-on -> test-on,
for the paper's parameters, single-scene learning and multi-scene learning with augmentation.

    python experiments/transfer.py [--benchmark WAREHOUSE] [--steps 40] [--relearn]

Multi-scene sets are learned (``jaxseg.learn_scenes``) on five varied synthetic scenes
(``jaxseg.generate_scene``, seeds 1-5, 6 frames each) and 12 lab-train frames, in several
variants (learning rate, trust, frozen parameters, kinds of augmentation); every 10 steps each
variant is scored on four held-out scenes, each cross-validated on its own frames: binB 0-7,
pencilcup 0-7 and synthetic scenes 50 and 51. The variant and step of each set are chosen by
the mean over the held-out scenes it may see: without pencilcup (for the pencilcup cell),
without binB (for binB's), and with both (transfer-all.json: once shipped as ``--params
learned``, withdrawn after it lost on a real held-out scene). No test frame
is seen by learning or choosing.

Every cell fits the histograms on the test scene's own training frames (real scenes 0-7, the
benchmark's lab-train, a synthetic scene's frames 0-7) and scores the hard pipeline on its test
frames (8-14, lab-test / venue-test, 8-14). Single-scene models are the committed ones
(experiments/models/{binB,pencilcup,benchmark}-learned.json). The sweep is cached in
experiments/results/transfer/sweep.json and reused unless --relearn.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import harness
import jax.numpy as jnp
import matplotlib.pyplot as plt
import numpy as np

import jaxseg
from jaxseg.learn import LearnConfig
from jaxseg.learn.augment import GEOMETRIC, KINDS, PHOTOMETRIC, Augmentation
from jaxseg.learn.scenes import Scene, learn_scenes
from jaxseg.parameter_sets.sets import parameter_set, save_parameter_set
from jaxseg.synthetic import generate_split
from jaxseg.synthetic.scenes import generate_scene

MODELS = Path(__file__).resolve().parent / "models"
BINB, PENCILCUP = "apc2016-mit-binB", "apc2016-mit-pencilcup"
TRAIN_SEEDS, VAL_SEEDS, TEST_SEEDS = (1, 2, 3, 4, 5), (50, 51), (100, 101)
TRAIN_SCENES = (*(f"scene-{seed}" for seed in TRAIN_SEEDS), "lab-train:0-11")
SYNTHETIC_VAL = tuple(f"scene-{seed}" for seed in VAL_SEEDS)
VAL_SCENES = ("binB:0-7", "pencilcup:0-7", *SYNTHETIC_VAL)
PURPOSES = {"no-pencilcup": ("binB:0-7",), "no-binB": ("pencilcup:0-7",), "all": VAL_SCENES[:2]}
EVERY = 10
SHARP = ("sigma_hue", "sigma_achromatic", "sigma_height3d", "sigma_height2d")
SHARP += ("p_uni_height3d", "p_uni_height2d")
SHELF = ("shelf_prior",)
VARIANTS = {  # name -> (LearnConfig settings, augmentation kinds)
    "all kinds, lr 0.05": ({"learning_rate": 0.05}, KINDS),
    "all kinds, lr 0.02": ({"learning_rate": 0.02}, KINDS),
    "all kinds, lr 0.1, trust": ({"learning_rate": 0.1, "learn_trust": True}, KINDS),
    "all kinds, lr 0.05, sharp ones frozen": ({"learning_rate": 0.05, "frozen": SHARP}, KINDS),
    "no augmentation, lr 0.05": ({"learning_rate": 0.05}, ()),
    "photometric, lr 0.05": ({"learning_rate": 0.05}, PHOTOMETRIC),
    "geometric, lr 0.05": ({"learning_rate": 0.05}, GEOMETRIC),
    # added after the sweep above showed pencilcup 0-7 going to F0.5 0 in every variant, and
    # resetting one parameter at a time found the shelf prior (3 -> 10.6) the cause: these
    # were made with pencilcup's training frames in view, so no set for pencilcup uses them
    "all kinds, lr 0.05, shelf prior frozen": ({"learning_rate": 0.05, "frozen": SHELF}, KINDS),
    "all kinds, lr 0.1, shelf prior frozen": ({"learning_rate": 0.1, "frozen": SHELF}, KINDS),
}
INFORMED_BY = {name: "pencilcup:0-7" for name in VARIANTS if "shelf prior frozen" in name}
SCENE_FRAMES = 6  # frames of each synthetic training and validation scene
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


def as_lists(params: jaxseg.Params) -> dict:
    return {key: np.asarray(value).tolist() for key, value in params._asdict().items()}


def from_lists(values: dict) -> jaxseg.Params:
    return jaxseg.Params(**{key: jnp.asarray(v, jnp.float32) for key, v in values.items()})


def run_variant(sets, settings: dict, aug_kinds, args) -> list[dict]:
    """One multi-scene run over the training scenes: every validation's parameters and
    per-held-out-scene F0.5 (step 0: the paper's parameters)."""
    train = [Scene(name, sets[name]) for name in TRAIN_SCENES]
    val = [Scene(name, sets[name]) for name in VAL_SCENES]
    config = LearnConfig(
        steps=args.steps, batch_size=2, eval_every=EVERY, patience=10**6, **settings
    )
    records = []

    def record(params, scores):
        step = EVERY * len(records)
        records.append({"step": step, "params": as_lists(params), "scores": scores})
        shown = ", ".join(f"{name} {value:.3f}" for name, value in scores.items())
        print(f"  step {step}: {shown}", flush=True)

    augmentation = Augmentation(kinds=aug_kinds) if aug_kinds else None
    learn_scenes(train, config, val=val, augmentation=augmentation, on_scores=record)
    return records


def sweep(sets, args) -> dict[str, list[dict]]:
    """Every variant's validations (cached in experiments/results/transfer/sweep.json)."""
    path = args.out / "sweep.json"
    done = json.loads(path.read_text()) if path.exists() and not args.relearn else {}
    for name, (settings, kinds) in VARIANTS.items():
        if name not in done:
            print(name, flush=True)
            done[name] = run_variant(sets, settings, kinds, args)
            path.write_text(json.dumps(done))
    return done


def choose(runs: dict[str, list[dict]], scenes) -> dict:
    """The (variant, step) with the best mean F0.5 over the held-out ``scenes`` (the earliest
    and first on ties, so the paper's parameters where nothing beats them), among the variants
    not designed with another scene in view (``INFORMED_BY``)."""
    best = None
    for name, records in runs.items():
        if name in INFORMED_BY and INFORMED_BY[name] not in scenes:
            continue  # designed with a scene in view that this choice must not see
        for record in records:
            mean = float(np.mean([record["scores"][scene] for scene in scenes]))
            if best is None or mean > best["mean"] + 1e-9:
                best = {"variant": name, "step": record["step"], "mean": mean, **record}
    paper = float(np.mean([next(iter(runs.values()))[0]["scores"][s] for s in scenes]))
    return {**best, "paper_mean": paper, "selected_on": list(scenes)}


def f05(params, train: jaxseg.Prepared, test: jaxseg.Prepared) -> dict:
    model = jaxseg.fit_model(train.frames, train.features, params=params)
    summary = jaxseg.evaluate(model, test).summary
    return {"precision": summary.precision, "recall": summary.recall, "f05": summary.f05}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--benchmark", help="a written `jaxseg benchmark` (else rendered here)")
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--relearn", action="store_true")
    parser.add_argument("--out", type=Path, default=harness.RESULTS / "transfer")
    args = parser.parse_args()
    args.started, args.figure, args.train, args.test = time.perf_counter(), "transfer", "", []
    command = "python experiments/transfer.py"
    sets = load_all(args)
    print(f"loaded {len(sets)} frame sets", flush=True)

    runs = sweep(sets, args)
    learned = {}
    for purpose, real_val in PURPOSES.items():
        choice = choose(runs, (*real_val, *SYNTHETIC_VAL))
        info = {
            "command": command,
            "scenes": list(TRAIN_SCENES),
            "data": ", ".join(TRAIN_SCENES),
            "scenes_are": "scene-N: jaxseg.generate_scene(6, seed=N) at 640x480; lab-train:0-11: "
            "the first 12 lab-train frames of jaxseg benchmark (seed 0); held out: binB:0-7 and "
            "pencilcup:0-7 (apc2016-mit-*, cross-validated), scene-50/51 (6 frames each)",
            "selected_on": choice["selected_on"],
            "variant": choice["variant"],
            "kept_step": choice["step"],
            "held_out_f05": choice["mean"],
            "held_out_f05_paper": choice["paper_mean"],
        }
        params = from_lists(choice["params"])
        save_parameter_set(parameter_set(params, info), MODELS / f"transfer-{purpose}.json")
        learned[purpose] = (params, info)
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
    write(args, rows, learned, runs)


def variant_row(name, records) -> list:
    best = max(records, key=lambda r: np.mean(list(r["scores"].values())))
    scores = [best["scores"][scene] for scene in VAL_SCENES]
    return [name, best["step"], *scores, float(np.mean(scores))]


def write(args, rows, learned, runs) -> None:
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
        ["multi-scene set", "selected on (held out)", "variant", "step", "held-out F0.5", "paper"],
        [
            [n, ", ".join(i["selected_on"]), i["variant"], i["kept_step"], i["held_out_f05"]]
            + [i["held_out_f05_paper"]]
            for n, (_, i) in learned.items()
        ],
    )
    variants = harness.table(
        ["variant", "best step", *VAL_SCENES, "mean"],
        [variant_row(name, records) for name, records in runs.items()],
    )
    markdown = (
        f"**Transfer** (F0.5; histograms from the test scene's training frames)\n\n{table}\n\n"
        f"**Multi-scene sets** (learned on {', '.join(TRAIN_SCENES)}; variant and step chosen "
        f"by the mean F0.5 on held-out scenes, cross-validated on their frames)\n\n{sets}\n\n"
        f"**Variants** (each at its best step by the mean over the four held-out scenes; "
        f"step 0 is the paper's parameters)\n\n{variants}"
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
