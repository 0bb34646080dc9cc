"""The sections of docs/results.md, each from its result files (standard library only, no
JAX); ``results_page.py`` puts them together. A missing input gives its section's "not yet run"
line, never a failure."""

from __future__ import annotations

import json
from pathlib import Path

LINK = "../experiments/results"  # the results folder as seen from docs/
NOT_RUN = "not yet run"
SCENES = ("apc2016-mit-binB", "apc2016-mit-pencilcup", "synthetic-scene", "synthetic")


def read(path: Path) -> dict | None:
    """A result file's JSON, or None where it is missing or unreadable."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def records(folder: Path) -> dict[str, dict]:
    """Every readable JSON of a results folder, by file stem, in SCENES order then by name."""
    found = {p.stem: read(p) for p in sorted(folder.glob("*.json"))} if folder.is_dir() else {}
    found = {name: record for name, record in found.items() if record is not None}
    return dict(sorted(found.items(), key=lambda item: (order(item[0]), item[0])))


def order(name: str) -> int:
    return SCENES.index(name) if name in SCENES else len(SCENES)


def gain(difference: dict | None) -> str:
    """``+0.025 (+0.003 .. +0.052)``; with no interval recorded, says so.

    >>> gain({"value": 0.025, "ci95": [0.003, 0.052]})
    '+0.025 (+0.003 .. +0.052)'
    >>> gain(None)
    '-'
    """
    if difference is None:
        return "-"
    if difference.get("ci95") is None:
        return f"{difference['value']:+.3f} (no interval: < 2 frames)"
    low, high = difference["ci95"]
    return f"{difference['value']:+.3f} ({low:+.3f} .. {high:+.3f})"


def verdict(difference: dict | None) -> str:
    """Whether an interval says B beats A, loses, or cannot tell.

    >>> verdict({"value": 0.02, "ci95": [-0.01, 0.05]})
    'no clear difference'
    """
    if difference is None or difference.get("ci95") is None:
        return "-"
    low, high = difference["ci95"]
    return "learned better" if low > 0 else "paper better" if high < 0 else "no clear difference"


def table(headers: list[str], rows: list[list]) -> list[str]:
    """Markdown table lines; floats with three decimals."""

    def cell(value):
        return f"{value:.3f}" if isinstance(value, float) else str(value)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    return lines + ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]


def paper_vs_learned_rows(results: Path) -> list[list]:
    """Rows (scene, test frames, paper, learned, learned - paper, verdict, source): the label
    budget's 8-frame run, the sensitivity runs' centres, ``jaxseg compare`` files; first the
    default learn's own runs (``never_lose.py``), which supersede the others' rows of a scene."""
    rows = never_lose_rows(results)
    for name, record in records(results / "label_budget").items():
        budget = record.get("budgets", {}).get("8")
        if budget and budget["summary"]["learned"] is not None:
            s = budget["summary"]
            source = f"[label_budget]({LINK}/label_budget/{name}.json), 8 frames"
            rows.append(
                [
                    name,
                    "8-14",
                    s["paper"],
                    s["learned"],
                    gain(s["difference"]),
                    verdict(s["difference"]),
                    source,
                ]
            )
    for name, record in records(results / "sensitivity").items():
        centres = record.get("centres", {})
        for test, difference in (record.get("learned_minus_paper") or {}).items():
            source = f"[sensitivity]({LINK}/sensitivity/{name}.json) centres"
            rows.append(
                [
                    name,
                    test,
                    centres["paper"]["tests"][test]["f05"],
                    centres["learned"]["tests"][test]["f05"],
                    gain(difference),
                    verdict(difference),
                    source,
                ]
            )
    for name, record in records(results / "compare").items():
        difference = {"value": record["difference"], "ci95": record.get("ci95")}
        rows.append(
            [
                name,
                record.get("data", "-"),
                record["f05_a"],
                record["f05_b"],
                gain(difference),
                verdict(difference),
                f"[jaxseg compare]({LINK}/compare/{name}.json)",
            ]
        )
    return rows


REAL_SCENES = {"binB": "apc2016-mit-binB", "pencilcup": "apc2016-mit-pencilcup"}


def never_lose_rows(results: Path) -> list[list]:
    """Rows of ``never_lose.py``'s file: the default (cross-validated) learn on 0-7 per scene."""
    record = read(results / "never_lose.json") or {}
    rows = []
    for scene in record.get("scenes", []):
        difference = {"value": scene["difference"], "ci95": scene.get("ci95")}
        source = f"[never_lose]({LINK}/never_lose.json): {scene.get('chosen', '-')}"
        name = REAL_SCENES.get(scene["scene"], scene["scene"])
        rows.append(
            [
                name,
                "8-14",
                scene["paper_f05"],
                scene["learned_f05"],
                gain(difference),
                verdict(difference),
                source,
            ]
        )
    return rows


def distinct_rows(rows: list[list]) -> list[list]:
    """Each scene once: the default learn's own runs (never_lose) come first and supersede the
    others of their scene; a sensitivity run's centres repeat the label budget's 8-frame run of
    the same scene (the same fit and learn on frames 0-7), so those rows are left out."""
    latest = {row[0] for row in rows if "never_lose" in row[6]}
    rows = [row for row in rows if "never_lose" in row[6] or row[0] not in latest]
    budget = {row[0] for row in rows if "label_budget" in row[6]}
    return [row for row in rows if not ("sensitivity" in row[6] and row[0] in budget)]


def paper_vs_learned(results: Path) -> list[str]:
    rows = paper_vs_learned_rows(results)
    lines = ["## Paper vs learned", ""]
    lines.append(
        "The paper's hand-tuned parameters against `jaxseg.learn_parameters` with its default "
        "configuration, both fitted on the scene's training frames only (real scenes: frames "
        "0-7, tested on 8-14; the synthetic benchmark: lab-train, tested on lab-test and "
        "venue-test), with the 95 % paired bootstrap interval over test frames of learned "
        "minus paper."
    )
    lines.append("")
    if not rows:
        return lines + [f"*{NOT_RUN}* (experiments/label_budget.py, sensitivity.py).", ""]
    headers = [
        "scene",
        "test",
        "paper F0.5",
        "learned F0.5",
        "learned - paper (95 %)",
        "verdict",
        "from",
    ]
    return lines + table(headers, rows) + [""]


def tuners(results: Path) -> list[str]:
    lines = ["## Gradient descent against black-box tuners", ""]
    found = records(results / "tuners")
    if not found:
        return lines + [f"*{NOT_RUN}* (experiments/tuners.py).", ""]
    lines.append(
        "Cross-validated F0.5 on the training frames (what each method optimises) and test "
        "F0.5 of its best point, at the gradient learn's wall-clock budget (1x) and more. "
        "These files record no intervals: the test figures are values, not gains."
    )
    lines.append("")
    rows = []
    for name, record in found.items():
        g = record.get("gradient", {})
        rows.append([name, "paper", "-", record.get("paper", {}).get("test", "-"), "-"])
        rows.append(
            [
                name,
                "gradient (learn)",
                g.get("kept_cv", "-"),
                g.get("test", "-"),
                f"{record.get('budget_seconds', {}).get('1x', 0):.0f} s",
            ]
        )
        for tuner, row in record.get("summary", {}).items():
            reach = row.get("gradient_reaches_at")
            rows.append(
                [
                    name,
                    tuner,
                    row.get("cv", "-"),
                    row.get("test", "-"),
                    "-" if reach is None else f"gradient reaches its CV at {reach:.0f} s",
                ]
            )
        lines.append(f"![tuners {name}]({LINK}/tuners/{name}.png)")
    lines.append("")
    return lines + table(["scene", "method", "CV F0.5", "test F0.5", "time"], rows) + [""]


def sensitivity(results: Path) -> list[str]:
    lines = ["## How much hand tuning does the method need? (sensitivity)", ""]
    found = records(results / "sensitivity")
    lines.append(
        "Each of the 19 parameters moved alone around the paper's values and around the "
        "learned ones (sigmas, shelf prior, trust x0.25 .. x4; p_uni 0.02 .. 0.98), F0.5 per "
        "value on the test frames. A parameter is on a plateau where every value's paired "
        "interval of (value - centre) includes 0; otherwise its largest real effect is given."
    )
    lines.append("")
    if not found:
        return lines + [f"*{NOT_RUN}* (experiments/sensitivity.py).", ""]
    for name, record in found.items():
        lines.append(f"**{name}**{grid_text(record.get('grid'))}")
        lines.append("")
        for centre, result in record["centres"].items():
            for test, sweep in result["tests"].items():
                lines.append(
                    f"- around {centre}, {test} (F0.5 {sweep['f05']:.3f}): "
                    + headline(sweep["parameters"])
                )
        lines += ["", f"![sensitivity {name}]({LINK}/sensitivity/{name}.png)", ""]
    return lines


def grid_text(grid: dict | None) -> str:
    """The grid a sensitivity run used, for its heading.

    >>> grid_text({"name": "coarse", "factors": [0.25, 4.0], "p_uni": [0.02, 0.98]})
    ' (coarse grid: x0.25, x4 the centre; p_uni 0.02, 0.98)'
    """
    if not grid:
        return ""
    factors = ", ".join(f"x{f:g}" for f in grid["factors"])
    p_uni = ", ".join(f"{p:g}" for p in grid["p_uni"])
    return f" ({grid.get('name', 'fine')} grid: {factors} the centre; p_uni {p_uni})"


def flat_nearby(row: dict) -> bool | None:
    """Whether the grid's next values either side of the centre differ from it by no more than
    chance (both intervals include 0); None where the sweep lacks its differences.

    >>> near = [{"ci95": [-0.1, 0.1]}, {"ci95": [0, 0]}, {"ci95": [0.01, 0.2]}]
    >>> flat_nearby({"centre": 1.0, "values": [0.5, 1.0, 2.0], "difference": near})
    False
    """
    if "values" not in row or row["centre"] not in row["values"]:
        return None
    at = row["values"].index(row["centre"])
    near = row["difference"][max(at - 1, 0) : at + 2]
    return not any(_off_zero(d.get("ci95")) for d in near)


def _off_zero(ci) -> bool:
    return ci is not None and (ci[0] > 0 or ci[1] < 0)


def headline(parameters: dict) -> str:
    """Which parameters matter (largest real effect first), how many sit on a plateau over the
    whole grid, and how many are flat at the next grid values either side of the centre.

    >>> headline({"a": {"plateau": True, "largest_effect": 0.0, "range": 0.01},
    ...           "b": {"plateau": False, "largest_effect": -0.2, "range": 0.3}})
    'matter: b -0.200 (F0.5 range 0.300); 1 of 2 on a plateau'
    """
    real = sorted(
        (p for p in parameters.items() if not p[1]["plateau"]),
        key=lambda p: -abs(p[1]["largest_effect"]),
    )
    shown = ", ".join(
        f"{n} {r['largest_effect']:+.3f} (F0.5 range {r['range']:.3f})" for n, r in real[:4]
    )
    flat = sum(r["plateau"] for r in parameters.values())
    text = f"matter: {shown or 'none'}; {flat} of {len(parameters)} on a plateau"
    nearby = [flat_nearby(r) for r in parameters.values()]
    if None not in nearby:
        moving = [n for n, near in zip(parameters, nearby) if not near]
        text += f", {nearby.count(True)} flat at the next grid values either side" + (
            f" (not: {', '.join(moving)})" if moving else ""
        )
    return text


def label_budget(results: Path) -> list[str]:
    lines = ["## Label budget: from how many labelled frames does learning pay?", ""]
    found = records(results / "label_budget")
    lines.append(
        "Paper and learned parameters fitted on k labelled training frames (several seeded "
        "draws of the subset), scored on the test frames; the mean difference's interval is "
        "over test frames (each resample shared by every draw). Learning cross-validates "
        "leave-one-frame-out, so with 1 frame `learn` refuses and the paper's values are all "
        "a user gets."
    )
    lines.append("")
    if not found:
        return lines + [f"*{NOT_RUN}* (experiments/label_budget.py).", ""]
    for name, record in found.items():
        rows = []
        for k, budget in record["budgets"].items():
            s = budget["summary"]
            learned = "learn refuses" if s["learned"] is None else s["learned"]
            rows.append(
                [
                    k,
                    s["draws"],
                    s["paper"],
                    learned,
                    gain(s["difference"]),
                    verdict(s["difference"]),
                ]
            )
        lines += [f"**{name}**", ""]
        lines += table(
            ["frames", "draws", "paper F0.5", "learned F0.5", "learned - paper (95 %)", "verdict"],
            rows,
        )
        lines += ["", f"![label budget {name}]({LINK}/label_budget/{name}.png)", ""]
    return lines


def in_short(results: Path) -> list[str]:
    """The headline: where learning wins or loses by its interval, and the parameters that
    matter most (by their largest real effect over every sensitivity run)."""
    rows = distinct_rows(paper_vs_learned_rows(results))
    lines = ["## In short", ""]
    if rows:
        verdicts = [row[5] for row in rows]
        lines.append(
            f"- Learned vs paper on {len(rows)} test set{'s' if len(rows) != 1 else ''}: "
            "learned better (interval above 0) on "
            f"{verdicts.count('learned better')}, paper better on "
            f"{verdicts.count('paper better')}, no clear difference on "
            f"{verdicts.count('no clear difference')}."
        )
    effects: dict[str, float] = {}
    flat = total = 0
    for record in records(results / "sensitivity").values():
        for centre in record["centres"].values():
            for sweep in centre["tests"].values():
                for name, row in sweep["parameters"].items():
                    effects[name] = max(effects.get(name, 0.0), abs(row["largest_effect"]))
                    flat, total = flat + row["plateau"], total + 1
    if total:
        top = sorted(effects.items(), key=lambda item: -item[1])[:5]
        shown = ", ".join(f"{name} (up to {effect:.3f})" for name, effect in top if effect > 0)
        lines.append(
            f"- Sensitivity: {flat} of {total} (parameter, centre, test set) sweeps sit on a "
            f"plateau; the largest real effects on F0.5: {shown or 'none'}."
        )
    pays = []
    for name, record in records(results / "label_budget").items():
        wins = [
            int(k)
            for k, b in record["budgets"].items()
            if verdict(b["summary"]["difference"]) == "learned better"
        ]
        pays.append(f"{name} from {min(wins)}" if wins else f"{name}: not at the budgets run")
    if pays:
        lines.append(
            "- Label budget, fewest labelled frames at which learned beats paper (interval above "
            f"0): {'; '.join(pays)} (1 frame: learn refuses, paper only)."
        )
    if len(lines) == 2:
        lines.append(f"*{NOT_RUN}*.")
    return lines + [""]
