"""Fig. 8 of the paper: each feature alone and each feature removed (paper post-processing).

    python experiments/fig8_features.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14

The histograms of all six features are learned once; a feature set only changes which of them
the posterior multiplies (``Model.features``), exactly as ``jaxseg fit --features`` would.
"""

from __future__ import annotations

import dataclasses

import harness
import matplotlib.pyplot as plt

from jaxseg import FEATURES


def feature_sets() -> dict[str, tuple[str, ...]]:
    sets = {"all six": FEATURES}
    sets |= {f"only {name}": (name,) for name in FEATURES}
    sets |= {f"without {name}": tuple(f for f in FEATURES if f != name) for name in FEATURES}
    return sets


def main(argv=None) -> None:
    args = harness.parse(harness.parser(__doc__, "fig8"), argv)
    train, tests = harness.setup(args)
    model = harness.fit(train)
    sets = feature_sets()
    results = {}
    for split in tests:

        def run(item, split=split):
            name, features = item
            evaluation = harness.evaluate(
                dataclasses.replace(model, features=features), split, args, description=name
            )
            return name, {**harness.scores(evaluation), "objects": harness.per_object(evaluation)}

        results[split.label] = dict(harness.for_each(list(sets.items()), split.label, args, run))

    fig, axes = plt.subplots(len(tests), 1, figsize=(10, 3.6 * len(tests)), squeeze=False)
    lines = []
    for row, (label, result) in enumerate(results.items()):
        names = list(result)
        series = harness.score_series([result[n] for n in names])
        ax = axes[row, 0]
        harness.grouped_bars(ax, names, series, ylabel=label)
        ax.axhline(result["all six"]["f05"], color="tab:green", lw=0.8, ls="--")
        objects = list(result["all six"]["objects"])
        lines.append(f"**{label}** (train {args.train})")
        lines.append(
            harness.table(
                ["features", "P", "R", "F0.5", *(harness.short(o, 14) for o in objects)],
                [
                    [
                        n,
                        r["precision"],
                        r["recall"],
                        r["f05"],
                        *(r["objects"][o]["f05"] for o in objects),
                    ]
                    for n, r in result.items()
                ],
            )
        )
        lines.append("(object columns: F0.5 of that object's pairs)\n")
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper left")
    fig.suptitle("Fig. 8: each feature alone, each feature removed", fontsize=10)
    fig.tight_layout()
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results})


if __name__ == "__main__":
    harness.run(main)
