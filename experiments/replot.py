"""Redraw a research result's PNG from its JSON (after a change to the plot only), e.g.

    python experiments/replot.py experiments/results/sensitivity/apc2016-mit-binB.json

A sensitivity.py or label_budget.py JSON, told apart by its fields."""

import json
import sys
from pathlib import Path

import harness
import label_budget
import sensitivity


def replot(path: Path) -> Path:
    """Write the PNG beside ``path`` from its numbers; returns the PNG's path."""
    record = json.loads(path.read_text())
    if "centres" in record:
        fig = sensitivity.plot(record["centres"], record["scene"])
    else:
        fig = label_budget.plot(record["budgets"], record["scene"])
    png = path.with_suffix(".png")
    fig.savefig(png, dpi=harness.DPI, bbox_inches="tight")
    return png


if __name__ == "__main__":
    for name in sys.argv[1:]:
        print(replot(Path(name)))
