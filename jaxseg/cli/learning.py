"""``jaxseg learn``: gradient descent on F0.5, with a line per validation above the progress bar
and the best parameters so far kept on Ctrl-C."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

from .output import check_new_file
from .parser import parse_names
from .progress import progress_bar
from .variants import load_indices, open_with_notes, parse_features


def print_parameters(params, reference, columns: tuple[str, str]) -> None:
    """The natural parameters of ``reference`` and ``params`` side by side, under ``columns``
    (their headers, in that order), with a note where ``params``' smoothing is past its reach."""
    from ..learn import parameter_table, smoothing_note

    print(f"{'parameter':<22} {columns[0]:>9} {columns[1]:>9}")
    for name, before, after in parameter_table(params, reference):
        note = smoothing_note(name, after)
        print(f"{name:<22} {before:9.4f} {after:9.4f}" + (f"  ({note})" if note else ""))


def validation_reporter(where: str) -> Callable:
    """``learn_parameters``' ``on_validation``: a line above the progress bar per validation,
    measured on ``where``."""
    from tqdm import tqdm

    def report(step, best: bool) -> None:
        note = " (best so far)" if best else ""
        tqdm.write(f"step {step.step}: F0.5 {step.val_f05:.3f} on {where}{note}", file=sys.stderr)

    return report


def scene_spec(item: str, frames: str | None) -> tuple[str, str | None]:
    """``DATA[:FRAMES]`` as (data, frames): an existing folder is DATA whole; frames given both
    ways is an error. ``frames`` is ``--frames``, the default for items without their own."""
    from ..errors import JaxsegError

    data, colon, own = item.rpartition(":")
    if not colon or not data or Path(item).exists():
        return item, frames
    if frames is not None:
        raise JaxsegError(f"{item}: frames given twice (as :{own} and as --frames {frames})")
    return data, own


def command_learn(args) -> None:
    specs = [scene_spec(item, args.frames) for item in args.data]
    several = len(specs) > 1 or args.val_scene or args.augment
    if several:
        return command_learn_scenes(args, specs)
    args.data, args.frames = specs[0]
    return command_learn_one(args)


def learn_config(args):
    """The ``LearnConfig`` of the options (bad settings fail before any reading)."""
    from ..learn import LearnConfig

    return LearnConfig(
        steps=args.steps,
        learning_rate=args.learning_rate,
        batch_size=args.batch_size,
        temperature=args.temperature,
        learn_trust=args.trust,
        frozen=parse_names(args.freeze),
        l2=args.l2,
        select=args.select,
    )


def settings_info(args) -> dict:
    """What a learned model records of the learning options."""
    return {
        "init": args.init,
        "trust": args.trust,
        "frozen": list(parse_names(args.freeze)),
        "l2": args.l2,
        "learning_rate": args.learning_rate,
        "steps": args.steps,
        "batch_size": args.batch_size,
        "temperature": args.temperature,
        "select": args.select,
    }


def starting_model(args):
    """``--init``'s model (with ``--features``' features where given), or None; and the
    features to learn with. Both before any frame is read."""
    from ..constants import FEATURES
    from ..model_file import load_model

    features = parse_features(args.features)
    init = load_model(args.init) if args.init else None
    if init is not None and args.features is not None:  # its parameters, the features asked
        init = dataclasses.replace(init, features=features)
    elif init is not None and init.features != FEATURES:
        chosen = ",".join(init.features)
        print(f"features of {args.init}: {chosen} (--features to choose)", file=sys.stderr)
    return init, features


def output_paths(args) -> tuple[Path, Path]:
    """MODEL and its curve's PNG, each checked new (or ``--force``)."""
    output = Path(args.output)
    check_new_file(output, args.force)
    curve = output.with_suffix(".curve.png")
    check_new_file(curve, args.force)
    return output, curve


def finish(learned, init, output: Path, curve: Path, title: str) -> None:
    """Save the learned model and its curve, print the parameters and the summary line."""
    from ..core.params import paper_params
    from ..files import write_png
    from ..learn import learning_curve_png
    from ..model_file import save_model

    model = learned.model
    save_model(model, output)
    write_png(curve, learning_curve_png(learned, title=title))
    print_parameters(model.params, init.params if init else paper_params(), ("start", "learned"))
    if "cv_gain" in model.info:
        print(selection_summary(model.info))
        print(
            f"{learned.stopped}; {learned.seconds_per_step:.2f} s per step -> {output}, "
            f"learning curve {curve}"
        )
    else:
        print(
            f"kept step {learned.best_step} (best F0.5 on {learned.validation}: "
            f"{model.info['kept_f05']:.3f}); "
            f"stopped {learned.stopped}; {learned.seconds_per_step:.2f} s per step -> {output}, "
            f"learning curve {curve}"
        )
    if learned.interrupted:
        raise KeyboardInterrupt  # saved; the exit status still says it was stopped


def selection_summary(info: dict) -> str:
    """One line: what cross-validation chose, its gain over the start with the interval, and
    whether the start was kept (``crossval.Choice.to_info``)."""
    low_high = info["cv_ci95"]
    interval = "no interval" if low_high is None else f"{low_high[0]:+.3f} .. {low_high[1]:+.3f}"
    gain = f"CV gain {info['cv_gain']:+.3f} F0.5 over the start (95 % interval {interval})"
    if info["kept_start"]:
        return (
            f"{info['selection']}: start kept, the best candidate ({info['best_candidate']}) "
            f"does not clearly help: {gain}"
        )
    return f"{info['selection']}: chose {info['chosen']}, {gain}"


def progress_total(args) -> int:
    """The steps the progress bar counts: the descent's, or cross-validation's folds and the
    final descent's (at most)."""
    from ..learn.config import CHECKPOINTS, FOLDS

    if args.select != "cv" or args.val_frames is not None:
        return args.steps
    return (FOLDS + 1) * min(args.steps, max(CHECKPOINTS))


def command_learn_one(args) -> None:
    from .. import runs
    from ..io import select_frames
    from ..learn import check_frames, learn_parameters

    output, curve = output_paths(args)
    config = learn_config(args)  # bad settings fail before any reading
    init, features = starting_model(args)
    dataset = open_with_notes(args)
    train_indices = select_frames(dataset, args.frames)
    val_indices = None if args.val_frames is None else select_frames(dataset, args.val_frames)
    check_frames(
        [dataset.frame_names[i] for i in train_indices],
        None if val_indices is None else [dataset.frame_names[i] for i in val_indices],
    )
    train = load_indices(dataset, train_indices, args.quiet)
    val = None if val_indices is None else load_indices(dataset, val_indices, args.quiet)
    where = "training frames, cross-validated" if args.val_frames is None else "validation frames"
    with progress_bar(progress_total(args), "learning", args.quiet, unit="step") as step:
        learned = learn_parameters(
            train,
            config,
            val=val,
            init=init,
            features=features,
            info={
                **runs.training_info(args.data, args.frames),
                "val_frames": args.val_frames,
                **settings_info(args),
            },
            progress=step,
            on_validation=None if args.quiet else validation_reporter(where),
            keep_on_interrupt=True,
        )
    finish(learned, init, output, curve, str(args.data))


def load_scene(args, data: str, frames: str | None):
    """A ``Scene`` of the frames ``frames`` of data set ``data`` (the shelf options of ``args``)."""
    from ..io import select_frames
    from ..learn.scenes import Scene

    scene_args = argparse.Namespace(**{**vars(args), "data": data})
    dataset = open_with_notes(scene_args)
    prepared = load_indices(dataset, select_frames(dataset, frames), args.quiet)
    return Scene(f"{data}:{frames or 'all'}", prepared)


def command_learn_scenes(args, specs) -> None:
    """``jaxseg learn A B ...``: one parameter set over several scenes (``learn_scenes``)."""
    from ..errors import JaxsegError
    from ..learn.augment import Augmentation, parse_kinds
    from ..learn.scenes import learn_scenes

    if args.val_frames is not None:
        raise JaxsegError(
            "--val-frames holds frames of one data set out; with several scenes hold whole "
            "scenes out with --val-scene DATA[:FRAMES]"
        )
    output, curve = output_paths(args)
    config = learn_config(args)
    augmentation = None
    if args.augment is not None:
        augmentation = Augmentation(kinds=parse_kinds(args.augment), copies=args.augment_copies)
    init, features = starting_model(args)
    train = [load_scene(args, data, frames) for data, frames in specs]
    val = [load_scene(args, *scene_spec(item, None)) for item in args.val_scene or ()]
    where = "held-out scenes" if val else "training scenes"
    with progress_bar(args.steps, "learning", args.quiet, unit="step") as step:
        learned = learn_scenes(
            train,
            config,
            val=val,
            augmentation=augmentation,
            seed=args.seed,
            init=None if init is None else init.params,
            features=features,
            info=settings_info(args),
            progress=step,
            on_validation=None if args.quiet else validation_reporter(f"{where}, cross-validated"),
            keep_on_interrupt=True,
        )
    finish(learned, init, output, curve, ", ".join(scene.name for scene in train))
