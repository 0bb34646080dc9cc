"""Fig. 10 of the paper: random-forest posteriors against the likelihoods (Bayes), everything
else the paper's configuration, with all six features and with colour and edge only.

    python experiments/fig10_forest.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14

The forest (scikit-learn, ``--trees`` trees, seeded by ``--seed``) is trained per bin on its
candidates and the shelf: 5000 pixels drawn per object from the training frames, inputs hue,
saturation and value instead of the colour code, plus the other features of the set.
"""

from __future__ import annotations

import dataclasses

import harness
import matplotlib.pyplot as plt
import numpy as np

from jaxseg import FEATURES
from jaxseg.console import whole_number
from jaxseg.constants import MAX_FOREST_TREES, MAX_REPEATS
from jaxseg.variants.forest import N_TREES, Forests, ForestSegmenter

FEATURE_SETS = {"all six": FEATURES, "colour+edge": ("color", "edge")}


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "fig10")
    parser.add_argument("--trees", type=whole_number(1, MAX_FOREST_TREES), default=N_TREES)
    parser.add_argument(
        "--leaf", type=whole_number(1), default=1, help="min_samples_leaf of the forests"
    )
    parser.add_argument(
        "--seeds", type=whole_number(1, MAX_REPEATS), default=3, help="forest seeds averaged"
    )
    args = harness.parse(parser, argv)
    train, tests = harness.setup(args)
    model = harness.fit(train)
    results = {split.label: {} for split in tests}
    runs = [(f, p) for f in FEATURE_SETS for p in ("likelihoods", "random forest")]

    def forest_segmenter(chosen, features, seed):
        forests = Forests(
            train.prepared.frames,
            train.prepared.features,
            use_features=FEATURE_SETS[features],
            seed=seed,
            n_trees=args.trees,
            min_samples_leaf=args.leaf,
        )
        return ForestSegmenter(chosen, forests)

    def run(item):
        features, posterior = item
        chosen = dataclasses.replace(model, features=FEATURE_SETS[features])
        seeds = range(args.seed, args.seed + (args.seeds if posterior == "random forest" else 1))
        for split in tests:
            evaluations = [
                harness.evaluate(
                    chosen,
                    split,
                    args,
                    segmenter=forest_segmenter(chosen, features, seed)
                    if posterior == "random forest"
                    else None,
                    description=f"{posterior} {features}",
                )
                for seed in seeds
            ]
            runs = [harness.scores(e) for e in evaluations]
            objects = [harness.per_object(e) for e in evaluations]
            results[split.label][f"{posterior}, {features}"] = {
                **{key: float(np.mean([r[key] for r in runs])) for key in runs[0]},
                "f05_std": float(np.std([r["f05"] for r in runs])),
                "objects": {
                    name: {"f05": float(np.mean([o[name]["f05"] for o in objects]))}
                    for name in objects[0]
                },
                "runs": runs,
            }

    harness.for_each(runs, "variants", args, run)

    fig, axes = plt.subplots(len(tests), 1, figsize=(8, 3.4 * len(tests)), squeeze=False)
    lines = []
    for row, (label, result) in enumerate(results.items()):
        names = list(result)
        series = harness.score_series([result[n] for n in names])
        harness.grouped_bars(axes[row, 0], names, series, ylabel=label)
        objects = list(result[names[0]]["objects"])
        lines.append(
            f"**{label}** (train {args.train}; {args.trees} trees; forest scores: means over "
            f"seeds {args.seed}-{args.seed + args.seeds - 1})"
        )
        lines.append(
            harness.table(
                [
                    "posterior",
                    "P",
                    "R",
                    "F0.5",
                    "F0.5 std",
                    "ms/frame",
                    *(harness.short(o, 14) for o in objects),
                ],
                [
                    [
                        n,
                        r["precision"],
                        r["recall"],
                        r["f05"],
                        r["f05_std"],
                        f"{r['ms_per_frame']:.0f}",
                        *(r["objects"][o]["f05"] for o in objects),
                    ]
                    for n, r in result.items()
                ],
            )
        )
        lines.append("(object columns: F0.5 of that object's pairs)\n")
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper left")
    fig.suptitle("Fig. 10: random forest against likelihoods", fontsize=10)
    fig.tight_layout()
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results})


if __name__ == "__main__":
    harness.run(main)
