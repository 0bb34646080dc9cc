"""Build docs/results.md, the project's conclusions on one page, from experiments/results/
(standard library only, no JAX), and README.md's results block between its ``results:begin`` /
``results:end`` markers.

    python experiments/results_page.py            # write both where they are out of date
    python experiments/results_page.py --check    # only say whether they are (exit 1 if not)

Inputs, each optional (a missing one is shown as "not yet run"): label_budget/*.json and
sensitivity/*.json (experiments/label_budget.py, sensitivity.py), tuners/*.json
(experiments/tuners.py), compare/*.json (``jaxseg compare --json``), transfer/transfer.json,
the figure scripts' fig4.json, benchmark/profile.json and end_to_end.json. Every difference
shown carries the 95 % paired bootstrap interval its file records; a figure without one is
shown as a value, never as a gain.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from results_context import faithfulness, speed, transfer
from results_sections import (
    NOT_RUN,
    distinct_rows,
    in_short,
    label_budget,
    paper_vs_learned,
    paper_vs_learned_rows,
    sensitivity,
    table,
    tuners,
)

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "experiments" / "results"
PAGE = ROOT / "docs" / "results.md"
README = ROOT / "README.md"
BEGIN = "<!-- results:begin (made by python experiments/results_page.py) -->"
END = "<!-- results:end -->"


def build_page(results: Path = RESULTS) -> str:
    """The text of docs/results.md."""
    parts = [
        "<!-- made by python experiments/results_page.py from experiments/results -->",
        "# Results",
        "",
        "What the experiments found, made from their result files. Every difference carries "
        "its 95 % paired bootstrap interval over test frames (`jaxseg/scores/stats.py`); nothing "
        "was chosen on test frames. The scripts and their commands: "
        "[experiments/README.md](../experiments/README.md).",
        "",
    ]
    for section in (
        in_short,
        paper_vs_learned,
        tuners,
        sensitivity,
        label_budget,
        transfer,
        faithfulness,
        speed,
    ):
        parts += section(results)
    return "\n".join(parts).rstrip() + "\n"


def readme_block(results: Path = RESULTS) -> str:
    """README's results block: paper vs learned with intervals, and where the rest is."""
    rows = paper_vs_learned_rows(results)
    lines = [row[:5] for row in distinct_rows(rows) if "compare" not in row[6]]
    body = table(["scene", "test", "paper F0.5", "learned F0.5", "learned - paper (95 %)"], lines)
    text = "\n".join(body) if lines else f"*{NOT_RUN}*"
    return f"{text}\n\nAll conclusions, with figures: [docs/results.md](docs/results.md)."


def build_readme(text: str, results: Path = RESULTS) -> str:
    """README.md's text with the block between the markers made anew."""
    head, sep, rest = text.partition(BEGIN)
    _, sep2, tail = rest.partition(END)
    if not sep or not sep2:
        raise ValueError("README.md lacks the results:begin / results:end markers")
    return f"{head}{BEGIN}\n{readme_block(results)}\n{END}{tail}"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="Build docs/results.md from the results.")
    parser.add_argument("--check", action="store_true", help="only check that they are current")
    args = parser.parse_args(argv)
    wanted = {PAGE: build_page(), README: build_readme(README.read_text())}
    stale = [p for p, text in wanted.items() if not p.exists() or p.read_text() != text]
    if args.check:
        for path in stale:
            print(
                f"{path.relative_to(ROOT)} is out of date: run python experiments/results_page.py"
            )
        return 1 if stale else 0
    for path in stale:
        path.write_text(wanted[path])
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
