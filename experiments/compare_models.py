"""Model files side by side (e.g. learned against hand-tuned parameters): each scored on the
test sets with the paper's configuration.

    python experiments/compare_models.py --train apc2016-mit-binB:0-7 \\
        --test apc2016-mit-binB:8-14 --model learned=binB-learned.json

The model fitted on ``--train`` with the paper's hand-tuned parameters is always included (as
"hand-tuned"); ``--model NAME=FILE`` adds a saved model (``jaxseg fit``, ``jaxseg learn``), and
``--params-of NAME=FILE`` the model fitted on ``--train`` with FILE's parameters and features
(parameters learned on another scene, transferred to this one's tables).
"""

from __future__ import annotations

import harness
import matplotlib.pyplot as plt

from jaxseg import JaxsegError, load_model
from jaxseg.core.params import describe

HAND_TUNED = "hand-tuned"  # the name of the model fitted with the paper's parameters


def named_file(item: str) -> tuple[str, str]:
    """``NAME=FILE`` split in two."""
    name, equals, path = item.partition("=")
    if not (name and equals and path):
        raise JaxsegError(f"expected NAME=FILE, got {item!r}")
    return name, path


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "models")
    parser.add_argument("--model", action="append", default=[], metavar="NAME=FILE")
    parser.add_argument("--params-of", action="append", default=[], metavar="NAME=FILE")
    args = harness.parse(parser, argv)
    named = [named_file(item) for item in args.model], [named_file(i) for i in args.params_of]
    names = [HAND_TUNED] + [name for pairs in named for name, _ in pairs]
    twice = [name for name in names if names.count(name) > 1]
    if twice:
        raise JaxsegError(f"two models are named {twice[0]!r} ({HAND_TUNED!r} is the fitted one)")
    saved = {name: load_model(path) for name, path in named[0]}
    donors = {name: load_model(path) for name, path in named[1]}
    train, tests = harness.setup(args)
    models = {HAND_TUNED: harness.fit(train), **saved}
    for name, donor in donors.items():
        models[name] = harness.fit(train, params=donor.params, use_features=donor.features)
    results = {split.label: {} for split in tests}
    for name, model in models.items():
        for split in tests:
            evaluation = harness.evaluate(model, split, args, description=name)
            results[split.label][name] = {
                **harness.scores(evaluation),
                "objects": harness.per_object(evaluation),
            }

    fig, axes = plt.subplots(1, len(tests), figsize=(4 + 1.2 * len(models), 3.4), squeeze=False)
    lines = []
    for column, (label, result) in enumerate(results.items()):
        names = list(result)
        series = harness.score_series([result[n] for n in names])
        harness.grouped_bars(axes[0, column], names, series, ylabel="")
        axes[0, column].set_title(label, fontsize=9)
        lines.append(f"**{label}** (train {args.train})")
        lines.append(harness.score_table("model", result))
        lines.append("")
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper left")
    fig.suptitle("Models compared (paper configuration)", fontsize=10)
    fig.tight_layout()
    parameters = {name: describe(model.params) for name, model in models.items()}
    names = list(parameters)
    lines.append("**Parameters** (natural values)")
    lines.append(
        harness.table(
            ["parameter", *names],
            [[key, *(parameters[n][key] for n in names)] for key in parameters[names[0]]],
        )
    )
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results, "params": parameters})


if __name__ == "__main__":
    harness.run(main)
