"""The command line end to end: demo, and fit -> segment -> evaluate on real frames."""

import dataclasses
import json
import shutil

import cv2
import pytest

from jaxseg.cli import main

from .conftest import BIN_B, shared_path


def test_demo_writes_overlays_and_scores_well(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["-q", "demo", "-o", str(out), "--frames", "12", "--seed", "5"]) == 0
    printed = capsys.readouterr().out
    scores = json.loads((out / "evaluation.json").read_text())
    assert scores["n_pairs"] > 5 and scores["f05"] > 0.6, printed
    overlays = sorted(out.glob("*/overlay.png"))
    assert len(overlays) == 6 and cv2.imread(str(overlays[0])).shape == (240, 320, 3)
    assert (
        main(["-q", "demo", "-o", str(out), "--frames", "12", "--seed", "6"]) == 0
    )  # its own folder
    assert main(["-q", "demo", "-o", str(out), "--frames", "4"]) == 2
    assert "at least 12" in capsys.readouterr().err


def test_real_split_fit_evaluate_segment(tmp_path, capsys):
    """SPEC section 5 on apc2016-mit-binB 0-7 -> 8-14. The authors' code scores F0.5 0.530 with
    all features and 0.649 with colour and edge; this reimplementation measured 0.564 / 0.646."""
    data = str(shared_path(BIN_B))
    model = tmp_path / "model.json"
    assert main(["-q", "fit", data, "--frames", "0-7", "-o", str(model)]) == 0
    report = tmp_path / "scores.json"
    assert (
        main(["-q", "evaluate", str(model), data, "--frames", "8-14", "--json", str(report)]) == 0
    )
    scores = json.loads(report.read_text())
    assert set(scores) >= {
        "precision",
        "recall",
        "f05",
        "n_pairs",
        "seconds_per_frame",
        "feature_seconds_per_frame",
        "pairs",
    }
    assert scores["n_pairs"] == 28 and scores["f05"] > 0.55
    colour = tmp_path / "colour.json"
    assert (
        main(["-q", "fit", data, "--frames", "0-7", "--features", "color,edge", "-o", str(colour)])
        == 0
    )
    assert (
        main(
            [
                "-q",
                "evaluate",
                str(colour),
                data,
                "--frames",
                "8-14",
                "--json",
                str(report),
                "--force",
            ]
        )
        == 0
    )
    assert json.loads(report.read_text())["f05"] > 0.62
    out = tmp_path / "segments"
    assert main(["-q", "segment", str(model), data, "--frames", "8,9", "-o", str(out)]) == 0
    masks = sorted(p.name for p in (out / "frame-000008").iterdir())
    assert masks == [
        "creativity_chenille_stems.png",
        "i_am_a_bunny_book.png",
        "kleenex_tissue_box.png",
        "laugh_out_loud_joke_book.png",
        "overlay.png",
        "settings.json",
        "shelf.png",
    ]
    made = json.loads((out / "frame-000008" / "settings.json").read_text())
    assert made["frames"] == "8,9" and made["labelling"] == made["selection"] == "max_smooth"
    assert made["data"] == str(shared_path(BIN_B).resolve()) and len(made["model_sha256"]) == 64
    capsys.readouterr()


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["evaluate", "{missing}", "{data}"], "cannot read model"),
        (["fit", "{data}", "--frames", "0-99", "-o", "{tmp}/m.json"], "out of range"),
        (
            ["fit", "{data}", "--features", "colour", "-o", "{tmp}/m.json"],
            "unknown feature 'colour'",
        ),
        (["fit", "{tmp}/nowhere", "-o", "{tmp}/m.json"], "no data set folder"),
        (["fit", "{data}", "-o", "{existing}"], "exists; pass --force"),
        (["segment", "{corrupt}", "{data}", "-o", "{tmp}/out"], "not valid JSON"),
        (["demo", "-o", "{tmp}/typo/out"], "folder {tmp}/typo does not exist"),
        (["convert", "{data}", "{tmp}/typo/copy"], "folder {tmp}/typo does not exist"),
    ],
)
def test_bad_input_ends_with_one_line(tmp_path, capsys, arguments, message):
    data = tmp_path / "synthetic"
    existing = tmp_path / "precious.json"
    existing.write_text("mine")
    corrupt = tmp_path / "corrupt.json"
    corrupt.write_text("{")
    values = {
        "data": str(data),
        "tmp": str(tmp_path),
        "missing": str(tmp_path / "no.json"),
        "existing": str(existing),
        "corrupt": str(corrupt),
    }
    if "{data}" in arguments:
        values["data"] = str(shared_path(BIN_B))
    assert main(["-q", *[a.format(**values) for a in arguments]]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("jaxseg: error:") and message.format(**values) in error
    assert "\n" not in error and existing.read_text() == "mine"
    assert not (tmp_path / "typo").exists()


def test_a_foreign_output_folder_is_not_written_into(tmp_path, capsys):
    out = tmp_path / "photos"
    out.mkdir()
    (out / "holiday.png").write_text("keep")
    assert main(["-q", "demo", "-o", str(out), "--frames", "12"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["holiday.png"]


def test_writing_into_an_earlier_output_folder_says_what_stays(tmp_path, capsys):
    from jaxseg.cli import prepare_output_dir

    out = tmp_path / "segments"
    prepare_output_dir(out, force=False)
    assert capsys.readouterr().err == ""
    (out / "frame-7").mkdir()  # an earlier run's frame
    prepare_output_dir(out, force=False)
    assert "holds earlier output (1 entry)" in capsys.readouterr().err
    assert (out / "frame-7").is_dir()
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    prepare_output_dir(photos, force=True)
    assert "holds files jaxseg did not write (1 entry)" in capsys.readouterr().err
    assert (photos / "holiday.png").read_text() == "keep"


def test_a_run_that_fails_takes_away_only_the_empty_folder_it_made(tmp_path):
    from jaxseg.cli import OUTPUT_MARKER, output_folder

    def fail_in(path, write=False):
        with pytest.raises(KeyboardInterrupt), output_folder(path, force=False):
            if write:
                (path / "frame-0").mkdir()
            raise KeyboardInterrupt

    fail_in(tmp_path / "new")
    assert not (tmp_path / "new").exists()
    fail_in(tmp_path / "partial", write=True)
    assert (tmp_path / "partial" / "frame-0").is_dir()  # what a run wrote stays
    (tmp_path / "mine").mkdir()
    fail_in(tmp_path / "mine")
    assert list((tmp_path / "mine").iterdir()) == []  # the user's folder stays, as it was
    fail_in(tmp_path / "partial")
    assert (tmp_path / "partial" / OUTPUT_MARKER).is_file()  # an earlier run's output stays


def test_stop_signals_stop_at_the_next_step_and_ignored_ones_stay_ignored(monkeypatch):
    import signal

    from jaxseg import cli

    before = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a shell starts a background job
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        cli.handle_stop_signals()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is cli.stop_on_signal
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)
    monkeypatch.setattr(cli, "STOP_SIGNALS", [])
    with pytest.raises(KeyboardInterrupt):
        cli.stop_on_signal(signal.SIGTERM, None)
    with cli.progress_bar(3, "test", quiet=True) as step:  # the interrupt was swallowed: again
        with pytest.raises(KeyboardInterrupt):
            step(1)


def test_a_killed_writes_leftovers_are_named(tmp_path, capsys):
    from jaxseg.cli import check_dataset_folder

    check_dataset_folder(tmp_path / "bench", force=False)
    assert capsys.readouterr().err == ""
    (tmp_path / ".bench.partial-x1y2").mkdir()  # what a killed write leaves
    check_dataset_folder(tmp_path / "bench", force=False)
    err = capsys.readouterr().err
    assert f"note: {tmp_path / '.bench.partial-x1y2'} beside bench: left by an earlier" in err


def test_info_describes_a_model_and_a_closed_pipe_ends_it_quietly(
    tmp_path, capsys, synthetic_model
):
    import os
    import subprocess
    import sys

    from jaxseg import cli, make_params, save_model

    path = tmp_path / "model.json"
    save_model(dataclasses.replace(synthetic_model, info={"data": "synthetic"}), path)
    assert main(["info", str(path)]) == 0
    described = capsys.readouterr().out
    objects = [name for name in synthetic_model.objects if name != "shelf"]
    assert described.startswith(f"{path}: {len(objects)} objects, features color,edge,")
    assert all(f"  {name}: " in described for name in objects)
    assert "made with:\n  data: synthetic\n" in described
    assert f"{'sigma_hue':<22} {3.0:9.4f} {3.0:9.4f}" in described  # paper's values, not learned
    assert "in effect" not in described  # the paper's sigmas are within their kernels' reach
    wide = tmp_path / "wide.json"
    save_model(dataclasses.replace(synthetic_model, params=make_params(posterior_sigma=92.0)), wide)
    assert main(["info", str(wide), "--against", str(path)]) == 0
    blur = f"{'posterior_sigma':<22} {4.0:9.4f} {92.0:9.4f}  (in effect a box blur: the 31 x 31"
    assert blur in capsys.readouterr().out
    tables = tmp_path / "tables.png"
    assert main(["info", str(path), "--tables", str(tables)]) == 0
    picture = cv2.imread(str(tables))
    rows = len(synthetic_model.objects)  # the shelf's, then each object's
    assert picture.shape == (round(72 * (1.9 * rows + 1.2)), 72 * 16, 3)
    assert main(["info", str(path), "--tables", str(tables)]) == 2  # no overwrite
    assert "exists" in capsys.readouterr().err
    read, write = os.pipe()
    os.close(read)  # the reader has gone before the first line
    command = [sys.executable, "-m", "jaxseg", "info", str(path)]
    result = subprocess.run(command, stdout=write, stderr=subprocess.PIPE, text=True)
    os.close(write)
    assert (result.returncode, result.stderr) == (cli.BROKEN_PIPE, "")


def test_learn_writes_a_model_and_its_curve(tmp_path, capsys, synthetic_frames):
    from jaxseg import load_model
    from jaxseg.io import write_generic_dataset
    from jaxseg.params import describe

    data = write_generic_dataset(synthetic_frames[:6], tmp_path / "six")
    model = tmp_path / "learned.json"
    arguments = [
        "-q",
        "learn",
        str(data),
        "--frames",
        "0-3",
        "--val-frames",
        "4-5",
        "--steps",
        "3",
        "--batch-size",
        "4",
        "-o",
        str(model),
    ]
    assert main(arguments) == 0
    printed = capsys.readouterr().out
    assert (
        "sigma_hue" in printed and "posterior_sigma" in printed and "validation frames" in printed
    )
    assert "stopped after 3 steps" in printed
    info = load_model(model).info
    assert info["learned"] is True and info["stopped"] == "after 3 steps"
    assert (info["steps"], info["batch_size"], info["f05_on"]) == (3, 4, "validation frames")
    assert info["kept_step"] in (0, 3) and 0 <= info["kept_f05"] <= 1
    assert cv2.imread(str(tmp_path / "learned.curve.png")) is not None
    assert main(arguments) == 2  # the model exists now: no overwrite without --force
    assert "exists" in capsys.readouterr().err
    subset = tmp_path / "subset.json"
    restart = [*arguments[:-1], str(subset), "--init", str(model), "--steps", "1"]
    assert main([*restart, "--features", "color,edge"]) == 0
    assert load_model(subset).features == ("color", "edge")
    capsys.readouterr()
    assert main(["info", str(subset), "--against", str(model)]) == 0
    described = capsys.readouterr().out
    assert "features color,edge" in described and f"init: {model}" in described
    assert "stopped: after 1 step\n" in described and "steps: 1\n" in described
    sigmas = [describe(load_model(path).params)["posterior_sigma"] for path in (model, subset)]
    assert f"{'parameter':<22} {'learned':>9} {'model':>9}" in described  # the --against stem
    assert f"{'posterior_sigma':<22} {sigmas[0]:9.4f} {sigmas[1]:9.4f}" in described
    other = [*arguments[:-1], str(tmp_path / "other.json")]
    assert main([*other, "--freeze", "sigma_color"]) == 2  # before any frame is read
    assert "cannot freeze 'sigma_color'" in capsys.readouterr().err
    for setting, message in [
        (["--l2", "-0.5"], "l2 must be a finite number >= 0, got -0.5"),
        (["--learning-rate", "nan"], "learning_rate must be a finite number > 0, got nan"),
        (["--temperature", "0"], "temperature must be a finite number > 0, got 0.0"),
        (["--batch-size", "0"], "batch_size must be a whole number >= 1, got 0"),
        (["--steps", "0"], "steps must be a whole number >= 1, got 0"),
    ]:
        assert main([*other, *setting]) == 2  # before any frame is read
        assert message in capsys.readouterr().err
    assert not (tmp_path / "other.json").exists()
    assert main([*other, "--frames", "lab-train"]) == 2
    assert "bad frame selection 'lab-train'" in capsys.readouterr().err


def _files(folder):
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


def test_convert_never_writes_over_its_source(tmp_path, capsys, synthetic_frames):
    from jaxseg.io import write_generic_dataset

    source = write_generic_dataset(synthetic_frames[:1], tmp_path / "source")
    before = _files(tmp_path)
    for dest, where in [
        (source, "is the source data set"),
        (source / "frames", "is inside the source data set"),
        (tmp_path, "holds the source data set"),
    ]:
        assert main(["-q", "convert", str(source), str(dest), "--force"]) == 2
        error = capsys.readouterr().err
        assert (
            error.startswith(f"jaxseg: error: {dest.resolve()} {where}") and error.count("\n") == 1
        )
    assert _files(tmp_path) == before
    # a folder of other files without --force: the CLI's words, not the Python API's
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    assert main(["-q", "convert", str(source), str(photos)]) == 2
    error = capsys.readouterr().err
    assert "not empty; pass --force to replace it" in error and "overwrite" not in error
    assert main(["-q", "convert", str(source), str(tmp_path / "source")]) == 2
    error = capsys.readouterr().err
    assert "is the source data set" in error
    assert _files(photos) == ["holiday.png"]


def test_benchmark_refuses_a_folder_of_other_files_in_cli_words(tmp_path, capsys):
    photos = tmp_path / "photos"
    photos.mkdir()
    (photos / "holiday.png").write_text("keep")
    arguments = ["-q", "benchmark", "-o", str(photos), "--frames-per-split", "25,1,1"]
    assert main([*arguments, "--size", "80x60"]) == 2  # before any rendering
    error = capsys.readouterr().err
    assert "not empty; pass --force to replace it" in error and "overwrite" not in error
    assert _files(photos) == ["holiday.png"]


@pytest.mark.parametrize(
    "option, value, wanted",
    [
        ("--forest-trees", "0", ">= 1"),
        ("--forest-leaf", "0", ">= 1"),
        ("--seed", "-1", "from 0 to 4294967295"),
        ("--seed", "4294967296", "from 0 to 4294967295"),
    ],
)
def test_numbers_out_of_range_are_refused_when_parsing(tmp_path, capsys, option, value, wanted):
    out = tmp_path / "out"
    arguments = ["segment", "no-model.json", "no-data", "-o", str(out), "--posterior", "forest"]
    with pytest.raises(SystemExit) as stop:
        main([*arguments, option, value])
    assert stop.value.code == 2
    error = capsys.readouterr().err
    assert f"argument {option}: must be a whole number {wanted}, got {value}" in error
    assert not out.exists()


def test_outputs_never_go_where_the_data_is_nor_where_a_folder_or_file_is_in_the_way(
    tmp_path, capsys, monkeypatch, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:1], tmp_path / "one")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    before = _files(tmp_path)
    segment = ["-q", "segment", str(model), str(data), "--force", "-o"]
    for output, message in [
        (data / "frames", "is inside the source data set"),  # --force would replace its masks
        (tmp_path, "holds the source data set"),
    ]:
        assert main([*segment, str(output)]) == 2
        assert f"{output.resolve()} {message}" in capsys.readouterr().err
    assert main(["-q", "show", str(data), "-o", str(data), "--force"]) == 2
    assert "is the source data set" in capsys.readouterr().err
    monkeypatch.setenv("JAXSEG_DATA", str(tmp_path))
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")  # "-o one" here does not make "one" mean ./one
    assert main(["-q", "show", "one", "-o", "one"]) == 0
    assert (tmp_path / "work" / "one" / f"{synthetic_frames[0].name}.png").is_file()
    shutil.rmtree(tmp_path / "work")
    assert main(["-q", "fit", str(data), "-o", str(tmp_path), "--force"]) == 2
    assert f"{tmp_path} is a folder; give a file name" in capsys.readouterr().err
    assert (
        main(["-q", "fit", str(data), "-o", str(tmp_path / "m.json"), "--features", "color,color"])
        == 2
    )
    assert "names a feature twice" in capsys.readouterr().err
    assert main(["-q", "info", str(model), "--tables", str(tmp_path / "tables.jpg")]) == 2
    assert "give a name ending in .png" in capsys.readouterr().err
    assert _files(tmp_path) == before
    name = synthetic_frames[0].name
    out = tmp_path / "out"
    out.mkdir()
    (out / name).write_text("mine")  # where the frame's masks go
    assert main([*segment, str(out)]) == 2
    assert f"{name} is a file, where the masks of frame {name} go" in capsys.readouterr().err
    assert (out / name).read_text() == "mine"
    assert sorted(path.name for path in out.iterdir()) == [".jaxseg-output", name]  # up front


def test_features_the_model_was_not_fitted_with_are_refused(tmp_path, capsys, synthetic_model):
    import dataclasses

    from jaxseg import save_model

    model = tmp_path / "colour.json"
    save_model(dataclasses.replace(synthetic_model, features=("color", "edge")), model)
    out = tmp_path / "out"
    for verb in (["segment", "-o", str(out)], ["evaluate"]):
        arguments = [verb[0], str(model), str(tmp_path / "nowhere"), *verb[1:]]
        assert main(["-q", *arguments, "--features", "color,height3d"]) == 2  # before reading
        error = capsys.readouterr().err
        assert error == (
            "jaxseg: error: the model was not fitted with feature height3d; its features are "
            "color,edge\n"
        )
    assert not out.exists()


def test_learn_reports_each_validation_above_its_progress_bar(capsys):
    import argparse

    from jaxseg import cli
    from jaxseg.learn import Step

    cli.validation_reporter(argparse.Namespace(val_frames=None))(Step(10, 0.5, 0.6104), True)
    cli.validation_reporter(argparse.Namespace(val_frames="6-7"))(Step(20, 0.5, 0.59), False)
    assert capsys.readouterr().err.splitlines() == [
        "step 10: F0.5 0.610 on training frames, cross-validated (best so far)",
        "step 20: F0.5 0.590 on validation frames",
    ]


def test_ctrl_c_during_learning_saves_the_best_parameters_so_far(
    tmp_path, monkeypatch, capsys, synthetic_frames
):
    from contextlib import contextmanager

    from jaxseg import cli, load_model
    from jaxseg.io import write_generic_dataset

    @contextmanager
    def interrupting_bar(total, description, quiet, unit="frame"):
        done = []

        def step(count):
            done.append(count)
            if unit == "step" and len(done) == 3:  # Ctrl-C at the 3rd of 10 steps
                raise KeyboardInterrupt

        yield step

    monkeypatch.setattr(cli, "progress_bar", interrupting_bar)
    data = write_generic_dataset(synthetic_frames[:6], tmp_path / "six")
    model = tmp_path / "learned.json"
    frames = ["--frames", "0-3", "--val-frames", "4-5", "--batch-size", "4"]
    learn = ["learn", str(data), *frames, "--steps", "10", "-o", str(model)]
    assert main(["-q", *learn]) == cli.INTERRUPTED
    printed = capsys.readouterr()
    assert "stopped at step 3: interrupted (Ctrl-C), the best parameters so far kept" in printed.out
    assert "jaxseg: interrupted" in printed.err
    assert "interrupted (Ctrl-C)" in load_model(model).info["stopped"]
    assert cv2.imread(str(tmp_path / "learned.curve.png")) is not None


def test_learn_refuses_frames_that_cannot_validate(tmp_path, capsys, synthetic_frames):
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:3], tmp_path / "three")
    model = tmp_path / "learned.json"
    for frames, message in [
        (["--frames", "0"], "cross-validation needs at least 2 training frames, got 1"),
        (
            ["--frames", "0-1", "--val-frames", "1-2"],
            f"the validation frames include 1 training frame ({synthetic_frames[1].name}): "
            "validation on training frames makes early stopping meaningless",
        ),
        (["--val-frames", "2"], "the validation frames include 1 training frame"),  # all frames
    ]:
        assert main(["-q", "learn", str(data), *frames, "--steps", "1", "-o", str(model)]) == 2
        error = capsys.readouterr().err
        assert error.startswith("jaxseg: error:") and message in error and error.count("\n") == 1
    assert not model.exists() and not model.with_suffix(".curve.png").exists()


def test_quiet_goes_before_or_after_the_verb():
    from jaxseg.cli import build_parser

    parser = build_parser()
    assert parser.parse_args(["-q", "demo"]).quiet and parser.parse_args(["demo", "-q"]).quiet
    assert not parser.parse_args(["demo"]).quiet


def test_version_is_the_installed_one_and_fitted_models_record_it(capsys, synthetic_prepared):
    from importlib.metadata import version

    import jaxseg

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out == f"jaxseg {version('jaxseg')}\n"  # pyproject reads jaxseg's
    frames, features = synthetic_prepared.frames[:2], synthetic_prepared.features[:2]
    model = jaxseg.fit_model(frames, features, info={"data": "two"})
    assert model.info == {"jaxseg": jaxseg.__version__, "data": "two"}


@pytest.mark.parametrize("status, hard_exit", [(130, True), (2, False), (0, False)])
def test_the_command_ends_at_once_after_an_interrupt(monkeypatch, status, hard_exit):
    from jaxseg import cli

    ended = []
    monkeypatch.setattr(cli, "main", lambda: status)
    monkeypatch.setattr(cli.os, "_exit", ended.append)
    with pytest.raises(SystemExit) as exit_:
        cli.run()
    assert exit_.value.code == status and ended == ([status] if hard_exit else [])


def test_frames_without_depth_or_colour_are_named_in_one_warning(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    import dataclasses

    import numpy as np

    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    first, second, third = synthetic_frames[:3]
    blind = dataclasses.replace(first, depth=np.full(first.shape, np.nan, np.float32))
    grey = second.color.mean(axis=2, keepdims=True).astype(np.uint8).repeat(3, axis=2)
    both = dataclasses.replace(blind, name="both", color=grey)
    data = write_generic_dataset([blind, both, third], tmp_path / "data")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    assert main(["-q", "evaluate", str(model), str(data)]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert warnings == [
        f"jaxseg: warning: 2 of 3 frames ({first.name}, both) have no valid depth (no pixel "
        "has a depth value): the 3D features are missing there",
        "jaxseg: warning: 1 of 3 frames (both) has a grey colour image (R = G = B everywhere): "
        "hue is undefined, colour sees only white, gray and black",
    ]


def test_a_run_stopped_by_a_later_chunk_keeps_the_earlier_chunks_and_the_warnings(
    tmp_path, monkeypatch, capsys, synthetic_frames, synthetic_model
):
    import dataclasses
    import json

    import numpy as np

    from jaxseg import cli, save_model
    from jaxseg.io import write_generic_dataset

    first, second = synthetic_frames[:2]
    blind = dataclasses.replace(first, depth=np.full(first.shape, np.nan, np.float32))
    data = write_generic_dataset([blind, second], tmp_path / "data")
    frame_folder = data / "frames" / second.name
    colour = frame_folder / json.loads((frame_folder / "frame.json").read_text())["color"]
    colour.write_bytes(b"not a PNG")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    monkeypatch.setattr(cli, "SEGMENT_CHUNK", 1)
    output = tmp_path / "masks"
    assert main(["-q", "segment", str(model), str(data), "-o", str(output)]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert any("no valid depth" in line and blind.name in line for line in errors), errors
    assert any(f"cannot decode image {colour}" in line for line in errors), errors
    assert (output / blind.name / "overlay.png").is_file()
    assert not (output / second.name).exists()


def test_frames_with_unknown_objects_are_refused_before_any_is_segmented(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    import dataclasses

    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    frames = list(synthetic_frames[:3])
    known = frames[1].candidates[0]
    frames[1] = dataclasses.replace(
        frames[1], name="odd", candidates=(known, "rubber_chicken"), masks=None
    )
    frames[2] = dataclasses.replace(frames[2], name="odder", candidates=("zebra",), masks=None)
    data = write_generic_dataset(frames, tmp_path / "data")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    output = tmp_path / "masks"
    segment = ["segment", str(model), str(data), "-o", str(output)]
    for command in (segment, ["evaluate", str(model), str(data)]):
        assert main(["-q", *command]) == 2
        error = capsys.readouterr().err
        assert (
            "2 of 3 frames name objects not in the model: rubber_chicken (in 1: 'odd'); "
            "zebra (in 1: 'odder'). It knows: " in error
        ), error
    assert not output.exists()  # nothing segmented, not even the good first frame
    assert main(["-q", *segment, "--force", "--frames", "0"]) == 0


def test_segment_and_evaluate_in_chunks_give_what_a_whole_run_gives(
    tmp_path, monkeypatch, synthetic_frames, synthetic_model
):
    from jaxseg import cli, save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:5], tmp_path / "five")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    outputs = {}
    for chunk in (2, 32):  # 2, 2 and 1 frames; then all five at once
        monkeypatch.setattr(cli, "SEGMENT_CHUNK", chunk)
        outputs[chunk] = tmp_path / f"chunks-of-{chunk}"
        arguments = [str(model), str(data), "-o", str(outputs[chunk]), "--extra-candidates", "1"]
        assert main(["-q", "segment", *arguments]) == 0
        scores = tmp_path / f"scores-{chunk}.json"
        assert main(["-q", "evaluate", *arguments[:2], *arguments[4:], "--json", str(scores)]) == 0
    written = _files(outputs[2])
    assert written == _files(outputs[32]) and len(written) > 5 * 3
    for name in written:
        if name.endswith(".png"):
            assert (outputs[2] / name).read_bytes() == (outputs[32] / name).read_bytes(), name
    chunked, whole = (json.loads((tmp_path / f"scores-{c}.json").read_text()) for c in (2, 32))
    assert chunked["pairs"] == whole["pairs"] and len(whole["pairs"]) >= 5
    assert chunked["f05"] == whole["f05"] and chunked["objects"] == whole["objects"]


def test_a_stopped_segment_run_resumes_where_it_stopped(
    tmp_path, monkeypatch, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import __version__, cli, save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:5], tmp_path / "five")
    names = [frame.name for frame in synthetic_frames[:5]]
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    monkeypatch.setattr(cli, "SEGMENT_CHUNK", 2)
    options = ["--extra-candidates", "1"]  # drawn per place in the selection: kept on resume
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    assert main(["-q", "segment", str(model), str(data), "-o", str(whole), *options]) == 0

    write_png = cli.write_png

    def stop_at_the_fourth_overlay(path, image):
        if path.name == "overlay.png" and path.parent.name == names[3]:
            raise KeyboardInterrupt
        write_png(path, image)

    monkeypatch.setattr(cli, "write_png", stop_at_the_fourth_overlay)
    arguments = ["-q", "segment", str(model), str(data), "-o", str(resumed), *options]
    assert main(arguments) == cli.INTERRUPTED
    assert f"note: 3 frames of this run are in {resumed}; the same command with --resume" in (
        capsys.readouterr().err
    )
    monkeypatch.setattr(cli, "write_png", write_png)
    assert not (resumed / names[3] / cli.FRAME_SETTINGS).exists()  # masks, no overlay
    assert not (resumed / names[4]).exists()
    other = resumed / names[2] / cli.FRAME_SETTINGS  # as if another jaxseg had made frame 2
    recorded = other.read_text()
    assert f'"jaxseg": "{__version__}"' in recorded
    other.write_text(recorded.replace(f'"jaxseg": "{__version__}"', '"jaxseg": "0.0.1"'))
    kept = {name: (resumed / name / "overlay.png").stat().st_mtime_ns for name in names[:2]}
    capsys.readouterr()

    assert main([*arguments, "--resume"]) == 0
    printed = capsys.readouterr()
    assert (
        f"resuming: 2 of 5 frames are in {resumed} already; 1 made with other settings or "
        "missing files are segmented again" in printed.err
    ), printed.err
    assert "segmented 3 frames" in printed.out
    assert {name: (resumed / name / "overlay.png").stat().st_mtime_ns for name in kept} == kept
    assert _files(resumed) == _files(whole)
    for name in _files(whole):
        if name.endswith((".png", ".json")):
            assert (resumed / name).read_bytes() == (whole / name).read_bytes(), name


def test_a_frame_segmented_again_holds_only_its_own_files(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:2], tmp_path / "two")
    first, second = (tmp_path / "out" / frame.name for frame in synthetic_frames[:2])
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    run = ["-q", "segment", str(model), str(data), "-o", str(tmp_path / "out")]
    assert main([*run, "--extra-candidates", "2"]) == 0
    with_extras = {path.name for path in first.iterdir()}
    assert main([*run, "--resume"]) == 0  # other settings: both frames again, without extras
    fresh = tmp_path / "fresh"
    assert main(["-q", "segment", str(model), str(data), "-o", str(fresh)]) == 0
    assert (
        {path.name for path in first.iterdir()}
        == {path.name for path in (fresh / first.name).iterdir()}
        < with_extras
    )  # the extras' masks are gone
    forged = {"files": ["notes.png", "overlay.png"]}  # a record jaxseg did not write
    (second / "notes.png").write_text("keep")
    (second / "settings.json").write_text(json.dumps(forged))
    assert main([*run, "--resume", "--force"]) == 0  # no data named: --force to replace
    assert (second / "notes.png").read_text() == "keep"  # not a file of jaxseg's record
    (first / "overlay.png").unlink()  # a listed file deleted
    (second / "settings.json").write_text("[1]")  # a record that is not one
    capsys.readouterr()
    assert main([*run, "--resume"]) == 0
    assert "resuming: 0 of 2 frames" in capsys.readouterr().err
    assert (first / "overlay.png").is_file()
    copy = write_generic_dataset(synthetic_frames[:2], tmp_path / "copy")  # the same frame names
    run[3] = str(copy)
    assert main(run) == 2
    assert f"{first} holds frame {first.name} of another data set ({data.resolve()})" in (
        capsys.readouterr().err
    )
    assert main([*run, "--force"]) == 0


def test_evaluate_names_the_unlabelled_frames_it_does_not_score(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    blind = dataclasses.replace(synthetic_frames[1], masks=None)
    data = write_generic_dataset([synthetic_frames[0], blind], tmp_path / "two")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    assert main(["-q", "evaluate", str(model), str(data)]) == 0
    error = capsys.readouterr().err
    assert f"note: 1 selected frame without labels not scored ({blind.name})" in error


def test_a_wider_selection_resumes_the_frames_of_a_narrower_one(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:3], tmp_path / "three")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    arguments = ["segment", str(model), str(data), "-o", str(tmp_path / "out"), "--frames"]
    assert main(["-q", *arguments, "0-1"]) == 0
    capsys.readouterr()
    assert main(["-q", *arguments, "0-2", "--resume"]) == 0
    printed = capsys.readouterr()
    assert "resuming: 2 of 3 frames are in" in printed.err and "other settings" not in printed.err
    assert "segmented 1 frame " in printed.out
    assert main(["-q", *arguments, "2", "--resume", "--extra-candidates", "1"]) == 0
    assert "0 of 1 frames are in" in capsys.readouterr().err  # extras: other settings


def test_resume_does_not_open_a_folder_jaxseg_did_not_write(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:1], tmp_path / "one")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    out = tmp_path / "photos"
    out.mkdir()
    (out / "holiday.png").write_text("keep")
    assert main(["-q", "segment", str(model), str(data), "-o", str(out), "--resume"]) == 2
    assert "not empty" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == ["holiday.png"]
