"""One function per command: read the options, call the library, print what was done. Each
imports its heavy modules when it runs."""

from __future__ import annotations

import json
import time
from pathlib import Path

from ..checks import counted, printable
from ..errors import JaxsegError
from .comparing import command_compare
from .importing import command_import
from .learning import command_learn, print_parameters
from .output import (
    check_apart,
    check_dataset_folder,
    check_new_file,
    output_folder,
    with_data_found,
)
from .progress import progress_bar
from .segmenting import IGNORED as IGNORED  # the options settings.json leaves out
from .segmenting import command_evaluate, command_segment, print_features_without_data
from .segmenting import print_evaluation as print_evaluation
from .variants import load_selected, parse_features


def command_fit(args) -> None:
    from .. import runs
    from ..frame import SHELF
    from ..model import fit_model
    from ..model_file import save_model
    from ..parameter_sets.sets import load_parameter_set

    output = Path(args.output)
    check_new_file(output, args.force)
    features = parse_features(args.features)  # before any frame is read
    params, source = load_parameter_set(args.params)
    prepared = load_selected(args, args.frames, args.quiet)
    model = fit_model(
        prepared.frames,
        prepared.features,
        use_features=features,
        params=params,
        info={**runs.training_info(args.data, args.frames), **source},
    )
    save_model(model, output)
    print_features_without_data(model)
    objects = [name for name in model.objects if name != SHELF]
    fitted = f"{counted(len(objects), 'object')} on {counted(len(prepared.frames), 'frame')}"
    print(f"fitted {fitted} -> {output}")
    print_objects(model)


def print_objects(model) -> None:
    """One line per object: how many training masks it had and their mean size."""
    from ..frame import SHELF

    for name in model.objects:
        if name == SHELF:
            continue
        sizes = model.sizes.get(name, [])  # none for an object never visible
        note = (
            f"{len(sizes)} masks, mean {sum(sizes) / len(sizes):.0f} px"
            if sizes
            else "never visible"
        )
        print(f"  {name}: {note}")


def command_info(args) -> None:
    from ..checks import check_png_name
    from ..core.params import paper_params
    from ..files import write_png
    from ..model_file import load_model
    from ..viz.show import tables_figure

    if args.tables:
        check_png_name(args.tables)
        check_new_file(Path(args.tables), args.force)
    model = load_model(args.model)
    against = load_model(args.against) if args.against else None
    objects = counted(len(model.objects) - 1, "object")
    used = [name for name in model.features if name not in model.features_without_data]
    print(f"{args.model}: {objects}, features {','.join(used)}")
    if model.features_without_data:
        print(
            f"  not used: {','.join(model.features_without_data)} (no training pixel had a "
            "value: the training frames lacked that information)"
        )
    print_objects(model)
    print("made with:" if model.info else "made with: (not recorded)")
    for key, value in model.info.items():
        print(f"  {printable(str(key))}: {printable(str(value))}")
    reference = against.params if against else paper_params()
    names = (Path(args.against).stem if against else "paper", "model")
    print_parameters(model.params, reference, names)
    if args.tables:
        title = f"{args.model}: likelihood tables p(bin | object), {names[0]} dashed"
        write_png(Path(args.tables), tables_figure(model, reference, names=names, title=title))
        print(f"likelihood tables -> {args.tables}")


def command_demo(args) -> None:
    from .. import runs
    from ..files import write_text
    from ..model import fit_model
    from ..model_file import save_model
    from ..synthetic import DEMO_CATALOGUE, generate_frames
    from ..viz.overlay import object_colors

    start = time.perf_counter()
    least = 2 * len(DEMO_CATALOGUE)
    if args.frames < least:
        raise JaxsegError(f"--frames must be at least {least}, so that training shows every object")
    output = Path(args.output)
    with output_folder(output, args.force):
        frames = generate_frames(args.frames, seed=args.seed)
        half = args.frames // 2
        prepared = runs.prepare(frames)
        model = fit_model(frames[:half], prepared.features[:half], info={"data": "synthetic demo"})
        save_model(model, output / "model.json")
        test = prepared._replace(frames=frames[half:], features=prepared.features[half:])
        evaluation = runs.evaluate(model, test)
        print(
            f"synthetic demo: {len(frames)} frames (seed {args.seed}), fit on {half}, tested on "
            f"{len(frames) - half}"
        )
        print_evaluation(evaluation)
        colors = object_colors(model.objects)
        runs.write_segments(output, test.frames, evaluation.results, colors=colors)
        write_text(output / "evaluation.json", json.dumps(evaluation.to_json(), indent=1))
        print(
            f"overlays, masks, model.json and evaluation.json in {output}/ "
            f"({time.perf_counter() - start:.1f} s in all)"
        )


def command_convert(args) -> None:
    from ..io import describe_dataset, resolve_data_path, select_frames, write_generic_dataset
    from .variants import open_with_notes

    dest = Path(args.dest)
    check_apart(resolve_data_path(args.data), dest, "DEST")
    if args.to == "coco":
        return convert_to_coco(args)
    check_dataset_folder(dest, args.force)
    dataset = open_with_notes(args)
    indices = select_frames(dataset, args.frames)
    with progress_bar(len(indices), f"converting {dataset.name}", args.quiet) as step:
        path = write_generic_dataset(
            (dataset[index] for index in indices),
            dest,
            name=dataset.name,
            notes=dataset.notes,
            overwrite=args.force,
            progress=step,
        )
    converted = f"{counted(len(indices), 'frame')} of {describe_dataset(dataset)}"
    print(f"converted {converted} -> {path} (generic)")


def convert_to_coco(args) -> None:
    """``convert --to coco``: the labelled frames' ground truth as one COCO file."""
    from ..files import write_text
    from ..io import select_frames
    from ..io.coco import CocoCollector
    from .variants import open_with_notes

    check_new_file(Path(args.dest), args.force)
    dataset = open_with_notes(args)
    indices = select_frames(dataset, args.frames)
    coco, unlabelled = CocoCollector.for_dataset(dataset), 0
    with progress_bar(len(indices), f"converting {dataset.name}", args.quiet) as step:
        for index in indices:
            frame = dataset[index]
            if frame.masks is None:
                unlabelled += 1
            else:
                coco.add_truth(frame)
            step(1)
    write_text(Path(args.dest), json.dumps(coco.ground_truth()))
    left = f", {counted(unlabelled, 'frame')} without labels left out" if unlabelled else ""
    print(
        f"converted {counted(len(coco.images), 'frame')} ({counted(len(coco.truth), 'instance')}, "
        f"{len(coco.categories)} categories{left}) -> {args.dest} (COCO)"
    )


def command_show(args) -> None:
    from ..files import write_png
    from ..viz.show import frame_figure

    output = Path(args.output)
    typed, args = args.data, with_data_found(args)
    check_apart(Path(args.data), output, "-o")
    with output_folder(output, args.force):
        prepared = load_selected(args, args.frames, args.quiet)
        with progress_bar(len(prepared.frames), "drawing", args.quiet) as step:
            for frame, features in zip(prepared.frames, prepared.features):
                picture = frame_figure(frame, features, title=f"{typed}: {frame.name}")
                write_png(output / f"{frame.name}.png", picture)
                step(1)
        print(f"drew {counted(len(prepared.frames), 'frame')} -> {output}/<frame>.png")


def command_benchmark(args) -> None:
    from ..synthetic import benchmark

    start = time.perf_counter()
    sizes = benchmark.parse_split_sizes(args.frames_per_split)
    benchmark.check_split_sizes(sizes)
    height, width = benchmark.parse_image_size(args.size)
    check_dataset_folder(Path(args.output), args.force)
    benchmark.generic_writer()  # fails before minutes of rendering where it is missing
    with progress_bar(sum(sizes.values()), "rendering", args.quiet) as step:
        output = benchmark.write_benchmark(
            args.output,
            seed=args.seed,
            frames_per_split=sizes,
            shape=(height, width),
            overwrite=args.force,
            progress=step,
        )
    counts = ", ".join(f"{split} {count}" for split, count in sizes.items())
    print(
        f"benchmark (seed {args.seed}, {width}x{height}): {counts} frames -> {output} "
        f"({time.perf_counter() - start:.0f} s)"
    )


COMMANDS = {
    "fit": command_fit,
    "segment": command_segment,
    "evaluate": command_evaluate,
    "compare": command_compare,
    "demo": command_demo,
    "learn": command_learn,
    "convert": command_convert,
    "import": command_import,
    "show": command_show,
    "info": command_info,
    "benchmark": command_benchmark,
}
