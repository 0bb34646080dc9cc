"""What the figure scripts share: data specs, fitting, evaluation, and the three outputs of a
figure (PNG plot, Markdown table, JSON of the numbers).

A data spec is ``NAME[:FRAMES]``: NAME a data set folder jaxseg reads (or a folder name under
$JAXSEG_DATA), or ``synthetic``: the demo generator's frames (``jaxseg.generate_frames``, with
``--synthetic-frames`` and ``--synthetic-seed``); FRAMES a selection such as ``0-7`` (default:
all). Every script takes one ``--train`` spec and one or more ``--test`` specs, so it runs on any
data set: on apc2016-mit-binB as ``--train apc2016-mit-binB:0-7 --test apc2016-mit-binB:8-14``,
on the synthetic benchmark (``jaxseg benchmark -o warehouse``) as
``--train warehouse:lab-train --test warehouse:lab-test --test warehouse:venue-test``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from functools import cache
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import provenance  # noqa: E402
from tqdm import tqdm  # noqa: E402

import jaxseg  # noqa: E402
from jaxseg import console  # noqa: E402
from jaxseg.console import whole_number  # noqa: E402
from jaxseg.constants import MAX_SEED  # noqa: E402
from jaxseg.runs import Evaluation, Prepared  # noqa: E402
from jaxseg.synthetic import SyntheticObject, generate_frames  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"
SYNTHETIC = "synthetic"
DPI = 80


class Split(NamedTuple):
    """Labelled frames of one data spec, with their features."""

    label: str
    prepared: Prepared


OUTPUT_SUFFIXES = (".png", ".md", ".json")  # the three files of a figure


def run(main: Callable[[], object], *, cache: bool = True) -> None:
    """Run a script's ``main`` as the ``jaxseg`` command runs its commands
    (``jaxseg.console``): bad input ends it with one line (exit status 2), Ctrl-C or SIGTERM
    with one line (130, 143). Compiled programs are cached between runs, as the command's,
    unless ``cache`` is False (a script that times compiling)."""
    console.handle_stop_signals()

    def work() -> None:
        if cache:
            console.use_compilation_cache(console.compilation_cache_dir(os.environ))
        main()

    console.exit_with(console.reported(Path(sys.argv[0]).name, work))


def parser(doc: str, figure: str) -> argparse.ArgumentParser:
    """The options every script takes, described by the first paragraph of the script's
    ``doc``; ``figure`` names its output files by default."""
    parser = argparse.ArgumentParser(description=" ".join(doc.split("\n\n")[0].split()))
    parser.add_argument("--train", default="apc2016-mit-binB:0-7", metavar="DATA[:FRAMES]")
    parser.add_argument(
        "--test",
        action="append",
        metavar="DATA[:FRAMES]",
        help="test frames; repeat for several test sets (default: apc2016-mit-binB:8-14)",
    )
    parser.add_argument("--name", help="results folder name (default: the training data set's)")
    parser.add_argument("--out", type=Path, help="output folder (default: results/<name>)")
    parser.add_argument(
        "--figure", default=figure, help=f"name of the output files (default: {figure})"
    )
    parser.add_argument(
        "--force", action="store_true", help="replace the figure's files where they exist"
    )
    parser.add_argument("--synthetic-frames", type=whole_number(1), default=48)
    parser.add_argument("--synthetic-seed", type=whole_number(0, MAX_SEED), default=0)
    parser.add_argument("--shelf-models", help="folder of bin models")
    parser.add_argument(
        "--seed", type=whole_number(0, MAX_SEED), default=0, help="seed of random choices"
    )
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bars")
    return parser


def parse(parser: argparse.ArgumentParser, argv: Sequence[str] | None = None):
    """The command line's arguments; where the figure's files would go is checked before any
    work (``check_outputs``)."""
    args = parser.parse_args(argv)
    args.test = args.test or ["apc2016-mit-binB:8-14"]
    twice = [spec for spec in args.test if args.test.count(spec) > 1]
    if twice:
        raise jaxseg.JaxsegError(f"--test {twice[0]} is given twice")
    name = args.name or Path(args.train.partition(":")[0]).name
    args.out = args.out or RESULTS / name
    check_outputs(args.out, args.figure, args.force)
    args.started = time.perf_counter()
    return args


def check_outputs(out: Path, figure: str, force: bool) -> None:
    """Raise ``JaxsegError`` where the figure's files cannot go to folder ``out``: a figure
    name that is not a plain file name, an ``out`` that is a file or whose parent folder is
    missing, or, without ``force``, files of the figure already there."""
    if not figure or Path(figure).name != figure or figure.startswith("."):
        raise jaxseg.JaxsegError(f"--figure must be a plain file name, got {figure!r}")
    if out.exists() and not out.is_dir():
        raise jaxseg.JaxsegError(f"output folder {out} is a file, not a folder")
    if not out.absolute().parent.is_dir():
        raise jaxseg.JaxsegError(
            f"output folder {out}: folder {out.absolute().parent} does not exist"
        )
    there = [out / (figure + suffix) for suffix in OUTPUT_SUFFIXES]
    there = [path for path in there if path.exists()]
    if there and not force:
        raise jaxseg.JaxsegError(f"{there[0]} exists; pass --force to replace it")


def progress(total: int, description: str, quiet: bool, unit: str = "frame"):
    return tqdm(total=total, desc=description, unit=unit, disable=quiet, leave=False)


@cache
def _dataset(name: str, shelf_models: str | None, synthetic_frames: int, synthetic_seed: int):
    if name == SYNTHETIC:
        return generate_frames(synthetic_frames, seed=synthetic_seed)
    return jaxseg.open_dataset(name, shelf_models=shelf_models)


def load(spec: str, args) -> Split:
    """The frames of a data spec with their features (progress per frame)."""
    name, _, selection = spec.partition(":")
    data = _dataset(name, args.shelf_models, args.synthetic_frames, args.synthetic_seed)
    indices = jaxseg.select_frames(data, selection or None)
    frames = []
    with progress(len(indices), f"loading {spec}", args.quiet) as bar:
        for index in indices:
            frames.append(data[index])
            bar.update()
    with progress(len(frames), f"features {spec}", args.quiet) as bar:
        prepared = jaxseg.prepare(frames, bar.update)
    return Split(f"{Path(name).name}:{selection}" if selection else Path(name).name, prepared)


def setup(args) -> tuple[Split, list[Split]]:
    """The training split and the test splits of the command line."""
    return load(args.train, args), [load(spec, args) for spec in args.test]


def fit(split: Split, **options) -> jaxseg.Model:
    info = {"data": split.label}
    return jaxseg.fit_model(split.prepared.frames, split.prepared.features, info=info, **options)


def evaluate(
    model: jaxseg.Model,
    split: Split,
    args,
    config: jaxseg.SegmentConfig = jaxseg.SegmentConfig(),
    *,
    segmenter: jaxseg.Segmenter | None = None,
    prepared: Prepared | None = None,
    description: str = "",
) -> Evaluation:
    """Segment and score one split (progress per frame)."""
    prepared = prepared if prepared is not None else split.prepared
    with progress(len(prepared.frames), f"{description} {split.label}".strip(), args.quiet) as bar:
        return jaxseg.evaluate(model, prepared, config, bar.update, segmenter=segmenter)


def scores(evaluation: Evaluation) -> dict:
    """The summary numbers of an evaluation, for tables and JSON."""
    s = evaluation.summary
    return {
        "precision": round(s.precision, 6),
        "recall": round(s.recall, 6),
        "f05": round(s.f05, 6),
        "pairs": s.n_pairs,
        "ms_per_frame": round(1000 * evaluation.seconds_per_frame, 1),
    }


def per_object(evaluation: Evaluation) -> dict:
    return {
        name: {
            key: round(value, 6) if isinstance(value, float) else value
            for key, value in row._asdict().items()
        }
        for name, row in sorted(evaluation.per_object.items())
    }


def table(headers: Sequence[str], rows: Sequence[Sequence]) -> str:
    """A Markdown table; floats with three decimals.

    >>> print(table(["a", "b"], [["x", 0.5]]))
    | a | b |
    |---|---|
    | x | 0.500 |
    """

    def cell(value):
        return f"{value:.3f}" if isinstance(value, float) else str(value)

    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(cell(value) for value in row) + " |" for row in rows]
    return "\n".join(lines)


def score_table(first: str, results: dict[str, dict]) -> str:
    """A Markdown table of named score rows (``scores``): name, P, R, F0.5.

    >>> print(score_table("model", {"a": {"precision": 1.0, "recall": 0.5, "f05": 0.8}}))
    | model | P | R | F0.5 |
    |---|---|---|---|
    | a | 1.000 | 0.500 | 0.800 |
    """
    rows = [[name, r["precision"], r["recall"], r["f05"]] for name, r in results.items()]
    return table([first, "P", "R", "F0.5"], rows)


def write_outputs(args, fig, markdown: str, numbers: dict) -> None:
    """``<out>/<figure>.png``, ``.md`` and ``.json``; prints the table and the run time."""
    figure = args.figure
    args.out.mkdir(exist_ok=True)
    seconds = time.perf_counter() - args.started
    command = provenance.command()
    fig.savefig(args.out / f"{figure}.png", dpi=DPI, bbox_inches="tight")
    plt.close(fig)
    (args.out / f"{figure}.md").write_text(provenance.header(args.started) + markdown + "\n")
    record = {
        "figure": figure,
        "command": command.strip(),
        "train": args.train,
        "test": args.test,
        "seconds": round(seconds, 1),
        "commit": provenance.commit(),
        **numbers,
    }
    (args.out / f"{figure}.json").write_text(json.dumps(record, indent=1) + "\n")
    print(markdown)
    print(f"{figure}: {seconds:.0f} s -> {args.out}/{figure}.png, .md, .json")


def random_catalogue(count: int, seed: int) -> list[SyntheticObject]:
    """``count`` random synthetic objects (boxes and cylinders of random colours, patterns and
    sizes), named ``distractor_NN``, to give a model more known objects than a data set shows."""
    rng = np.random.default_rng(seed)
    catalogue = []
    for index in range(count):
        shape = "box" if rng.random() < 0.6 else "cylinder"
        width = float(rng.uniform(0.04, 0.10))
        size = (width, width if shape == "cylinder" else float(rng.uniform(0.03, 0.12)))
        catalogue.append(
            SyntheticObject(
                f"distractor_{index:02d}",
                shape,
                (*size, float(rng.uniform(0.04, 0.18))),
                tuple(int(v) for v in rng.integers(0, 256, 3)),
                tuple(int(v) for v in rng.integers(0, 256, 3)),
                str(rng.choice(["plain", "stripes", "checker"])),
                bool(rng.random() < 0.15),
            )
        )
    return catalogue


def distractor_model(count: int, seed: int, frames_per_object: int = 3) -> jaxseg.Model:
    """A model of ``count`` random synthetic objects, fitted on generated frames that show each
    of them ``frames_per_object`` times."""
    catalogue = random_catalogue(count, seed)
    frames = generate_frames(count * frames_per_object, seed=seed, catalogue=catalogue)
    prepared = jaxseg.prepare(frames)
    return jaxseg.fit_model(frames, prepared.features, info={"data": f"distractors seed {seed}"})


METRICS = (("precision", "precision"), ("recall", "recall"), ("F0.5", "f05"))  # (label, key)


def score_series(rows: Sequence[dict]) -> dict[str, list[float]]:
    """Precision, recall and F0.5 of score rows (``scores``), as bar series per metric.

    >>> score_series([{"precision": 1.0, "recall": 0.5, "f05": 0.8}])["F0.5"]
    [0.8]
    """
    return {label: [row[key] for row in rows] for label, key in METRICS}


def grouped_bars(ax, groups: Sequence[str], series: dict[str, Sequence[float]], *, ylabel: str):
    """Bars of several series per group (e.g. P, R, F0.5 per object)."""
    width = 0.8 / max(len(series), 1)
    positions = np.arange(len(groups))
    for offset, (name, values) in enumerate(series.items()):
        ax.bar(positions + (offset - (len(series) - 1) / 2) * width, values, width, label=name)
    ax.set_xticks(positions, groups, rotation=30, ha="right", fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_ylim(0, 1.15)  # room for a legend above the bars
    ax.set_yticks(np.linspace(0, 1, 6))
    ax.grid(axis="y", alpha=0.3)


def short(name: str, length: int = 18) -> str:
    """An object name cut for plot labels."""
    return name if len(name) <= length else name[: length - 1] + "."


def for_each(items: Sequence, description: str, args, function: Callable):
    """``function(item)`` for each item, with a progress bar over the items."""
    results = []
    with progress(len(items), description, args.quiet, unit="run") as bar:
        for item in items:
            results.append(function(item))
            bar.update()
    return results
