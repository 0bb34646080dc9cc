"""How much hand tuning does the method need? One-at-a-time sensitivity of F0.5 to each of the
19 learnable parameters, around the paper's values and around the values ``jaxseg.learn_parameters``
learns (its default config) on the training frames.

    python experiments/sensitivity.py --train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14
    python experiments/sensitivity.py --name synthetic --train bench:lab-train:25 \\
        --test bench:lab-test:10 --test bench:venue-test:10

Each parameter is swept alone over a grid in its natural units (sigmas, the shelf prior and the
trust exponents x0.25, x0.5, x2, x4 of the centre; p_uni over 0.02 .. 0.98; ``--grid coarse``:
x0.25, x4 and p_uni 0.02, 0.3, 0.7, 0.98), the others held at the centre. Per value: F0.5 on
each test set and the paired 95 % bootstrap interval (over test frames) of value's F0.5 minus
centre's. A parameter sits on a plateau where every difference's interval includes 0. Features
are computed once; only the tables, posteriors and segments are made anew. Writes
results/sensitivity/<name>.json, .md and .png (small multiples), after the paper's centre and
again after the learned one. This is analysis, not tuning: nothing is chosen on the test frames.
"""

from __future__ import annotations

import time

import harness
import matplotlib.pyplot as plt
import research_data as data
from matplotlib.ticker import FuncFormatter, NullFormatter

import jaxseg
from jaxseg.core.params import SLOTS, describe
from jaxseg.scores.stats import bootstrap_difference

# Per grid: multiples of the centre for the positive parameters, and the p_uni values tried.
GRIDS = {
    "fine": ((0.25, 0.5, 2.0, 4.0), (0.02, 0.1, 0.3, 0.5, 0.7, 0.9, 0.98)),
    "coarse": ((0.25, 4.0), (0.02, 0.3, 0.7, 0.98)),
}


def grid(name: str, centre: float, which: str = "fine") -> list[float]:
    """The values of parameter ``name`` tried around ``centre`` (the centre among them).

    >>> grid("sigma_hue", 3.0)
    [0.75, 1.5, 3.0, 6.0, 12.0]
    >>> len(grid("p_uni_color", 0.2))
    8
    """
    factors, p_uni = GRIDS[which]
    if name.startswith("p_uni_"):
        values = set(p_uni) | {centre}
    else:
        values = {centre * factor for factor in factors} | {centre}
    return sorted(round(v, 6) for v in values)


def sweep(model: jaxseg.Model, tests, args, names=tuple(SLOTS)) -> dict:
    """Per test set and parameter: the grid, F0.5 per value, and each value's difference from the
    centre with its paired interval."""
    centre = describe(model.params)
    out = {}
    for split in tests:
        base = harness.evaluate(model, split, args, description="centre")
        rows = {}
        with harness.progress(len(names), f"sweep {split.label}", args.quiet, "parameter") as bar:
            for name in names:
                rows[name] = sweep_one(model, split, base, name, centre[name], args.grid)
                bar.update()
        out[split.label] = {"f05": round(base.summary.f05, 6), "parameters": rows}
        out[split.label]["_pairs"] = base.pairs  # for learned_minus_paper; not written
    return out


def learned_minus_paper(pairs: dict) -> dict:
    """Per test set: the learned centre's F0.5 minus the paper's, with its paired interval.
    ``pairs``: centre name -> test set -> the centre's scored pairs."""
    if "learned" not in pairs:
        return {}
    return {
        label: data.interval_json(bootstrap_difference([(paper, pairs["learned"][label])]))
        for label, paper in pairs["paper"].items()
    }


def sweep_one(model, split, base, name: str, centre: float, which: str = "fine") -> dict:
    """One parameter's sweep on one test set."""
    values, f05s, differences = [], [], []
    for value in grid(name, centre, which):
        if value == round(centre, 6):
            pairs = base.pairs
        else:
            params = data.with_natural(model.params, name, value)
            pairs = jaxseg.evaluate(model.with_params(params), split.prepared).pairs
        difference = bootstrap_difference([(base.pairs, pairs)])
        values.append(value)
        f05s.append(round(base.summary.f05 + difference.value, 6))
        differences.append(data.interval_json(difference))
    return {"centre": round(centre, 6), **summarise(values, f05s, differences)}


def summarise(values, f05s, differences) -> dict:
    """A sweep's numbers with its range of F0.5, plateau flag and largest real effect.

    >>> d = [{"value": 0.0, "ci95": [0, 0]}, {"value": -0.1, "ci95": [-0.2, -0.05]}]
    >>> s = summarise([1.0, 2.0], [0.5, 0.4], d)
    >>> s["plateau"], s["range"], s["largest_effect"]
    (False, 0.1, -0.1)
    """
    real = [d["value"] for d in differences if data.excludes_zero(d["ci95"])]
    return {
        "values": values,
        "f05": f05s,
        "difference": differences,
        "range": round(max(f05s) - min(f05s), 6),
        "plateau": not real,
        "largest_effect": max(real, key=abs) if real else 0.0,
    }


def ranking(sweeps: dict) -> list[tuple[str, float]]:
    """Parameters by their largest real effect (|difference| with the interval off 0) over the
    test sets, largest first; those on a plateau everywhere last, at 0."""
    effect = {}
    for result in sweeps.values():
        for name, row in result["parameters"].items():
            effect[name] = max(effect.get(name, 0.0), abs(row["largest_effect"]))
    return sorted(effect.items(), key=lambda item: -item[1])


def plot(results: dict, title: str):
    """Small multiples: one panel per parameter, F0.5 against its value, a line per (centre,
    test set); filled markers where the difference from the centre is real."""
    first = next(iter(next(iter(results.values()))["tests"].values()))
    names = list(first["parameters"])
    columns = min(5, len(names))
    rows = -(-len(names) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(3.0 * columns, 2.3 * rows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        for centre_name, centre in results.items():
            for label, result in centre["tests"].items():
                row = result["parameters"][name]
                line = ax.plot(row["values"], row["f05"], "-", lw=1, label=f"{centre_name} {label}")
                color = line[0].get_color()
                real = [data.excludes_zero(d["ci95"]) for d in row["difference"]]
                for x, y, filled in zip(row["values"], row["f05"], real):
                    ax.plot(x, y, "o", ms=4, color=color, mfc=color if filled else "white")
                ax.axvline(row["centre"], color=color, lw=0.5, ls=":")
        if not name.startswith("p_uni_"):
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_title(name, fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower right", fontsize=7)
    fig.suptitle(f"{title}: F0.5 per parameter value (filled: differs from the centre, 95 %)")
    fig.tight_layout()
    return fig


def report(results: dict) -> str:
    """The Markdown table of every (centre, test set, parameter) and the headline ranking."""
    lines = []
    for centre_name, centre in results.items():
        for label, result in centre["tests"].items():
            lines.append(f"**around {centre_name}, {label}** (centre F0.5 {result['f05']:.3f})")
            lines.append("")
            rows = []
            for name, row in result["parameters"].items():
                worst = min(row["difference"], key=lambda d: d["value"])
                rows.append(
                    [
                        name,
                        row["centre"],
                        f"{min(row['f05']):.3f} .. {max(row['f05']):.3f}",
                        "plateau" if row["plateau"] else f"{row['largest_effect']:+.3f}",
                        f"{worst['value']:+.3f} {ci_text(worst['ci95'])}",
                    ]
                )
            headers = ["parameter", "centre", "F0.5 range", "plateau / real effect", "worst"]
            lines += [harness.table(headers, rows), ""]
        top = ranking(centre["tests"])
        shown = ", ".join(f"{name} {effect:.3f}" for name, effect in top[:5] if effect > 0)
        flat = sum(effect == 0 for _, effect in top)
        lines.append(
            f"**around {centre_name}: matter most** {shown or 'none'}; "
            f"{flat} of {len(top)} parameters on a plateau on every test set"
        )
        lines.append("")
    return "\n".join(lines)


def ci_text(ci) -> str:
    return "(no interval)" if ci is None else f"({ci[0]:+.3f} .. {ci[1]:+.3f})"


def main(argv=None) -> None:
    parser = harness.parser(__doc__, "sensitivity")
    parser.add_argument(
        "--grid", choices=list(GRIDS), default="fine", help="values per parameter (default fine)"
    )
    parser.add_argument("--no-learned", action="store_true", help="only around the paper's values")
    parser.add_argument("--parameters", help="comma-separated names (default: all 19)")
    args = parser.parse_args(argv)
    args.test = args.test or ["apc2016-mit-binB:8-14"]
    args.name = args.name or args.train.partition(":")[0].split("/")[-1]
    args.out = args.out or harness.RESULTS / "sensitivity"
    args.figure = args.name if args.figure == "sensitivity" else args.figure
    harness.check_outputs(args.out, args.figure, args.force)
    args.started = time.perf_counter()
    names = tuple(args.parameters.split(",")) if args.parameters else tuple(SLOTS)
    unknown = [name for name in names if name not in SLOTS]
    if unknown:
        raise jaxseg.JaxsegError(
            f"--parameters: no parameter {unknown[0]!r}; see jaxseg.core.params"
        )
    train = data.load(args.train, args)
    tests = [data.load(spec, args) for spec in args.test]
    results, pairs, learned = {}, {}, {"seconds": None}

    def centre(name: str, model: jaxseg.Model) -> None:
        tests_swept = sweep(model, tests, args, names)
        pairs[name] = {label: t.pop("_pairs") for label, t in tests_swept.items()}
        results[name] = {"params": describe(model.params), "tests": tests_swept}
        numbers = {"scene": args.name, "learn_seconds": learned["seconds"], "centres": results}
        numbers["complete"] = name == "learned" or args.no_learned
        numbers["learned_minus_paper"] = learned_minus_paper(pairs)
        factors, p_uni = GRIDS[args.grid]
        numbers["grid"] = {"name": args.grid, "factors": list(factors), "p_uni": list(p_uni)}
        harness.write_outputs(args, plot(results, args.name), report(results), numbers)

    centre("paper", harness.fit(train))  # written at once: a long run leaves this much
    if not args.no_learned:
        start = time.perf_counter()
        model = jaxseg.learn_parameters(train.prepared).model
        learned["seconds"] = round(time.perf_counter() - start, 1)
        centre("learned", model)


if __name__ == "__main__":
    harness.run(main)
