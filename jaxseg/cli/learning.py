"""``jaxseg learn``: gradient descent on F0.5, with a line per validation above the progress bar
and the best parameters so far kept on Ctrl-C."""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

from .output import check_new_file
from .parser import parse_names
from .runtime import progress_bar
from .variants import load_indices, open_with_notes, parse_features


def print_parameters(params, reference, columns: tuple[str, str]) -> None:
    """The natural parameters of ``reference`` and ``params`` side by side, under ``columns``
    (their headers, in that order), with a note where ``params``' smoothing is past its reach."""
    from ..learn import parameter_table, smoothing_note

    print(f"{'parameter':<22} {columns[0]:>9} {columns[1]:>9}")
    for name, before, after in parameter_table(params, reference):
        note = smoothing_note(name, after)
        print(f"{name:<22} {before:9.4f} {after:9.4f}" + (f"  ({note})" if note else ""))


def validation_reporter(args) -> Callable:
    """``learn_parameters``' ``on_validation``: a line above the progress bar per validation."""
    from tqdm import tqdm

    where = "training frames, cross-validated" if args.val_frames is None else "validation frames"

    def report(step, best: bool) -> None:
        note = " (best so far)" if best else ""
        tqdm.write(f"step {step.step}: F0.5 {step.val_f05:.3f} on {where}{note}", file=sys.stderr)

    return report


def command_learn(args) -> None:
    from .. import runs
    from ..constants import FEATURES
    from ..files import write_png
    from ..io import select_frames
    from ..learn import LearnConfig, check_frames, learn_parameters, learning_curve_png
    from ..model_file import load_model, save_model
    from ..params import paper_params

    output = Path(args.output)
    check_new_file(output, args.force)
    curve = output.with_suffix(".curve.png")
    check_new_file(curve, args.force)
    frozen = parse_names(args.freeze)
    config = LearnConfig(  # bad settings fail before any reading
        steps=args.steps,
        learning_rate=args.learning_rate,
        batch_size=args.batch_size,
        temperature=args.temperature,
        learn_trust=args.trust,
        frozen=frozen,
        l2=args.l2,
    )
    features = parse_features(args.features)  # before any frame is read
    init = load_model(args.init) if args.init else None
    if init is not None and args.features is not None:  # its parameters, the features asked
        init = dataclasses.replace(init, features=features)
    elif init is not None and init.features != FEATURES:
        chosen = ",".join(init.features)
        print(f"features of {args.init}: {chosen} (--features to choose)", file=sys.stderr)
    dataset = open_with_notes(args)
    train_indices = select_frames(dataset, args.frames)
    val_indices = None if args.val_frames is None else select_frames(dataset, args.val_frames)
    check_frames(
        [dataset.frame_names[i] for i in train_indices],
        None if val_indices is None else [dataset.frame_names[i] for i in val_indices],
    )
    train = load_indices(dataset, train_indices, args.quiet)
    val = None if val_indices is None else load_indices(dataset, val_indices, args.quiet)
    with progress_bar(args.steps, "learning", args.quiet, unit="step") as step:
        learned = learn_parameters(
            train,
            config,
            val=val,
            init=init,
            features=features,
            info={
                **runs.training_info(args.data, args.frames),
                "val_frames": args.val_frames,
                "init": args.init,
                "trust": args.trust,
                "frozen": list(frozen),
                "l2": args.l2,
                "learning_rate": args.learning_rate,
                "steps": args.steps,
                "batch_size": args.batch_size,
                "temperature": args.temperature,
            },
            progress=step,
            on_validation=None if args.quiet else validation_reporter(args),
            keep_on_interrupt=True,
        )
    model = learned.model
    save_model(model, output)
    write_png(curve, learning_curve_png(learned, title=str(args.data)))
    print_parameters(model.params, init.params if init else paper_params(), ("start", "learned"))
    print(
        f"kept step {learned.best_step} (best F0.5 on {learned.validation}: "
        f"{model.info['kept_f05']:.3f}); "
        f"stopped {learned.stopped}; {learned.seconds_per_step:.2f} s per step -> {output}, "
        f"learning curve {curve}"
    )
    if learned.interrupted:
        raise KeyboardInterrupt  # saved; the exit status still says it was stopped
