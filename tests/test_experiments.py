"""The figure scripts' shared harness, end to end on a few synthetic frames: a figure writes its
PNG, Markdown table and JSON of the numbers."""

import json
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

import ablate_learned  # noqa: E402
import compare_models  # noqa: E402
import fig4_objects  # noqa: E402
import learning_ceiling  # noqa: E402
import learning_spread  # noqa: E402

from jaxseg import JaxsegError, fit_model, make_params, paper_params, save_model  # noqa: E402

from .conftest import TRAIN, VALIDATION  # noqa: E402

# the frames, batches and so the compiled shapes of the other learning tests
LEARN_TRAIN, LEARN_TEST = (",".join(map(str, frames)) for frames in (TRAIN, VALIDATION))


def test_a_figure_script_writes_png_table_and_json(tmp_path, synthetic_prepared):
    # the frames of the session fixture synthetic_frames: their canvases are compiled already
    argv = ["--train", "synthetic:0-5", "--test", "synthetic:6-11"]
    argv += ["--synthetic-frames", "12", "--synthetic-seed", "3"]
    fig4_objects.main([*argv, "--out", str(tmp_path), "-q"])
    numbers = json.loads((tmp_path / "fig4.json").read_text())
    result = numbers["results"]["synthetic:6-11"]
    pairs = sum(row["n_pairs"] for row in result["objects"].values())
    assert pairs == result["all"]["pairs"] > 0 and 0 <= result["all"]["f05"] <= 1
    assert sum(row["n_pairs"] for row in result["object_count"].values()) == pairs
    assert "| **all** |" in (tmp_path / "fig4.md").read_text()
    assert cv2.imread(str(tmp_path / "fig4.png")).shape[2] == 3
    before = (tmp_path / "fig4.json").read_bytes()
    with pytest.raises(JaxsegError, match="fig4.png exists; pass --force to replace it"):
        fig4_objects.main([*argv, "--out", str(tmp_path), "-q"])  # refused before any work
    assert (tmp_path / "fig4.json").read_bytes() == before
    with pytest.raises(JaxsegError, match="two models are named 'hand-tuned'"):
        compare_models.main([*argv, "--out", str(tmp_path), "--model", "hand-tuned=m.json"])


def test_ablation_resets_one_group_at_a_time():
    learned = make_params(
        table_sigma={"hue": 0.5, "height3d": 1.0},
        posterior_sigma=9.0,
        p_uni={"color": 0.05},
        trust={"edge": 2.0},
    )
    paper = paper_params()
    variants = ablate_learned.variants(learned)
    assert list(variants)[0] == "learned" and list(variants)[-1] == "paper (all)"
    reset = variants["paper posterior sigma"]
    assert float(reset.log_posterior_sigma) == float(paper.log_posterior_sigma)
    np.testing.assert_array_equal(reset.logit_p_uni, learned.logit_p_uni)
    np.testing.assert_array_equal(reset.log_trust, learned.log_trust)
    np.testing.assert_array_equal(variants["paper p_uni"].logit_p_uni, paper.logit_p_uni)
    colour = variants["paper colour sigmas"].log_table_sigma
    np.testing.assert_array_equal(colour[:2], paper.log_table_sigma[:2])
    np.testing.assert_array_equal(colour[2:], learned.log_table_sigma[2:])
    assert float(colour[3]) != float(paper.log_table_sigma[3])  # height3d stays learned


def test_learning_ceiling_records_both_curves_from_the_same_start(tmp_path, synthetic_prepared):
    argv = ["--train", f"synthetic:{LEARN_TRAIN}", "--test", f"synthetic:{LEARN_TEST}"]
    argv += ["--synthetic-frames", "12", "--synthetic-seed", "3"]
    argv += ["--learning-rate", "0.1", "--steps", "2", "--every", "1"]
    learning_ceiling.main([*argv, "--out", str(tmp_path), "-q"])
    runs = json.loads((tmp_path / "learning_ceiling.json").read_text())["runs"]["0.1"]
    on_train, on_test = runs["soft loss on train"], runs["soft loss on test"]
    assert [point[0] for point in on_train["curve"]] == [0, 1, 2]
    assert [point[0] for point in on_test["curve"]] == [0, 1, 2]
    assert on_train["curve"][0][2] == on_test["curve"][0][2]  # both start at the paper's values
    for run in (on_train, on_test):
        assert 0 <= run["final_f05"] <= run["best_f05"] <= 1
        assert 0 < run["final_soft_f05"] <= 1


def test_learning_spread_restarts_from_the_start_and_from_nudged_starts(
    tmp_path, synthetic_prepared
):
    argv = ["--train", f"synthetic:{LEARN_TRAIN}", "--test", f"synthetic:{LEARN_TEST}"]
    argv += ["--synthetic-frames", "12", "--synthetic-seed", "3"]
    argv += ["--learning-rate", "0.1", "--steps", "2", "--restarts", "1", "--nudge", "0.5"]
    learning_spread.main([*argv, "--out", str(tmp_path), "-q"])
    runs = json.loads((tmp_path / "learning_spread.json").read_text())["runs"]["0.1"]
    assert [run["seed"] for run in runs] == [0, 1]
    for run in runs:
        assert 0 <= run["kept_step"] <= 2 and 0 <= run["cv_f05"] <= 1 and 0 <= run["f05"] <= 1
    params = paper_params()
    assert learning_spread.nudged(params, 0.5, 0) is params
    moved = learning_spread.nudged(params, 1e-4, 1)
    difference = np.abs(np.asarray(moved.log_trust) - np.asarray(params.log_trust))
    assert 0 < difference.max() < 1e-3


def test_parameters_of_another_model_are_fitted_on_the_training_frames(
    tmp_path, synthetic_prepared
):
    frames, features = synthetic_prepared.frames[6:12], synthetic_prepared.features[6:12]
    paper, moved = tmp_path / "paper.json", tmp_path / "moved.json"
    save_model(fit_model(frames, features), paper)  # fitted on the test frames themselves
    save_model(fit_model(frames, features, params=make_params(shelf_prior=9.0)), moved)
    argv = ["--train", "synthetic:0-5", "--test", "synthetic:6-11"]
    argv += ["--synthetic-frames", "12", "--synthetic-seed", "3"]
    argv += ["--model", f"as saved={paper}", "--params-of", f"paper's={paper}"]
    argv += ["--params-of", f"moved={moved}", "--figure", "transfer"]
    compare_models.main([*argv, "--out", str(tmp_path), "-q"])
    numbers = json.loads((tmp_path / "transfer.json").read_text())
    scores = {name: row["f05"] for name, row in numbers["results"]["synthetic:6-11"].items()}
    assert scores["paper's"] == scores["hand-tuned"] != scores["as saved"]  # tables of 0-5
    assert numbers["params"]["moved"]["shelf_prior"] == 9.0
    assert numbers["params"]["paper's"] == numbers["params"]["hand-tuned"]
    assert compare_models.named_file("a=b=c") == ("a", "b=c")
    with pytest.raises(JaxsegError, match="expected NAME=FILE, got 'moved.json'"):
        compare_models.named_file("moved.json")
