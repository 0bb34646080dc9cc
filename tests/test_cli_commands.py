"""The commands end to end (jaxseg.cli.commands): demo; fit -> segment -> evaluate on real frames;
bad input in one line; info; warnings and notes; a stopped segment run resumed."""

import dataclasses
import json

import cv2
import pytest

from jaxseg import console
from jaxseg.cli import main
from jaxseg.runs import FRAME_SETTINGS, plan, records

from .conftest import BIN_B, FEW_CANDIDATES, shared_path


def _files(folder):
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


@pytest.mark.slow
def test_demo_writes_overlays_and_scores_well(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["-q", "demo", "-o", str(out), "--frames", "12", "--seed", "5"]) == 0
    printed = capsys.readouterr().out
    scores = json.loads((out / "evaluation.json").read_text())
    assert scores["n_pairs"] > 5 and scores["f05"] > 0.6, printed
    overlays = sorted(out.glob("*/overlay.png"))
    height, width, _ = cv2.imread(str(overlays[0])).shape
    assert len(overlays) == 6 and height >= 240 and width > 320  # the frame and its legend
    again = ["-q", "demo", "-o", str(out), "--frames", "12", "--seed", "6"]
    assert main(again) == 2  # its own earlier output: --force to write over it
    assert f"{out} holds the output of jaxseg demo; pass --force" in capsys.readouterr().err
    assert main([*again, "--force"]) == 0
    assert main(["-q", "demo", "-o", str(out), "--frames", "4"]) == 2
    assert "at least 12" in capsys.readouterr().err


@pytest.mark.real_data
@pytest.mark.slow
def test_real_split_fit_evaluate_segment(tmp_path, capsys):
    """The evaluation split apc2016-mit-binB 0-7 -> 8-14. The authors' code scores F0.5 0.530 with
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
        "_labels.png",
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


def _real(*values):
    """A case that reads apc2016-mit-binB ("{data}")."""
    return pytest.param(*values, marks=pytest.mark.real_data)


@pytest.mark.parametrize(
    "arguments, message",
    [
        _real(["evaluate", "{missing}", "{data}"], "cannot read model"),
        _real(["fit", "{data}", "--frames", "0-99", "-o", "{tmp}/m.json"], "out of range"),
        _real(
            ["fit", "{data}", "--features", "colour", "-o", "{tmp}/m.json"],
            "unknown feature 'colour'",
        ),
        (["fit", "{tmp}/nowhere", "-o", "{tmp}/m.json"], "no data set folder"),
        _real(["fit", "{data}", "-o", "{existing}"], "exists; pass --force"),
        _real(["segment", "{corrupt}", "{data}", "-o", "{tmp}/out"], "not valid JSON"),
        (["demo", "-o", "{tmp}/typo/out"], "folder {tmp}/typo does not exist"),
        _real(["convert", "{data}", "{tmp}/typo/copy"], "folder {tmp}/typo does not exist"),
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


@pytest.mark.slow
def test_info_describes_a_model_and_a_closed_pipe_ends_it_quietly(
    tmp_path, capsys, synthetic_model
):
    import os
    import subprocess
    import sys

    from jaxseg import make_params, save_model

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
    assert (result.returncode, result.stderr) == (console.BROKEN_PIPE, "")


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


@pytest.mark.slow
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


@pytest.mark.slow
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


def test_evaluate_refuses_unlabelled_frames_before_segmenting(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    blind = dataclasses.replace(synthetic_frames[1], masks=None)
    data = write_generic_dataset([synthetic_frames[0], blind], tmp_path / "two")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    assert main(["-q", "evaluate", str(model), str(data)]) == 2
    error = capsys.readouterr().err
    assert f"1 frame of the 2 to score has no labels: {blind.name}; select labelled" in error


@pytest.mark.slow
def test_a_run_stopped_by_a_later_chunk_keeps_the_earlier_chunks_and_the_warnings(
    tmp_path, monkeypatch, capsys, synthetic_frames, synthetic_model
):
    import dataclasses
    import json

    import numpy as np

    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    first, second = synthetic_frames[:2]
    blind = dataclasses.replace(first, depth=np.full(first.shape, np.nan, np.float32))
    data = write_generic_dataset([blind, second], tmp_path / "data")
    frame_folder = data / "frames" / second.name
    colour = frame_folder / json.loads((frame_folder / "frame.json").read_text())["color"]
    colour.write_bytes(b"not a PNG")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    monkeypatch.setattr(plan, "SEGMENT_CHUNK", 1)
    output = tmp_path / "masks"
    assert main(["-q", "segment", str(model), str(data), "-o", str(output)]) == 2
    errors = capsys.readouterr().err.splitlines()
    assert any("no valid depth" in line and blind.name in line for line in errors), errors
    assert any(f"cannot decode image {colour}" in line for line in errors), errors
    assert (output / blind.name / "overlay.png").is_file()
    assert not (output / second.name).exists()


@pytest.mark.slow
def test_a_stopped_segment_run_resumes_where_it_stopped(
    tmp_path, monkeypatch, capsys, synthetic_frames, synthetic_model
):
    from jaxseg import __version__, save_model
    from jaxseg.io import write_generic_dataset

    frames = [synthetic_frames[index] for index in FEW_CANDIDATES]
    data = write_generic_dataset(frames, tmp_path / "five")
    names = [frame.name for frame in frames]
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    monkeypatch.setattr(plan, "SEGMENT_CHUNK", 2)
    options = ["--extra-candidates", "1"]  # drawn per place in the selection: kept on resume
    whole, resumed = tmp_path / "whole", tmp_path / "resumed"
    assert main(["-q", "segment", str(model), str(data), "-o", str(whole), *options]) == 0

    png_bytes, overlays = records.png_bytes, []

    def stop_at_the_fourth_overlay(image, name, **options):
        overlays.extend([name] if name == "overlay.png" else [])
        if len(overlays) == 4:  # frame names[3]'s: frames are made in order
            raise KeyboardInterrupt
        return png_bytes(image, name, **options)

    monkeypatch.setattr(records, "png_bytes", stop_at_the_fourth_overlay)
    arguments = ["-q", "segment", str(model), str(data), "-o", str(resumed), *options]
    assert main(arguments) == console.INTERRUPTED
    assert f"note: 3 frames of this run are in {resumed}; the same command with --resume" in (
        capsys.readouterr().err
    )
    monkeypatch.setattr(records, "png_bytes", png_bytes)
    assert not (resumed / names[3] / FRAME_SETTINGS).exists()  # its files not all made
    assert not (resumed / names[4]).exists()
    other = resumed / names[2] / FRAME_SETTINGS  # as if another jaxseg had made frame 2
    recorded = other.read_text()
    assert f'"jaxseg": "{__version__}"' in recorded
    other.write_text(recorded.replace(f'"jaxseg": "{__version__}"', '"jaxseg": "0.0.1"'))
    kept = {name: (resumed / name / "overlay.png").stat().st_mtime_ns for name in names[:2]}
    capsys.readouterr()

    assert main([*arguments, "--resume"]) == 2  # frame 2 of another version: refused
    assert "different jaxseg version): pick another -o, or add --force" in capsys.readouterr().err
    assert main([*arguments, "--resume", "--force"]) == 0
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


@pytest.mark.slow
def test_evaluate_opens_its_data_set_once(
    tmp_path, monkeypatch, capsys, synthetic_frames, synthetic_model
):
    """The checks before segmenting (unknown objects, labels, training frames) and the run
    share one opened data set: a scene's shelf stage runs once."""
    from jaxseg import runs, save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:4], tmp_path / "data")
    save_model(synthetic_model, tmp_path / "m.json")
    opened, open_data = [], runs.open_data

    def counted(*args, **kwargs):
        opened.append(args[0])
        return open_data(*args, **kwargs)

    monkeypatch.setattr(runs, "open_data", counted)
    arguments = ["-q", "evaluate", str(tmp_path / "m.json"), str(data), "--frames", "2-3"]
    assert main(arguments) == 0
    assert "ALL (F0.5" in capsys.readouterr().out and len(opened) == 1
