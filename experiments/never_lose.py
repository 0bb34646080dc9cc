"""Default ``jaxseg learn`` (cross-validated: never loses in expectation) against the paper's
parameters, per scene: learn on frames 0-7, test on 8-14, the paired bootstrap interval of the
difference over the test frames.

    python experiments/never_lose.py [--scenes binB,pencilcup,synthetic-60,synthetic-61]
        [--learning-rate X] [--checkpoints 5,10,20,30] [--out JSON]

Real scenes are apc2016-mit-binB and apc2016-mit-pencilcup; ``synthetic-N`` is
``jaxseg.generate_scene(15, seed=N)``. Nothing is chosen on the test frames: the learn sees
frames 0-7 only. Writes experiments/results/never_lose.json after each scene (the scenes of
earlier runs kept, those run again replaced) and prints a line per scene.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jaxseg
from jaxseg.learn import LearnConfig, learn_parameters
from jaxseg.learn.crossval import hard_pairs, subset
from jaxseg.scores.metrics import summarize
from jaxseg.scores.stats import bootstrap_difference

REAL = {"binB": "apc2016-mit-binB", "pencilcup": "apc2016-mit-pencilcup"}
RESULT = Path(__file__).parent / "results" / "never_lose.json"


def scene_frames(name: str):
    """The 15 frames of a scene (real: its frames 0-14)."""
    if name in REAL:
        dataset = jaxseg.open_dataset(REAL[name])
        return [dataset[i] for i in jaxseg.select_frames(dataset, "0-14")]
    return list(jaxseg.generate_scene(15, seed=int(name.split("-")[1])))


def run_scene(name: str, config: LearnConfig) -> dict:
    prepared = jaxseg.prepare(scene_frames(name))
    train, test = subset(prepared, range(8)), subset(prepared, range(8, 15))
    started = time.perf_counter()
    learned = learn_parameters(train, config)
    seconds = time.perf_counter() - started
    model = learned.model
    paper = hard_pairs(model, test, jaxseg.paper_params())
    ours = hard_pairs(model, test, model.params)
    gain = bootstrap_difference([(paper, ours)])
    info = model.info
    return {
        "scene": name,
        "paper_f05": summarize(paper).f05,
        "learned_f05": summarize(ours).f05,
        "difference": gain.value,
        "ci95": [gain.low, gain.high],
        "chosen": info["chosen"],
        "kept_start": info["kept_start"],
        "cv_gain": info["cv_gain"],
        "cv_ci95": info["cv_ci95"],
        "cv_candidates": info["cv_candidates"],
        "learn_seconds": seconds,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", default="binB,pencilcup,synthetic-60,synthetic-61")
    parser.add_argument("--learning-rate", type=float, help="Adam's rate (default: learn's)")
    parser.add_argument("--checkpoints", help="comma-separated step counts (default: learn's)")
    parser.add_argument("--out", type=Path, default=RESULT, help=f"results (default {RESULT})")
    args = parser.parse_args()
    changes = {}
    if args.learning_rate is not None:
        changes["learning_rate"] = args.learning_rate
    if args.checkpoints is not None:
        changes["checkpoints"] = tuple(int(step) for step in args.checkpoints.split(","))
    config = LearnConfig(**changes)
    kept = json.loads(args.out.read_text())["scenes"] if args.out.exists() else []
    rows = {row["scene"]: row for row in kept}  # earlier scenes kept, those run now replaced
    for name in args.scenes.split(","):
        row = run_scene(name, config)
        rows[name] = row
        low, high = row["ci95"]
        print(
            f"{name:<14} paper {row['paper_f05']:.3f} learned {row['learned_f05']:.3f} "
            f"difference {row['difference']:+.3f} ({low:+.3f} .. {high:+.3f}); chosen "
            f"{row['chosen']!r} (CV gain {row['cv_gain']:+.3f}, 95 % {row['cv_ci95']}); "
            f"learn {row['learn_seconds']:.1f} s",
            flush=True,
        )
        args.out.parent.mkdir(parents=True, exist_ok=True)
        table = {"config": repr(config), "scenes": list(rows.values())}
        args.out.write_text(json.dumps(table, indent=1) + "\n")


if __name__ == "__main__":
    main()
