"""Fig. 9a of the paper: every labelling (max, max smooth, simple graph cut, graph cut with
depth edges) with every selection (all, largest, max smooth); convexity, shrinking and greedy
relabelling on, as in the paper's configuration.

    python experiments/fig9a_labelling_selection.py --train apc2016-mit-binB:0-7 \\
        --test apc2016-mit-binB:8-14

The graph cuts take seconds per frame (alpha-expansion with PyMaxflow), the others
milliseconds: the table gives the time per frame of each variant on this machine.
"""

from __future__ import annotations

import itertools

import harness
import matplotlib.pyplot as plt
import numpy as np

from jaxseg import SegmentConfig
from jaxseg.segments.shapes import LABELLINGS, SELECTIONS


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "fig9a")
    parser.add_argument("--labellings", default=",".join(LABELLINGS))
    args = harness.parse(parser, argv)
    labellings = args.labellings.split(",")
    train, tests = harness.setup(args)
    model = harness.fit(train)
    grid = list(itertools.product(labellings, SELECTIONS))
    results = {}
    for split in tests:

        def run(item, split=split):
            labelling, selection = item
            config = SegmentConfig(labelling=labelling, selection=selection)
            evaluation = harness.evaluate(
                model, split, args, config, description=f"{labelling}/{selection}"
            )
            return f"{labelling}/{selection}", harness.scores(evaluation)

        results[split.label] = dict(harness.for_each(grid, split.label, args, run))

    fig, axes = plt.subplots(
        1, len(tests), figsize=(5.2 * len(tests), 3.8), squeeze=False, layout="constrained"
    )
    lines = []
    for column, (label, result) in enumerate(results.items()):
        f05 = np.array(
            [[result[f"{lab}/{sel}"]["f05"] for sel in SELECTIONS] for lab in labellings]
        )
        ax = axes[0, column]
        image = ax.imshow(f05, vmin=0, vmax=1, cmap="viridis")
        for (i, j), value in np.ndenumerate(f05):
            ax.text(
                j,
                i,
                f"{value:.3f}",
                ha="center",
                va="center",
                fontsize=9,
                color="black" if value > 0.6 else "white",
            )
        ax.set_xticks(range(len(SELECTIONS)), SELECTIONS, fontsize=8)
        ax.set_yticks(range(len(labellings)), labellings, fontsize=8)
        ax.set_xlabel("selection", fontsize=8)
        ax.set_ylabel("labelling", fontsize=8)
        ax.set_title(f"F0.5, {label}", fontsize=9)
        lines.append(f"**{label}** (train {args.train}; convex, shrink, greedy on)")
        lines.append(
            harness.table(
                ["labelling", "selection", "P", "R", "F0.5", "ms/frame"],
                [
                    [
                        *key.split("/"),
                        r["precision"],
                        r["recall"],
                        r["f05"],
                        f"{r['ms_per_frame']:.0f}",
                    ]
                    for key, r in result.items()
                ],
            )
        )
        lines.append("")
    fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8)
    fig.suptitle("Fig. 9a: labelling x selection (convex, shrink, greedy on)", fontsize=10)
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results})


if __name__ == "__main__":
    harness.run(main)
