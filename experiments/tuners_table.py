"""The table of experiments/tuners.py's results, with paired 95 % bootstrap intervals: reads
experiments/results/tuners/<scene>.json, scores again (off any clock) the paper's, the
gradient's and each tuner's best parameters on the training frames (cross-validated) and on the
test frames, and writes experiments/results/tuners/tuners.md.

    python experiments/tuners_table.py [--scenes binB,pencilcup,synthetic]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import provenance
import tuners

from jaxseg.core.params import describe, paper_params
from jaxseg.scores.metrics import summarize
from jaxseg.scores.stats import bootstrap_difference


def interval(pairs_a, pairs_b) -> str:
    """``+d (low .. high)`` of B - A over the frames, paired."""
    d = bootstrap_difference([(pairs_a, pairs_b)])
    if d.low is None:
        return f"{d.value:+.3f}"
    return f"{d.value:+.3f} ({d.low:+.3f} .. {d.high:+.3f})"


def seconds(value) -> str:
    return "never" if value is None else f"{value:.0f} s"


def scene_rows(record: dict) -> list[str]:
    """The Markdown rows of one scene: paper, gradient, each tuner at each budget."""
    record["summary"] = tuners.summary(record)
    names = record["parameters"]
    train, test = tuners.load_scene(record["scene"], record.get("seed", 0))
    models = tuners.held_out_models(train)

    def scored(params):
        cv = tuners.cross_validated_pairs(models, train, params)
        return cv, tuners.test_pairs(train, test, params)

    gradient = record["gradient"]
    base = scored(tuners.params_of(names, np.array(gradient["x"])))
    paper = scored(paper_params())
    budget = record["budget_seconds"]
    scene = record["scene"]
    rows = [
        f"| {scene} | paper | - | {record['paper']['cv']:.3f} | {record['paper']['test']:.3f} | "
        f"{interval(base[0], paper[0])} | {interval(base[1], paper[1])} | - | - |",
        f"| {scene} | gradient (learn defaults) | {gradient['seconds']:.0f} | "
        f"{gradient['kept_cv']:.3f} | {gradient['test']:.3f} | 0 | 0 | - | - |",
    ]
    for label, row in record["summary"].items():
        tuner, factor = label.split()
        spent = budget["1x"] if factor == "1x" else list(budget.values())[1]
        if factor != "1x":  # the long budget, as run (the cap may have cut it)
            factor = f"{spent / budget['1x']:.1f}x" + (
                " (capped)" if spent >= budget["cap"] else ""
            )
        cv, tested = scored(tuners.params_of(names, np.array(row["x"])))
        again = summarize(tested).f05, summarize(cv).f05
        assert np.allclose(again, (row["test"], row["cv"]), atol=1e-6), (label, again, row)
        rows.append(
            f"| {scene} | {tuner} {factor} | {spent:.0f} (best at {row['seconds_to_best']:.0f}) "
            f"| {row['cv']:.3f} | {row['test']:.3f} | {interval(base[0], cv)} | "
            f"{interval(base[1], tested)} | {seconds(row['gradient_reaches_at'])} | "
            f"{seconds(row['reaches_gradient_at'])} |"
        )
    return rows


def moved(record: dict, most: int = 4) -> str:
    """The parameters in which the best black-box point differs most from the gradient's (in
    box half-widths), with their natural values: paper -> gradient -> black box."""
    names, summary = record["parameters"], record["summary"]
    best = max(summary.values(), key=lambda row: row["cv"])
    half = np.array([record["box_half_width"][n] for n in names])
    apart = np.abs(np.array(best["x"]) - np.array(record["gradient"]["x"])) / half
    values = [
        describe(tuners.params_of(names, np.array(x)))
        for x in (tuners.start_vector(names), record["gradient"]["x"], best["x"])
    ]
    shown = [
        f"{names[i]} {values[0][names[i]]:.3g} -> {values[1][names[i]]:.3g} -> "
        f"{values[2][names[i]]:.3g}"
        for i in np.argsort(-apart)[:most]
    ]
    return "; ".join(shown)


def notes(record: dict) -> str:
    g, load = record["gradient"], record["load_average"]
    trials = ", ".join(f"{t} {r['trials']} trials" for t, r in record["tuners"].items())
    return (
        f"- {record['scene']}: learn stopped {g['stopped']} ({g['seconds_per_step']:.2f} s a "
        f"step, kept step {g['best_step']}; {g['cpu_seconds']:.0f} CPU s in {g['seconds']:.0f} "
        f"wall s; compiling, untimed: {record['warm_up_seconds']:.0f} s); {trials}; load average "
        f"{load['before'][0]:.1f} before, {load['after'][0]:.1f} after. Farthest from the "
        f"gradient's, the best black-box point's (paper -> gradient -> black box): {moved(record)}"
    )


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", default="binB,pencilcup,synthetic")
    parser.add_argument("--out", type=Path, default=tuners.RESULTS)
    parser.add_argument("--cap", type=float, default=900, help="the runs' --cap (for the header)")
    parser.add_argument(
        "--when", default="the three scenes ran at once, beside other work", help="for the note"
    )
    args = parser.parse_args(argv)
    records = [json.loads((args.out / f"{n}.json").read_text()) for n in args.scenes.split(",")]
    total = sum(r["warm_up_seconds"] + r["budget_seconds"]["1x"] for r in records)
    total += sum(2 * list(r["budget_seconds"].values())[1] for r in records)
    command = f"python experiments/tuners.py --scenes {args.scenes} --cap {args.cap:g}"
    lines = [
        f"<!-- {command} ; {total:.0f} s ; commit {provenance.commit()} -->",
        "",
        "| scene | method | seconds | CV F0.5 (0-7) | test F0.5 (8-14) | CV minus gradient "
        "(95 % CI) | test minus gradient (95 % CI) | gradient reaches this CV | this reaches "
        "the gradient's CV |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for record in records:
        lines += scene_rows(record)
    lines += ["", f"Seconds: wall clock on the shared 2-core machine ({args.when}).", ""]
    lines += map(notes, records)
    text = "\n".join(lines) + "\n"
    (args.out / "tuners.md").write_text(text)
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
