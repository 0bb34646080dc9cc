"""Which learned parameters matter: a learned model scored with one group of its parameters
at a time put back to the paper's values (paper configuration).

    python experiments/ablate_learned.py --test warehouse:lab-test --test warehouse:venue-test \\
        --name benchmark --model experiments/models/benchmark-learned.json

The groups: the histogram smoothing sigmas (also split into colour and geometry sigmas), the
p_uni weights, the posterior smoothing sigma, the shelf prior, the trust exponents. Nothing is
fitted: ``--train`` is not read.
"""

from __future__ import annotations

import harness
import matplotlib.pyplot as plt

from jaxseg import Params, load_model, paper_params
from jaxseg.core.params import SLOTS, with_values_of


def named(prefix: str) -> list[str]:
    return [name for name in SLOTS if name.startswith(prefix)]


GROUPS = {  # label: the natural parameters (names as jaxseg.core.params.SLOTS) put back
    "histogram sigmas": named("sigma_"),
    "colour sigmas": ["sigma_hue", "sigma_achromatic"],
    "geometry sigmas": ["sigma_dist2shelf", "sigma_height3d", "sigma_height2d"],
    "p_uni": named("p_uni_"),
    "posterior sigma": ["posterior_sigma"],
    "shelf prior": ["shelf_prior"],
    "trust exponents": named("trust_"),
}


def variants(learned: Params) -> dict[str, Params]:
    """The learned parameters, then each group reset to the paper's value.

    >>> list(variants(paper_params()))[:2]
    ['learned', 'paper histogram sigmas']
    """
    paper = paper_params()
    result = {"learned": learned}
    for label, names in GROUPS.items():
        result[f"paper {label}"] = with_values_of(learned, paper, names)
    result["paper (all)"] = paper
    return result


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "ablate_learned")
    parser.add_argument("--model", required=True, metavar="FILE", help="a learned model")
    args = harness.parse(parser, argv)
    model = load_model(args.model)
    tests = [harness.load(spec, args) for spec in args.test]
    results = {}
    for split in tests:

        def run(item, split=split):
            name, params = item
            evaluation = harness.evaluate(model.with_params(params), split, args, description=name)
            return name, harness.scores(evaluation)

        items = list(variants(model.params).items())
        results[split.label] = dict(harness.for_each(items, split.label, args, run))

    fig, axes = plt.subplots(len(tests), 1, figsize=(8, 3.4 * len(tests)), squeeze=False)
    lines = [f"model {args.model}; each row puts one group of its parameters back to the paper's"]
    for row, (label, result) in enumerate(results.items()):
        names = list(result)
        series = harness.score_series([result[n] for n in names])
        harness.grouped_bars(axes[row, 0], names, series, ylabel=label)
        axes[row, 0].axhline(result["learned"]["f05"], color="tab:green", lw=0.8, ls="--")
        lines.append(f"**{label}**")
        lines.append(harness.score_table("parameters", result))
        lines.append("")
    axes[0, 0].legend(fontsize=8, ncol=3, loc="upper left")
    fig.suptitle("Learned parameters, one group at a time back to the paper's", fontsize=10)
    fig.tight_layout()
    harness.write_outputs(args, fig, "\n".join(lines), {"results": results})


if __name__ == "__main__":
    harness.run(main)
