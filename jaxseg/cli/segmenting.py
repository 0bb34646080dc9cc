"""``segment`` and ``evaluate``: the options made into a run's plan (``jaxseg.runs.RunPlan``),
run here (``runs.written_frames``, ``runs.evaluate_plan``) or on a cluster, the results printed.
Each imports its heavy modules when it runs."""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

from ..checks import counted
from .cluster import check_local_only, on_cluster, run_on_cluster, with_absolute_paths
from .comparing import evaluation_interval_line
from .output import (
    check_apart,
    check_coco_file,
    check_failed,
    check_new_file,
    frames_to_skip,
    output_folder,
    report_summary,
    with_data_found,
)
from .variants import frames_selected, open_with_notes, reporting, run_plan, variant_model

IGNORED = {"verb", "quiet", "force", "resume", "output", "model", "data", "coco", "workers"}
IGNORED |= {"scheduler"}  # not in settings.json: where a run goes does not change its masks


def print_features_without_data(model) -> None:
    """A warning naming the model's features its training frames gave no value for."""
    from .progress import warn

    if model.features_without_data:
        warn(
            f"features {','.join(model.features_without_data)} had no value in any training "
            "pixel: the model does not use them (its tables for them are uniform)"
        )


def command_segment(args) -> None:
    """Masks and overlays, written frame by frame: the frames done are on disk if a run stops."""
    from .. import runs
    from ..files import write_text
    from ..io.coco import CocoCollector
    from ..model_file import load_model
    from ..viz.overlay import object_colors

    model = variant_model(args, load_model(args.model))
    print_features_without_data(model)
    output = Path(args.output)
    args = with_absolute_paths(args) if on_cluster(args) else with_data_found(args)
    check_apart(Path(args.data), output, "-o")
    check_coco_file(args)
    check_local_only(args, "coco")
    options = {key: value for key, value in vars(args).items() if key not in IGNORED}
    settings = runs.segment_settings(args.model, args.data, options)
    colors = object_colors(model.objects)
    files = runs.FileOptions(
        settings,
        colors,
        args.error_map,
        args.posteriors,
        masks=args.masks,
        overlay=not args.no_overlay,
        objects=model.objects,
    )
    written, coco = [], None
    failed = []  # frames that could not be read: they fail alone (jaxseg.runs.faults)
    try:
        with output_folder(output, args.force, resuming=args.resume):
            dataset = open_with_notes(args)
            skip = frames_to_skip(output, settings, args.resume, args.force)
            indices, positions = frames_selected(args, model, dataset, skip)
            plan = run_plan(args, model, dataset, indices, positions, output=output, files=files)
            with reporting(args, dataset, len(indices)) as (step, lacking):
                if on_cluster(args):
                    timing = run_on_cluster(
                        args,
                        "segment",
                        plan,
                        progress=step,
                        warnings=lacking,
                        written=written.append,
                    )
                else:
                    if args.coco:  # the segments' scores need the posteriors
                        coco = CocoCollector.for_dataset(dataset, model.objects)
                        plan = replace(plan, segmenter=plan.segmenter.with_posteriors())
                    clock = runs.Clock()
                    for frame, result in runs.written_frames(
                        plan, progress=step, warnings=lacking, clock=clock, failed=failed
                    ):
                        written.append(frame.name)
                        if coco is not None:
                            coco.add_segments(frame, result)
                    timing = clock.timing()
    except KeyboardInterrupt:
        if written:
            print(
                f"note: {counted(len(written), 'frame')} of this run are in {output}; the same "
                "command with --resume segments the others",
                file=sys.stderr,
            )
        raise
    per_frame = f" ({timing.segmentation * 1000:.1f} ms per frame)" if timing.frames else ""
    print(f"segmented {counted(timing.frames, 'frame')}{per_frame} -> {output}")
    if coco is not None:
        write_text(Path(args.coco), json.dumps(coco.results()))
        print(f"{counted(len(coco.segments), 'segment')} as COCO results -> {args.coco}")
    check_failed(failed, timing.frames)


def print_evaluation(evaluation) -> None:
    print(f"{'object':<36} {'P':>6} {'R':>6} {'F0.5':>6} {'pairs':>5}")
    for name, row in sorted(evaluation.per_object.items()):
        print(f"{name:<36} {row.precision:6.3f} {row.recall:6.3f} {row.f05:6.3f} {row.n_pairs:5d}")
    total = evaluation.summary
    print(
        f"{'ALL (F0.5 of mean P, mean R)':<36} {total.precision:6.3f} {total.recall:6.3f} "
        f"{total.f05:6.3f} {total.n_pairs:5d}"
    )
    print(evaluation_interval_line(evaluation))
    if evaluation.coco is not None:
        coco = evaluation.coco
        print(
            f"COCO mask AP {coco.ap:.3f}, AP50 {coco.ap50:.3f}, AP75 {coco.ap75:.3f} "
            f"({coco.n_segments} segments, {coco.n_truth} true instances)"
        )
    print(
        f"segmentation {evaluation.seconds_per_frame * 1000:.1f} ms per frame (all targets, after "
        f"compilation); features {evaluation.feature_seconds_per_frame * 1000:.1f} ms per frame"
    )


def check_test_frames(args, model, dataset, indices) -> None:
    """Before any segmenting: refuse test frames ``indices`` of the open ``dataset`` without
    labels; warn about those the model was fitted on."""
    from .. import runs
    from .progress import warn

    runs.check_labelled(dataset, indices)
    trained = runs.training_overlap(model, args.data, dataset, indices)
    if trained:
        listed = ", ".join(trained[:3]) + (", ..." if len(trained) > 3 else "")
        warn(
            f"{counted(len(trained), 'test frame')} of {len(indices)} ({listed}) "
            f"{'is a' if len(trained) == 1 else 'are'} training frame{'s' * (len(trained) > 1)} "
            "of the model: the scores are not held out"
        )


def command_evaluate(args) -> None:
    from .. import runs
    from ..files import write_text
    from ..model_file import load_model
    from ..viz.report import FrameViews, build_report

    model = variant_model(args, load_model(args.model))
    check_local_only(args, "report")
    for path in (args.json, args.report):
        if path:
            check_new_file(Path(path), args.force)
    args = with_absolute_paths(args) if on_cluster(args) else args
    dataset = open_with_notes(args)  # once: the checks and the run share it
    indices, positions = frames_selected(args, model, dataset)  # unknown objects first
    check_test_frames(args, model, dataset, indices)
    views = FrameViews(model.objects) if args.report else None
    plan = run_plan(args, model, dataset, indices, positions)
    with reporting(args, dataset, len(indices)) as (step, lacking):
        if on_cluster(args):
            evaluation, unlabelled = run_on_cluster(
                args, "evaluate", plan, progress=step, warnings=lacking
            )
        else:
            evaluation, unlabelled = runs.evaluate_plan(
                plan, also=views and views.add, progress=step, warnings=lacking
            )
    if unlabelled:
        shown = ", ".join(unlabelled[:3]) + (", ..." if len(unlabelled) > 3 else "")
        print(
            f"note: {counted(len(unlabelled), 'selected frame')} without labels not scored "
            f"({shown})",
            file=sys.stderr,
        )
    print_evaluation(evaluation)
    if args.json:
        write_text(Path(args.json), json.dumps(evaluation.to_json(), indent=1))
    if args.report:
        summary = report_summary(args, model, IGNORED | {"json", "report"})
        write_text(Path(args.report), build_report(evaluation, views, summary=summary))
        print(f"report -> {args.report}")
