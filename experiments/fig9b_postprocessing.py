"""Fig. 9b of the paper: every on/off combination of convexity, shrinking and greedy
relabelling (max smooth labelling and selection).

    python experiments/fig9b_postprocessing.py --train apc2016-mit-binB:0-7 \\
        --test apc2016-mit-binB:8-14
"""

from __future__ import annotations

import itertools

import harness
import matplotlib.pyplot as plt

from jaxseg import SegmentConfig


def name(convex: bool, shrink: bool, greedy: bool) -> str:
    parts = [
        part for part, on in (("convex", convex), ("shrink", shrink), ("greedy", greedy)) if on
    ]
    return "+".join(parts) or "none"


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "fig9b")
    parser.add_argument("--labelling", default="max_smooth")
    args = harness.parse(parser, argv)
    train, tests = harness.setup(args)
    model = harness.fit(train)
    combinations = list(itertools.product((False, True), repeat=3))
    results = {}
    for split in tests:

        def run(flags, split=split):
            config = SegmentConfig(args.labelling, "max_smooth", *flags)
            evaluation = harness.evaluate(model, split, args, config, description=name(*flags))
            return name(*flags), harness.scores(evaluation)

        results[split.label] = dict(harness.for_each(combinations, split.label, args, run))

    fig, axes = plt.subplots(len(tests), 1, figsize=(8, 3.4 * len(tests)), squeeze=False)
    lines = []
    for row, (label, result) in enumerate(results.items()):
        names = list(result)
        series = harness.score_series([result[n] for n in names])
        harness.grouped_bars(axes[row, 0], names, series, ylabel=label)
        lines.append(f"**{label}** (train {args.train}; labelling {args.labelling})")
        lines.append(
            harness.table(
                ["post-processing", "P", "R", "F0.5", "ms/frame"],
                [
                    [n, r["precision"], r["recall"], r["f05"], f"{r['ms_per_frame']:.0f}"]
                    for n, r in result.items()
                ],
            )
        )
        lines.append("")
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper left")
    fig.suptitle("Fig. 9b: post-processing combinations", fontsize=10)
    fig.tight_layout()
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results})


if __name__ == "__main__":
    harness.run(main)
