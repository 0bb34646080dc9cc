"""From the command's options to the library's: the data set opened with its notes printed,
frames read under progress bars, the segmenter the variant options ask for."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from contextlib import contextmanager

from ..checks import counted, shown
from .parser import parse_names
from .progress import progress_bar, warn


def parse_features(text: str | None) -> tuple[str, ...]:
    """``--features``: all of them when not given (``known_features`` checks the names)."""
    from ..constants import FEATURES
    from ..model import known_features

    return FEATURES if text is None else known_features(parse_names(text))


def open_with_notes(args):
    """Open the data set (refining its shelf pose where asked or needed) and print its
    warnings once."""
    from .. import runs

    dataset = runs.open_data(
        args.data, shelf_models=args.shelf_models, refine_shelf=getattr(args, "refine_shelf", None)
    )
    for note in dataset.notes:
        warn(note)
    return dataset


def print_shelf_report(dataset) -> None:
    """The shelf tracking's report line, where the data set's pose was refined, and a warning
    per frame whose refinement failed (it keeps the given pose)."""
    from .. import runs

    for line in runs.shelf_warnings(dataset):
        warn(line)
    report = runs.shelf_report(dataset)
    if report is not None:
        print(report)


def load_indices(dataset, indices: list[int], quiet: bool):
    """The frames ``indices`` of an open data set, with their features (``Prepared``)."""
    from .. import runs

    with progress_bar(len(indices), f"loading {dataset.name}", quiet) as step:
        frames = runs.load_frames(dataset, indices, step)
    lacking = runs.FrameWarnings()
    lacking.add(frames)
    for line in lacking.lines():
        warn(line)
    print_shelf_report(dataset)
    with progress_bar(len(frames), "features", quiet) as step:
        return runs.prepare(frames, step)


def load_selected(args, selection: str | None, quiet: bool):
    """The frames ``selection`` of the data set ``args.data``, with their features."""
    from ..io import select_frames

    dataset = open_with_notes(args)
    return load_indices(dataset, select_frames(dataset, selection), quiet)


def segment_config(args):
    from ..segments.shapes import SegmentConfig

    return SegmentConfig(
        labelling=args.labelling,
        selection=args.selection,
        convex=not args.no_convex,
        shrink=not args.no_shrink,
        greedy=not args.no_greedy,
        dense="exact" if getattr(args, "exact", False) else "fast",
    ).check()


def variant_model(args, model):
    """``model`` using only ``--features`` of its features where given (names it was not fitted
    with are refused; the commands call this before reading any frame)."""
    from .. import runs

    features = None if args.features is None else parse_features(args.features)
    return runs.variant_model(model, features)


def variant_segmenter(args, model, tested: Sequence[str] = ()):
    """The segmenter the variant options ask for (``tested``: the frames it will segment; a
    forest trained on some of them is warned about)."""
    from .. import runs

    model = variant_model(args, model)
    config = segment_config(args)
    train = None
    if args.posterior != "likelihoods":
        runs.forest_source(model, args.forest_train)  # refuses a bad --forest-train first
        if args.forest_train is None and not args.quiet:
            data, frames = runs.recorded_data(model.info), model.info.get("frames")
            data, frames = shown(data, 200), shown(frames, 200)
            print(f"forest trained on the model's training frames: {data}, frames {frames}")

        def load(data: str, selection: str | None):
            options = argparse.Namespace(**{**vars(args), "data": data})
            return load_selected(options, selection, args.quiet)

        train, shared = runs.forest_training(
            model, args.forest_train, data=args.data, tested=tested, load=load
        )
        if shared:
            warn(
                f"the forest is trained on {counted(len(shared), 'frame')} it segments "
                f"({', '.join(shared[:3])}{', ...' if len(shared) > 3 else ''}): they are not "
                "held out"
            )
    return runs.variant_segmenter(
        model,
        config,
        posterior=args.posterior,
        train=train,
        seed=args.seed,
        n_trees=args.forest_trees,
        min_samples_leaf=args.forest_leaf,
    )


def with_extra_candidates(args, model, prepared, positions: list[int]):
    """``prepared`` with ``--extra-candidates`` added (``positions``: its frames' places in the
    selection, on which their draws depend)."""
    from .. import runs

    return runs.with_extra_candidates(
        prepared, model.objects, args.extra_candidates, seed=args.seed, positions=positions
    )


def frames_selected(args, model, dataset, skip=None) -> tuple[list[int], list[int]]:
    """The selected frames of the open ``dataset`` to segment, as (indices, places in the
    selection), less those ``skip`` (a function of the selected frames' names) returns;
    frames with objects ``model`` does not know are refused before any frame is read."""
    from .. import runs
    from ..io import select_frames

    names = [dataset.frame_names[index] for index in select_frames(dataset, args.frames)]
    skipped = skip(names) if skip is not None else set()
    return runs.frames_to_segment(dataset, model, args.frames, skipped)


def run_plan(args, model, dataset, indices, positions, **fields):
    """The ``jaxseg.runs.RunPlan`` of the frames ``indices`` of ``dataset``, with the variant
    options' segmenter (``fields``: the plan's output folder and files)."""
    from .. import runs

    segmenter = variant_segmenter(args, model, [dataset.frame_names[i] for i in indices])
    return runs.RunPlan(
        dataset,
        tuple(indices),
        segmenter,
        positions=tuple(positions),
        extra_candidates=args.extra_candidates,
        seed=args.seed,
        **fields,
    )


@contextmanager
def reporting(args, dataset, count: int):
    """A progress bar of ``count`` frames and the ``FrameWarnings`` a run collects; the frames'
    warnings and the shelf tracking's report are printed at the end, also when a run stops on
    an error."""
    from .. import runs

    lacking = runs.FrameWarnings()
    try:
        with progress_bar(count, f"segmenting {dataset.name}", args.quiet) as step:
            yield step, lacking
    finally:
        for line in lacking.lines():
            warn(line)
        print_shelf_report(dataset)
