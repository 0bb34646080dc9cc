"""Fig. 4 of the paper: precision, recall and F0.5 per object and per number of objects in the
bin, for the paper's configuration.

    python experiments/fig4_objects.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14
    python experiments/fig4_objects.py --train synthetic:0-23 --test synthetic:24-47
"""

from __future__ import annotations

from collections import defaultdict

import harness
import matplotlib.pyplot as plt

from jaxseg import summarize


def by_object_count(split, evaluation) -> dict[int, dict]:
    """Scores of the pairs grouped by how many objects their bin holds (its candidates)."""
    count = {frame.name: len(frame.candidates) for frame in split.prepared.frames}
    groups = defaultdict(list)
    for pair in evaluation.pairs:
        groups[count[pair.frame]].append(pair)
    return {n: summarize(groups[n])._asdict() for n in sorted(groups)}


def main(argv=None) -> None:
    args = harness.parse(harness.parser(__doc__, "fig4"), argv)
    train, tests = harness.setup(args)
    model = harness.fit(train)
    results = {}
    for split in tests:
        evaluation = harness.evaluate(model, split, args)
        results[split.label] = {
            "all": harness.scores(evaluation),
            "objects": harness.per_object(evaluation),
            "object_count": by_object_count(split, evaluation),
        }

    fig, axes = plt.subplots(
        len(tests), 2, figsize=(10, 3.4 * len(tests)), squeeze=False, width_ratios=(3, 1)
    )
    lines = []
    for row, (label, result) in enumerate(results.items()):
        objects = result["objects"]
        names = list(objects)
        series = harness.score_series([objects[name] for name in names])
        harness.grouped_bars(
            axes[row, 0], [harness.short(n) for n in names], series, ylabel=f"{label}"
        )
        axes[row, 0].set_title(f"per object (all: F0.5 {result['all']['f05']:.3f})", fontsize=9)
        counts = result["object_count"]
        series = harness.score_series([counts[n] for n in counts])
        harness.grouped_bars(axes[row, 1], [str(n) for n in counts], series, ylabel="")
        axes[row, 1].set_title("per number of objects in the bin", fontsize=9)
        axes[row, 1].tick_params(axis="x", rotation=0)
        lines.append(f"**{label}** (train {args.train}): all pairs")
        lines.append(
            harness.table(
                ["object", "P", "R", "F0.5", "pairs"],
                [
                    [name, v["precision"], v["recall"], v["f05"], v["n_pairs"]]
                    for name, v in objects.items()
                ]
                + [
                    [
                        "**all**",
                        result["all"]["precision"],
                        result["all"]["recall"],
                        result["all"]["f05"],
                        result["all"]["pairs"],
                    ]
                ],
            )
        )
        lines.append("")
        lines.append(
            harness.table(
                ["objects in the bin", "P", "R", "F0.5", "pairs"],
                [
                    [n, v["precision"], v["recall"], v["f05"], v["n_pairs"]]
                    for n, v in counts.items()
                ],
            )
        )
        lines.append("")
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper left")
    fig.suptitle("Fig. 4: paper configuration, per object and per number of objects", fontsize=10)
    fig.tight_layout()
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results})


if __name__ == "__main__":
    harness.run(main)
