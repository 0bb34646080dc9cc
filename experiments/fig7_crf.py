"""Fig. 7 of the paper: the CRF baseline on training and test frames by leaf-size
regularisation.

    python experiments/fig7_crf.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14

The baseline: random-forest unaries on raw RGB-D (red, green, blue, depth in metres; trained per
bin, 5000 pixels per object) and a Potts graph cut (neighbours share a label with p 0.99); each
object's segment is all of its labelled pixels, no selection or post-processing. The forest's
``min_samples_leaf`` is swept; the paper's method (likelihoods, paper configuration) on the test
frames is drawn for comparison.
"""

from __future__ import annotations

import harness
import matplotlib.pyplot as plt

from jaxseg import SegmentConfig
from jaxseg.console import whole_number
from jaxseg.variants.forest import N_TREES, Forests, ForestSegmenter

CRF = SegmentConfig("graph_cut", "all", convex=False, shrink=False, greedy=False)


def leaf_sizes(text: str) -> list[int]:
    """An argparse type: comma-separated whole numbers >= 1.

    >>> leaf_sizes("1,5")
    [1, 5]
    """
    return [whole_number(1)(value) for value in text.split(",")]


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "fig7")
    parser.add_argument(
        "--leaves", type=leaf_sizes, default="1,5,25,125,625", help="min_samples_leaf values"
    )
    parser.add_argument("--trees", type=whole_number(1), default=N_TREES)
    args = harness.parse(parser, argv)
    leaves = args.leaves
    train, tests = harness.setup(args)
    model = harness.fit(train)
    splits = [train, *tests]
    results = {split.label: {} for split in splits}

    def run(leaf):
        forests = Forests(
            train.prepared.frames,
            train.prepared.features,
            kind="raw",
            seed=args.seed,
            n_trees=args.trees,
            min_samples_leaf=leaf,
        )
        segmenter = ForestSegmenter(model, forests, CRF)
        for split in splits:
            evaluation = harness.evaluate(
                model, split, args, segmenter=segmenter, description=f"leaf {leaf}"
            )
            results[split.label][leaf] = harness.scores(evaluation)

    harness.for_each(leaves, "leaf sizes", args, run)
    ours = {split.label: harness.scores(harness.evaluate(model, split, args)) for split in tests}

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for index, split in enumerate(splits):
        role = "train" if index == 0 else "test"
        values = [results[split.label][leaf]["f05"] for leaf in leaves]
        ax.plot(leaves, values, "o-", label=f"CRF, {role} {split.label}")
    for label, score in ours.items():
        ax.axhline(score["f05"], ls="--", lw=1, color="gray")
        ax.text(leaves[0], score["f05"] + 0.01, f"paper's method, {label}", fontsize=7)
    ax.set_xscale("log")
    ax.set_xlabel("min_samples_leaf of the random forest")
    ax.set_ylabel("F0.5")
    ax.set_ylim(0, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("Fig. 7: CRF baseline, train vs test by regularisation", fontsize=10)
    lines = [f"CRF baseline (raw RGB-D random forest + Potts 0.99), train {args.train}"]
    rows = []
    for index, split in enumerate(splits):
        role = "train" if index == 0 else "test"
        for leaf in leaves:
            r = results[split.label][leaf]
            rows.append([f"{role} {split.label}", leaf, r["precision"], r["recall"], r["f05"]])
    for label, r in ours.items():
        rows.append([f"paper's method, test {label}", "-", r["precision"], r["recall"], r["f05"]])
    lines.append(harness.table(["frames", "min_samples_leaf", "P", "R", "F0.5"], rows))
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results, "ours": ours})


if __name__ == "__main__":
    harness.run(main)
