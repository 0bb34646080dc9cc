"""Fig. 6 of the paper: more candidates than objects in the bin. Each test frame's candidate
list gets k random extra names of known objects that are not in it (k = 0..20, seeded, several
seeds averaged); paper configuration.

    python experiments/fig6_extra_candidates.py --train apc2016-mit-binB:0-7 \\
        --test apc2016-mit-binB:8-14 --distractors apc2016-mit-pencilcup:0-7 \\
        --synthetic-distractors 20

Extra names must be objects the model knows. A data set with few objects (apc2016-mit-binB
shows 4, all in every frame) has none to spare, so the model is extended (``--distractors``:
the objects of other labelled data sets; ``--synthetic-distractors N``: N random synthetic
objects, rendered by the demo generator and fitted on 3 frames each); the data set's own
objects and shelf keep their histograms.
"""

from __future__ import annotations

import harness
import matplotlib.pyplot as plt
import numpy as np

from jaxseg.console import whole_number
from jaxseg.variants.extras import add_extra_candidates, with_objects


def taken_by_extras(frames, evaluation, k: int) -> float:
    """The share of the labelled objects' pixels that lie in the extra candidates' segments."""
    taken = total = 0
    for frame, result in zip(frames, evaluation.results):
        truth = np.logical_or.reduce(list(frame.masks.values()))
        masks = result.full_masks()
        extras = (
            [masks[name] for name in frame.candidates[len(frame.candidates) - k :]] if k else []
        )
        taken += int((np.logical_or.reduce(extras) & truth).sum()) if extras else 0
        total += int(truth.sum())
    return taken / max(total, 1)


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "fig6")
    parser.add_argument("--max-extra", type=whole_number(0), default=20)
    parser.add_argument(
        "--seeds", type=whole_number(1), default=3, help="random draws averaged per k"
    )
    parser.add_argument("--distractors", action="append", default=[], metavar="DATA[:FRAMES]")
    parser.add_argument("--synthetic-distractors", type=whole_number(0), default=0, metavar="N")
    args = harness.parse(parser, argv)
    train, tests = harness.setup(args)
    model = harness.fit(train)
    for spec in args.distractors:
        model = with_objects(model, harness.fit(harness.load(spec, args)))
    if args.synthetic_distractors:
        model = with_objects(model, harness.distractor_model(args.synthetic_distractors, args.seed))
    spare = min(
        len(set(model.objects) - {"shelf"} - set(frame.candidates))
        for split in tests
        for frame in split.prepared.frames
    )
    counts = list(range(min(args.max_extra, spare) + 1))
    if len(counts) <= args.max_extra:
        print(f"note: the model knows only {spare} spare objects per frame; k stops there")
    results = {split.label: {} for split in tests}
    for split in tests:

        def run(k, split=split):
            runs, taken, objects = [], [], []
            for seed in range(args.seed, args.seed + args.seeds):
                frames = add_extra_candidates(split.prepared.frames, model.objects, k, seed=seed)
                prepared = split.prepared._replace(frames=frames)
                evaluation = harness.evaluate(
                    model, split, args, prepared=prepared, description=f"k={k}"
                )
                runs.append(harness.scores(evaluation))
                objects.append(harness.per_object(evaluation))
                taken.append(taken_by_extras(frames, evaluation, k))
            mean = {key: float(np.mean([r[key] for r in runs])) for key in runs[0]}
            results[split.label][k] = {
                **mean,
                "f05_std": float(np.std([r["f05"] for r in runs])),
                "object_pixels_taken_by_extras": float(np.mean(taken)),
                "objects": {
                    name: {
                        key: float(np.mean([o[name][key] for o in objects]))
                        for key in ("precision", "recall", "f05")
                    }
                    for name in objects[0]
                },
                "runs": runs,
            }

        harness.for_each(counts, f"extra candidates {split.label}", args, run)

    fig, axes = plt.subplots(1, len(tests), figsize=(5.5 * len(tests), 3.6), squeeze=False)
    lines = [
        f"train {args.train}; model objects: {len(model.objects) - 1} "
        f"(added: {', '.join(args.distractors) or 'none'}; "
        f"{args.synthetic_distractors} synthetic); means over {args.seeds} seeds"
    ]
    for column, (label, result) in enumerate(results.items()):
        ax = axes[0, column]
        for metric, key in harness.METRICS:
            ax.plot(counts, [result[k][key] for k in counts], "o-", ms=3, label=metric)
        ax.set_xlabel("extra candidates per frame")
        ax.set_ylim(0, 1)
        ax.grid(alpha=0.3)
        ax.set_title(label, fontsize=9)
        rows = [
            [
                k,
                result[k]["precision"],
                result[k]["recall"],
                result[k]["f05"],
                result[k]["f05_std"],
                result[k]["object_pixels_taken_by_extras"],
            ]
            for k in counts
        ]
        lines.append(f"\n**{label}**")
        lines.append(
            harness.table(
                ["extra", "P", "R", "F0.5", "F0.5 std", "object pixels taken by extras"], rows
            )
        )
        shown = [k for k in (0, 5, 10, 20) if k in counts]
        names = list(result[0]["objects"])
        lines.append(f"\nper object, P / R at k = {', '.join(map(str, shown))}:\n")
        lines.append(
            harness.table(
                ["object", *(f"k={k}" for k in shown)],
                [
                    [
                        name,
                        *(
                            f"{result[k]['objects'][name]['precision']:.2f} / "
                            f"{result[k]['objects'][name]['recall']:.2f}"
                            for k in shown
                        ),
                    ]
                    for name in names
                ],
            )
        )
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Fig. 6: extra candidates", fontsize=10)
    fig.tight_layout()
    harness.write_outputs(
        args,
        fig,
        "\n".join(lines),
        {"model_objects": list(model.objects), "results": results},
    )


if __name__ == "__main__":
    harness.run(main)
