"""``jaxseg compare MODEL_A MODEL_B DATA [DATA ...]``: both models on the same frames, B - A with
its paired 95 % bootstrap interval, over all pairs and per object. Imports no JAX, no NumPy at
the top (the parser's rule)."""

from __future__ import annotations

import argparse
from pathlib import Path


def interval_text(interval) -> str:
    """``low .. high`` of an ``Interval``, or why there is none."""
    if interval.low is None:
        return "none (fewer than 2 frames)"
    return f"{interval.low:+.3f} .. {interval.high:+.3f}"


def evaluation_interval_line(evaluation) -> str:
    """``evaluate``'s line under its table: its F0.5's 95 % bootstrap interval over frames."""
    interval = evaluation.f05_interval()
    if interval.low is None:
        return "F0.5 95 % interval: none (fewer than 2 frames)"
    return (
        f"F0.5 {interval.value:.3f}, 95 % interval {interval.low:.3f} .. {interval.high:.3f} "
        "(bootstrap over frames)"
    )


def scene_pairs(args, model_a, model_b, data: str, frames: str | None):
    """Both models' pairs on the frames ``frames`` of ``data``: unlabelled frames refused and
    frames either model was fitted on warned about, before any segmenting."""
    from .. import runs
    from ..pipeline import Segmenter
    from .progress import progress_bar, warn
    from .variants import open_with_notes, print_shelf_report

    options = argparse.Namespace(**{**vars(args), "data": data})
    dataset = open_with_notes(options)
    indices, _ = runs.frames_to_segment(dataset, model_a, frames)
    runs.check_labelled(dataset, indices)
    for path, model in ((args.model_a, model_a), (args.model_b, model_b)):
        trained = runs.training_overlap(model, data, dataset, indices)
        if trained:
            warn(f"{len(trained)} of the frames of {data} are training frames of {path}")
    lacking = runs.FrameWarnings()
    a, b = Segmenter(model_a), Segmenter(model_b)
    with progress_bar(len(indices), f"comparing on {dataset.name}", args.quiet) as step:
        pairs, _ = runs.compare_in_chunks(dataset, indices, a, b, progress=step, warnings=lacking)
    for line in lacking.lines():
        warn(line)
    print_shelf_report(dataset)
    return pairs


def command_compare(args) -> None:
    from .. import runs
    from ..files import write_text
    from ..model_file import load_model
    from .learning import scene_spec
    from .output import check_new_file

    if args.json:
        check_new_file(Path(args.json), args.force)
    model_a, model_b = load_model(args.model_a), load_model(args.model_b)
    runs.check_comparable(model_a, model_b, (args.model_a, args.model_b))
    specs = [scene_spec(item, args.frames) for item in args.data]
    scenes = [scene_pairs(args, model_a, model_b, data, frames) for data, frames in specs]
    comparison = runs.compare_pairs(scenes, args.resamples, args.seed)
    print_comparison(comparison, args.model_a, args.model_b)
    if args.json:
        import json

        record = {
            "model_a": args.model_a,
            "model_b": args.model_b,
            "data": [f"{data}:{frames or 'all'}" for data, frames in specs],
            **comparison.to_json(),
        }
        write_text(Path(args.json), json.dumps(record, indent=1))
        print(f"figures -> {args.json}")


def print_comparison(comparison, name_a: str, name_b: str) -> None:
    """The table: per object and over all pairs, A's and B's P / R / F0.5, B - A, its interval."""
    total = comparison.total
    scenes = f" of {comparison.n_scenes} scenes" if comparison.n_scenes > 1 else ""
    print(f"A = {name_a}, B = {name_b}: {total.n_frames} frames{scenes}")
    print(
        f"{'object':<30} {'P A':>6} {'R A':>6} {'F0.5 A':>7} {'P B':>6} {'R B':>6} "
        f"{'F0.5 B':>7} {'B - A':>7}  {'95 % interval':<17} {'pairs':>5}"
    )
    rows = [*sorted(comparison.objects.items()), ("ALL (F0.5 of mean P, R)", total)]
    for name, row in rows:
        a, b = row.a.summary, row.b.summary
        print(
            f"{name[:30]:<30} {a.precision:6.3f} {a.recall:6.3f} {a.f05:7.3f} {b.precision:6.3f} "
            f"{b.recall:6.3f} {b.f05:7.3f} {row.difference.value:+7.3f}  "
            f"{interval_text(row.difference):<17} {a.n_pairs:5d}"
        )
    resampled = "scenes, then frames" if comparison.n_scenes > 1 else "frames"
    print(
        f"95 % paired bootstrap intervals of B - A over {resampled} ({comparison.resamples} "
        f"resamples, seed {comparison.seed}); above 0: B better beyond chance"
    )
