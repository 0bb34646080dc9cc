"""From how many labelled frames does learning pay? Paper vs learned parameters with 1, 2, 4
and 8 labelled training frames, scored on the test frames.

    python experiments/label_budget.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14
    python experiments/label_budget.py --name synthetic-scene --train scene:1:8 \\
        --test scene:1:15 --test-frames 8-14

For each budget k, ``--draws`` random k-frame subsets of the training frames (seeded; every
subset where there are fewer) are drawn. On each: the paper's parameters with histograms fitted
on the k frames, and ``jaxseg.learn_parameters`` (its default config) on the same k frames.
Reported per k: mean paper F0.5, mean learned F0.5, and the mean difference with its paired 95 %
bootstrap interval over the test frames (each resample of test frames used for every draw).
Learning cross-validates leave-one-frame-out, so it needs at least 2 frames: with 1 frame only
the paper's parameters are scored (what a user with one labelled frame gets: learn refuses).
Writes results/label_budget/<name>.json, .md and .png.
"""

from __future__ import annotations

import itertools
import time
from math import comb

import harness
import matplotlib.pyplot as plt
import numpy as np
import research_data as data

import jaxseg
from jaxseg.scores.stats import bootstrap_difference, bootstrap_f05

BUDGETS = (1, 2, 4, 8)
MIN_LEARN_FRAMES = 2  # learn_parameters' leave-one-out needs two frames


def draws(n_frames: int, k: int, count: int, seed: int) -> list[tuple[int, ...]]:
    """``count`` distinct k-subsets of range(n_frames), seeded (all of them where there are no
    more than ``count``), each sorted.

    >>> draws(8, 8, 3, 0)
    [(0, 1, 2, 3, 4, 5, 6, 7)]
    >>> len(draws(8, 2, 3, 0)), len(set(draws(8, 2, 3, 0)))
    (3, 3)
    """
    if comb(n_frames, k) <= count:
        return list(itertools.combinations(range(n_frames), k))
    rng = np.random.default_rng([seed, k])
    chosen: list[tuple[int, ...]] = []
    while len(chosen) < count:
        pick = tuple(sorted(int(i) for i in rng.choice(n_frames, k, replace=False)))
        if pick not in chosen:
            chosen.append(pick)
    return chosen


def run_draw(train, test, indices, args) -> dict:
    """Paper and (with enough frames) learned parameters fitted on the frames ``indices``."""
    split = data.subset(train, indices, f"{train.label} {list(indices)}")
    paper = jaxseg.evaluate(harness.fit(split), test.prepared)
    row = {"frames": list(indices), "paper": round(paper.summary.f05, 6), "paper_pairs": paper}
    if len(indices) < MIN_LEARN_FRAMES:
        return row | {"learned": None, "learn_seconds": None}
    start = time.perf_counter()
    learned = jaxseg.learn_parameters(split.prepared)
    seconds = round(time.perf_counter() - start, 1)
    scored = jaxseg.evaluate(learned.model, test.prepared)
    difference = bootstrap_difference([(paper.pairs, scored.pairs)])
    return row | {
        "learned": round(scored.summary.f05, 6),
        "learned_pairs": scored,
        "difference": data.interval_json(difference),
        "learn_seconds": seconds,
        "stopped": learned.stopped,
    }


def budget_summary(rows: list[dict]) -> dict:
    """Means over a budget's draws, and the mean difference's paired interval."""
    paper = [row["paper_pairs"].pairs for row in rows]
    summary = {
        "draws": len(rows),
        "paper": round(float(np.mean([row["paper"] for row in rows])), 6),
        "paper_ci95": data.interval_json(bootstrap_f05(paper[:1]))["ci95"]
        if len(rows) == 1
        else None,
    }
    if rows[0]["learned"] is None:
        return summary | {
            "learned": None,
            "difference": None,
            "note": "learn needs >= 2 frames (leave-one-out): paper only",
        }
    pairs = [(row["paper_pairs"].pairs, row["learned_pairs"].pairs) for row in rows]
    return summary | {
        "learned": round(float(np.mean([row["learned"] for row in rows])), 6),
        "difference": data.mean_difference(pairs),
        "learn_seconds": round(float(np.mean([row["learn_seconds"] for row in rows])), 1),
    }


def plot(budgets: dict, title: str):
    """Paper and learned F0.5 against the number of labelled frames (each draw a dot, the
    mean a line), and the mean difference with its interval."""
    fig, (left, right) = plt.subplots(1, 2, figsize=(9, 3.4))
    ks = [int(k) for k in budgets]
    for key, color in (("paper", "tab:blue"), ("learned", "tab:orange")):
        xs = [k for k in ks if budgets[str(k)]["summary"][key] is not None]
        left.plot(
            xs,
            [budgets[str(k)]["summary"][key] for k in xs],
            "-s",
            color=color,
            label=f"{key} (mean)",
        )
        for k in xs:
            values = [row[key] for row in budgets[str(k)]["draws"]]
            left.plot([k] * len(values), values, "o", ms=3, color=color, alpha=0.5)
    left.set_xscale("log", base=2)
    left.set_xticks(ks, [str(k) for k in ks])
    left.set_xlabel("labelled training frames")
    left.set_ylabel("test F0.5")
    left.legend(fontsize=8)
    left.grid(alpha=0.3)
    shown = [k for k in ks if budgets[str(k)]["summary"]["difference"] is not None]
    for k in shown:
        d = budgets[str(k)]["summary"]["difference"]
        low, high = d["ci95"] or (d["value"], d["value"])
        right.errorbar(
            k,
            d["value"],
            yerr=[[d["value"] - low], [high - d["value"]]],
            fmt="o",
            color="tab:orange",
            capsize=3,
        )
    right.axhline(0, color="k", lw=0.8)
    right.set_xscale("log", base=2)
    right.set_xticks(ks, [str(k) for k in ks])
    right.set_xlabel("labelled training frames")
    right.set_ylabel("learned - paper (95 % paired)")
    right.grid(alpha=0.3)
    fig.suptitle(f"{title}: label budget", fontsize=10)
    fig.tight_layout()
    return fig


def report(budgets: dict) -> str:
    rows = []
    for k, budget in budgets.items():
        s = budget["summary"]
        d = s["difference"]
        gain = (
            "learn refuses (< 2 frames)"
            if d is None
            else (
                f"{d['value']:+.3f} ({d['ci95'][0]:+.3f} .. {d['ci95'][1]:+.3f})"
                if d["ci95"]
                else f"{d['value']:+.3f}"
            )
        )
        learned = "-" if s["learned"] is None else f"{s['learned']:.3f}"
        rows.append([k, s["draws"], f"{s['paper']:.3f}", learned, gain])
    return harness.table(["frames", "draws", "paper F0.5", "learned F0.5", "learned - paper"], rows)


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "label_budget")
    parser.add_argument("--draws", type=int, default=3, help="subsets per budget (default 3)")
    parser.add_argument("--budgets", default=",".join(map(str, BUDGETS)))
    parser.add_argument("--test-frames", help="frames of the --test set to score (e.g. 8-14)")
    args = parser.parse_args(argv)
    args.test = args.test or ["apc2016-mit-binB:8-14"]
    if len(args.test) != 1:
        raise jaxseg.JaxsegError("give one --test set")
    args.name = args.name or args.train.partition(":")[0].split("/")[-1]
    args.out = args.out or harness.RESULTS / "label_budget"
    args.figure = args.name if args.figure == "label_budget" else args.figure
    harness.check_outputs(args.out, args.figure, args.force)
    args.started = time.perf_counter()
    budgets = [int(k) for k in args.budgets.split(",")]
    train = data.load(args.train, args)
    test = data.load(args.test[0], args)
    if args.test_frames:
        first, _, last = args.test_frames.partition("-")
        test = data.subset(test, range(int(first), int(last or first) + 1), args.test_frames)
    overlap = {f.name for f in train.prepared.frames} & {f.name for f in test.prepared.frames}
    if overlap:
        raise jaxseg.JaxsegError(f"the test frames include training frame {sorted(overlap)[0]}")
    if max(budgets) > len(train.prepared.frames):
        raise jaxseg.JaxsegError(f"a budget of {max(budgets)} frames > the training frames")
    results = {}
    for k in run_order(budgets):
        chosen = draws(len(train.prepared.frames), k, args.draws, args.seed)
        rows = harness.for_each(
            chosen, f"{k} frames", args, lambda d: run_draw(train, test, d, args)
        )
        summary = budget_summary(rows)
        for row in rows:
            row.pop("paper_pairs")
            row.pop("learned_pairs", None)
        results[str(k)] = {"summary": summary, "draws": rows}
        print(f"{k} frames: {summary}", flush=True)
        shown = {str(b): results[str(b)] for b in budgets if str(b) in results}
        numbers = {"scene": args.name, "complete": len(shown) == len(budgets), "budgets": shown}
        harness.write_outputs(args, plot(shown, args.name), report(shown), numbers)


def run_order(budgets: list[int]) -> list[int]:
    """The budgets in the order they are run (and written as they finish): those too small to
    learn, then the largest, then the rest from the smallest.

    >>> run_order([1, 2, 4, 8])
    [1, 8, 2, 4]
    """
    small = [k for k in budgets if k < MIN_LEARN_FRAMES]
    rest = [k for k in budgets if k >= MIN_LEARN_FRAMES]
    return small + rest[-1:] + rest[:-1]


if __name__ == "__main__":
    harness.run(main)
