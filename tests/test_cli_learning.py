"""``jaxseg learn`` end to end (jaxseg.cli.learning): a model and its curve, the settings and
frames refused before any reading, a line per validation."""

import cv2
import pytest

from jaxseg.cli import main

from .conftest import TRAIN, VALIDATION


@pytest.mark.slow
def test_learn_writes_a_model_and_its_curve(tmp_path, capsys, synthetic_frames):
    from jaxseg import load_model
    from jaxseg.core.params import describe
    from jaxseg.io import write_generic_dataset

    frames = [synthetic_frames[index] for index in (*TRAIN, *VALIDATION)]
    data = write_generic_dataset(frames, tmp_path / "four")
    model = tmp_path / "learned.json"
    arguments = ["-q", "learn", str(data), "--frames", "0-1", "--val-frames", "2-3"]
    arguments += ["--steps", "2", "--batch-size", "2", "-o", str(model)]
    assert main(arguments) == 0
    printed = capsys.readouterr().out
    assert (
        "sigma_hue" in printed and "posterior_sigma" in printed and "validation frames" in printed
    )
    assert "stopped after 2 steps" in printed
    info = load_model(model).info
    assert info["learned"] is True and info["stopped"] == "after 2 steps"
    assert (info["steps"], info["batch_size"], info["f05_on"]) == (2, 2, "validation frames")
    assert info["kept_step"] in (0, 2) and 0 <= info["kept_f05"] <= 1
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
    ]:
        assert main([*other, *setting]) == 2  # before any frame is read
        assert message in capsys.readouterr().err
    for setting, message in [  # counts: refused by the parser, with their bounds
        (["--batch-size", "0"], "--batch-size: must be a whole number from 1 to 1024, got 0"),
        (["--steps", "0"], "--steps: must be a whole number from 1 to 100000, got 0"),
    ]:
        with pytest.raises(SystemExit) as stop:
            main([*other, *setting])
        assert stop.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "other.json").exists()
    assert main([*other, "--frames", "lab-train"]) == 2
    assert "bad frame selection 'lab-train'" in capsys.readouterr().err


def test_learn_reports_each_validation_above_its_progress_bar(capsys):
    from jaxseg.cli.learning import validation_reporter
    from jaxseg.learn import Step

    validation_reporter("training frames, cross-validated")(Step(10, 0.5, 0.6104), True)
    validation_reporter("validation frames")(Step(20, 0.5, 0.59), False)
    assert capsys.readouterr().err.splitlines() == [
        "step 10: F0.5 0.610 on training frames, cross-validated (best so far)",
        "step 20: F0.5 0.590 on validation frames",
    ]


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


@pytest.mark.slow
def test_default_learn_says_what_cross_validation_chose_with_its_interval(
    tmp_path, capsys, synthetic_frames
):
    from jaxseg import load_model, paper_params
    from jaxseg.core.params import describe
    from jaxseg.io import write_generic_dataset

    frames = [synthetic_frames[index] for index in (*TRAIN, *VALIDATION)]
    data = write_generic_dataset(frames, tmp_path / "four")
    model = tmp_path / "learned.json"
    arguments = ["-q", "learn", str(data), "--steps", "2", "--batch-size", "2", "-o", str(model)]
    assert main(arguments) == 0
    printed = capsys.readouterr().out.splitlines()
    info = load_model(model).info
    assert info["selection"] == "cross-validation, 2 folds of the training frames"
    assert set(info["cv_candidates"]) == {"2 steps", "scene shelf prior"}
    low, high = info["cv_ci95"]
    assert low <= info["cv_gain"] <= high and info["select"] == "cv"
    summary = next(line for line in printed if line.startswith("cross-validation, 2 folds"))
    assert f"CV gain {info['cv_gain']:+.3f} F0.5" in summary and "95 % interval" in summary
    if info["kept_start"]:
        assert "start kept" in summary and info["kept_step"] == 0
        assert describe(load_model(model).params) == describe(paper_params())
    else:
        assert f"chose {info['chosen']}" in summary and low > 0
