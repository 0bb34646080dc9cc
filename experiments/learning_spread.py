"""How much of a learning run's test score is chance? Restarts from starts nudged by 1e-4.

    python experiments/learning_spread.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14

Per learning rate, ``jaxseg learn``'s procedure (Adam, trust exponents learned, the step kept by
the cross-validated F0.5 of the training frames) from the paper's parameters, and from
``--restarts`` copies of them nudged by normal noise of scale ``--nudge`` in the unconstrained
parameters (1e-4: a ten-thousandth of a log-sigma, no effect on any score by itself). The
test frames are only scored, never used to choose.
"""

from __future__ import annotations

import harness
import jax
import matplotlib.pyplot as plt
import numpy as np

from jaxseg import JaxsegError, learn
from jaxseg.console import whole_number


def nudged(params, scale: float, seed: int):
    """``params`` plus normal noise of ``scale`` on every unconstrained entry (seed 0: none)."""
    if seed == 0:
        return params
    rng = np.random.default_rng(seed)
    return jax.tree.map(lambda x: x + rng.normal(0, scale, np.shape(x)).astype(x.dtype), params)


def restart(model, train, test, args, *, learning_rate: float, bar) -> dict:
    """One ``jaxseg learn`` run from ``model``'s parameters: its CV and test scores."""
    config = learn.LearnConfig(
        steps=args.steps, learning_rate=learning_rate, learn_trust=True, select="early-stop"
    )
    learned = learn.learn_parameters(train.prepared, config, init=model, progress=bar.update)
    kept = next(step for step in learned.history if step.step == learned.best_step)
    evaluation = harness.evaluate(learned.model, test, args, description="test")
    return {"kept_step": learned.best_step, "cv_f05": round(kept.val_f05, 6)} | harness.scores(
        evaluation
    )


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "learning_spread")
    parser.add_argument("--learning-rate", type=float, action="append", metavar="LR")
    parser.add_argument("--steps", type=whole_number(1), default=200)
    parser.add_argument(
        "--restarts", type=whole_number(1), default=3, help="nudged starts per rate"
    )
    parser.add_argument("--nudge", type=float, default=1e-4, help="the noise's scale")
    args = harness.parse(parser, argv)
    rates = args.learning_rate or [0.2, 0.5]
    learn.LearnConfig(steps=args.steps)  # settings checked before any work
    for rate in rates:
        learn.LearnConfig(learning_rate=rate)
    if args.restarts < 0 or not args.nudge > 0:
        raise JaxsegError("--restarts must be >= 0 and --nudge > 0")
    if len(args.test) != 1:
        raise JaxsegError("learning_spread.py takes one --test")
    train, (test,) = harness.setup(args)
    paper = harness.fit(train)
    runs = {}
    total = len(rates) * (args.restarts + 1) * args.steps
    with harness.progress(total, "steps (at most)", args.quiet, "step") as bar:
        for rate in rates:
            runs[str(rate)] = [
                {"seed": seed}
                | restart(
                    paper.with_params(nudged(paper.params, args.nudge, seed)),
                    train,
                    test,
                    args,
                    learning_rate=rate,
                    bar=bar,
                )
                for seed in range(args.restarts + 1)
            ]

    fig, ax = plt.subplots(figsize=(5.2, 3.6))
    rows = []
    for (rate, result), colour in zip(runs.items(), plt.cm.tab10.colors):
        cv = [run["cv_f05"] for run in result]
        f05 = [run["f05"] for run in result]
        ax.scatter(cv, f05, color=colour, label=f"learning rate {rate}")
        ax.scatter(cv[:1], f05[:1], color=colour, marker="*", s=120)  # the un-nudged start
        for run in result:
            rows.append([rate, run["seed"], run["kept_step"], run["cv_f05"], run["f05"]])
    ax.set_xlabel(f"cross-validated F0.5 on {train.label} (what chooses)")
    ax.set_ylabel(f"F0.5 on {test.label}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Restarts nudged by {args.nudge:g} (star: not nudged)", fontsize=10)
    fig.tight_layout()
    headers = ["learning rate", "nudge seed", "kept step", "CV F0.5", "test F0.5"]
    harness.write_outputs(args, fig, harness.table(headers, rows), {"runs": runs})


if __name__ == "__main__":
    harness.run(main)
