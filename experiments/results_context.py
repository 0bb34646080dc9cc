"""The sections of docs/results.md from the older result files: transfer, faithfulness to the
paper, speed (standard library only; ``results_page.py`` puts them together)."""

from __future__ import annotations

from pathlib import Path

from results_sections import LINK, NOT_RUN, read, table

FIGURE_SETS = ("apc2016-mit-binB", "synthetic", "benchmark")


def transfer(results: Path) -> list[str]:
    lines = ["## Transfer", ""]
    record = read(results / "transfer" / "transfer.json")
    if record is None:
        return lines + [f"*{NOT_RUN}* (experiments/transfer.py).", ""]
    rows = [
        [
            c["cell"],
            "yes" if c["held_out"] else "no",
            c["paper"],
            c["single-scene"],
            c["multi-scene + augmentation"],
        ]
        for c in record["cells"]
    ]
    means = record["mean_held_out"]
    held = [c for c in record["cells"] if c["held_out"]]
    losing = [c["cell"] for c in held if c["multi-scene + augmentation"] < c["paper"]]
    lines.append(
        "Parameters learned on one scene or on many, used on another scene's tables (point "
        "values; this file records no intervals, so no gain is claimed from it). Mean over "
        f"held-out cells: paper {means['paper']:.3f}, single-scene {means['single-scene']:.3f}, "
        f"multi-scene {means['multi-scene + augmentation']:.3f}. "
        + (
            f"The shared (multi-scene) set scores below the paper's on {len(losing)} of "
            f"{len(held)} held-out cells ({', '.join(losing)}): learning per scene is the way."
            if losing
            else "The shared set is at least the paper's on every held-out cell (point values)."
        )
    )
    lines.append("")
    headers = ["cell", "held out", "paper", "single-scene", "multi-scene + augmentation"]
    return lines + table(headers, rows) + ["", f"![transfer]({LINK}/transfer/transfer.png)", ""]


def faithfulness(results: Path) -> list[str]:
    lines = ["## Faithfulness to the paper", ""]
    rows = []
    for name in FIGURE_SETS:
        record = read(results / name / "fig4.json")
        for test, result in (record or {}).get("results", {}).items():
            s = result["all"]
            rows.append([test, s["precision"], s["recall"], s["f05"], s["pairs"]])
    if not rows:
        return lines + [f"*{NOT_RUN}* (experiments/fig4_objects.py).", ""]
    lines.append(
        "The paper's configuration (all six features, its hand-tuned values), fitted on the "
        "training frames. The paper quotes P 0.91, R 0.73, F0.5 0.864 for its APC run; on this "
        "binB split the authors' own code scores 0.530 (0.649 with colour and edge only), "
        "measured in an earlier session (the notebook: `git show 11aeece:experiments/README.md`)."
    )
    lines.append("")
    lines += table(["test set", "P", "R", "F0.5", "pairs"], rows) + [""]
    links = []
    for name in FIGURE_SETS:
        tables = sorted((results / name).glob("fig*.md")) if (results / name).is_dir() else []
        links += [f"[{name}/{p.stem}]({LINK}/{name}/{p.name})" for p in tables]
    return lines + ["Every figure's table: " + ", ".join(links) + ".", ""]


def speed(results: Path) -> list[str]:
    lines = ["## Speed", ""]
    profile = read(results / "benchmark" / "profile.json")
    end = read(results / "benchmark" / "end_to_end.json")
    if profile is None and end is None:
        return lines + [f"*{NOT_RUN}* (experiments/profile_segmentation.py).", ""]
    if profile is not None:
        wall = profile["wall_ms_per_frame"].get("after, wall", {})
        load = ", ".join(f"{v:.1f}" for v in profile["load_average"])
        lines.append(
            f"binB, ms per frame (wall, median of {profile['repeats']} rounds, "
            f"{profile['cpu_count']} cores, load average {load}): segmentation of all targets "
            f"{wall.get('segment', 0):.1f}, features {wall.get('features', 0):.1f}, end to end "
            f"{wall.get('all', 0):.1f} ([table]({LINK}/benchmark/profile.md))."
        )
    if end is not None:
        run = end["runs"].get("after", {}).get("500", {})
        lines.append(
            f"`jaxseg segment` over 500 frames: {run.get('frames_per_second', 0):.1f} frames/s "
            f"wall, peak {run.get('peak_rss_mib', 0):.0f} MiB "
            f"([table]({LINK}/benchmark/end_to_end.md)); docs/performance.md has the rest."
        )
    return lines + [""]
