"""How far can learning the parameters go? An oracle that looks at the test frames on purpose.

    python experiments/learning_ceiling.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14

Per learning rate, two runs of Adam from the paper's parameters (trust exponents included, as
``jaxseg learn --trust``), the hard pipeline's F0.5 on the test frames measured every
``--every`` steps, no early stopping:

- "soft loss on train": the soft F0.5 of the training frames (leave-one-frame-out tables), as
  ``jaxseg learn`` minimises it. The best point of its curve is the most that any rule for
  choosing the step could get.
- "soft loss on test": the soft F0.5 of the test frames themselves (tables from the training
  frames): what minimising the soft loss can give at all with these parameters.

Neither is a test score: both look at the test frames. They bound what learning can reach.
"""

from __future__ import annotations

import harness
import matplotlib.pyplot as plt
import numpy as np
import optax

from jaxseg import JaxsegError, learn
from jaxseg.console import whole_number
from jaxseg.learn import gradient
from jaxseg.learn.loop import loss_function
from jaxseg.runs import evaluate


def curve_on_test(model, test, *, learning_rate: float, steps: int, every: int, bar):
    """(steps, soft F0.5 of the test frames, hard test F0.5) of Adam on the test frames' loss."""
    batches = [gradient.step_data(b) for b in learn.make_batches(test, model, leave_one_out=False)]
    loss_and_grad = loss_function(model)
    optimiser = optax.adam(learning_rate)
    params = model.params
    state = optimiser.init(params)
    curve = [(0, float("nan"), evaluate(model, test).summary.f05)]
    for step in range(1, steps + 1):
        loss, grads = loss_and_grad(params, batches[(step - 1) % len(batches)])
        if not np.isfinite(float(loss)):
            break
        updates, state = optimiser.update(grads, state, params)
        params = optax.apply_updates(params, updates)
        bar.update()
        if step % every == 0:
            curve.append(
                (step, 1 - float(loss), evaluate(model.with_params(params), test).summary.f05)
            )
    return curve


def curve_on_train(train, test, *, learning_rate: float, steps: int, every: int, bar):
    """The same for ``jaxseg learn``'s loss (the training frames), validated on the test frames."""
    config = learn.LearnConfig(
        steps=steps, learning_rate=learning_rate, learn_trust=True, eval_every=every, patience=steps
    )
    learned = learn.learn_parameters(train, config, val=test, progress=bar.update)
    return [(s.step, s.train_f05, s.val_f05) for s in learned.history if s.val_f05 is not None]


def summary(curve) -> dict:
    best = max(curve, key=lambda point: point[2])
    return {
        "best_f05": round(best[2], 4),
        "best_step": best[0],
        "final_f05": round(curve[-1][2], 4),
        "final_soft_f05": round(curve[-1][1], 4),
        "curve": [[s, round(soft, 4), round(hard, 4)] for s, soft, hard in curve],
    }


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "learning_ceiling")
    parser.add_argument("--learning-rate", type=float, action="append", metavar="LR")
    parser.add_argument("--steps", type=whole_number(1), default=300)
    parser.add_argument(
        "--every", type=whole_number(1), default=10, help="steps between test scores"
    )
    args = harness.parse(parser, argv)
    rates = args.learning_rate or [0.1, 0.2, 0.5]
    learn.LearnConfig(steps=args.steps, eval_every=args.every)
    for rate in rates:
        learn.LearnConfig(learning_rate=rate)
    if len(args.test) != 1:
        raise JaxsegError("learning_ceiling.py takes one --test")
    train, (test,) = harness.setup(args)
    model = harness.fit(train)
    runs = {}
    with harness.progress(2 * len(rates) * args.steps, "steps", args.quiet, "step") as bar:
        for rate in rates:
            options = dict(learning_rate=rate, steps=args.steps, every=args.every, bar=bar)
            runs[rate] = {
                "soft loss on train": summary(
                    curve_on_train(train.prepared, test.prepared, **options)
                ),
                "soft loss on test": summary(curve_on_test(model, test.prepared, **options)),
            }

    fig, axes = plt.subplots(1, len(rates), figsize=(4.2 * len(rates), 3.4), squeeze=False)
    rows = []
    for column, (rate, result) in enumerate(runs.items()):
        ax = axes[0, column]
        for (name, run), colour in zip(result.items(), ["tab:blue", "tab:red"]):
            steps, soft, hard = np.array(run["curve"], dtype=float).T
            ax.plot(steps, hard, color=colour, label=f"{name}: test F0.5")
            ax.plot(steps, soft, color=colour, ls=":", label=f"{name}: its soft F0.5")
            rows.append(
                [
                    rate,
                    name,
                    f"{run['best_f05']:.3f} (step {run['best_step']})",
                    f"{run['final_f05']:.3f}",
                    f"{run['final_soft_f05']:.3f}",
                ]
            )
        ax.set_title(f"learning rate {rate}", fontsize=9)
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel(f"F0.5 on {test.label}")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle(
        f"Learned on {train.label}: the test frames' F0.5 along training (an oracle)", fontsize=10
    )
    fig.tight_layout()
    headers = [
        "learning rate",
        "loss of",
        "best test F0.5 (step)",
        "final test F0.5",
        "final soft F0.5",
    ]
    paper = runs[rates[0]]["soft loss on test"]["curve"][0][2]
    markdown = f"paper's parameters on {test.label}: F0.5 {paper:.3f}\n\n"
    markdown += harness.table(headers, rows)
    harness.write_outputs(args, fig, markdown, {"runs": {str(r): v for r, v in runs.items()}})


if __name__ == "__main__":
    harness.run(main)
