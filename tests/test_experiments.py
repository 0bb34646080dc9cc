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
import label_budget  # noqa: E402
import learning_ceiling  # noqa: E402
import learning_spread  # noqa: E402
import research_data  # noqa: E402
import results_page  # noqa: E402
import sensitivity  # noqa: E402

from jaxseg import JaxsegError, fit_model, make_params, paper_params, save_model  # noqa: E402

from .conftest import TRAIN, VALIDATION  # noqa: E402

# the frames, batches and so the compiled shapes of the other learning tests
LEARN_TRAIN, LEARN_TEST = (",".join(map(str, frames)) for frames in (TRAIN, VALIDATION))


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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


def write_json(path, record):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record))


def test_results_page_shows_missing_inputs_as_not_yet_run(tmp_path):
    page = results_page.build_page(tmp_path)
    for section in ("Paper vs learned", "black-box tuners", "sensitivity", "Label budget"):
        assert section in page
    assert page.count(results_page.NOT_RUN) == 8  # one per section, none of them failing
    block = results_page.readme_block(tmp_path)
    assert results_page.NOT_RUN in block and "docs/results.md" in block


def test_results_page_renders_every_gain_with_its_interval(tmp_path):
    difference = {"value": 0.031, "ci95": [0.004, 0.058]}
    budget = {
        "1": {"summary": {"draws": 3, "paper": 0.5, "learned": None, "difference": None}},
        "8": {"summary": {"draws": 1, "paper": 0.56, "learned": 0.591, "difference": difference}},
    }
    write_json(tmp_path / "label_budget" / "sceneA.json", {"scene": "sceneA", "budgets": budget})
    sweep = {
        "f05": 0.6,
        "parameters": {
            "sigma_hue": {"plateau": True, "largest_effect": 0.0, "range": 0.004},
            "p_uni_edge": {"plateau": False, "largest_effect": -0.12, "range": 0.2},
        },
    }
    centres = {"paper": {"tests": {"t": sweep}}, "learned": {"tests": {"t": sweep}}}
    loss = {"value": -0.02, "ci95": [-0.05, -0.001]}
    write_json(
        tmp_path / "sensitivity" / "sceneA.json",
        {"centres": centres, "learned_minus_paper": {"t": loss}},
    )
    write_json(
        tmp_path / "compare" / "ab.json",
        {"f05_a": 0.5, "f05_b": 0.52, "difference": 0.02, "ci95": [-0.01, 0.05]},
    )
    tuner_row = {"cv": 0.7, "test": 0.61, "gradient_reaches_at": 12.0, "reaches_gradient_at": None}
    write_json(
        tmp_path / "tuners" / "sceneA.json",
        {
            "paper": {"cv": 0.6, "test": 0.56},
            "gradient": {"kept_cv": 0.72, "test": 0.59},
            "budget_seconds": {"1x": 30.0, "5x": 150.0},
            "summary": {"optuna 1x": tuner_row},
        },
    )
    page = results_page.build_page(tmp_path)
    assert "| sceneA | gradient (learn) | 0.720 | 0.590 | 30 s |" in page
    assert "| sceneA | optuna 1x | 0.700 | 0.610 | gradient reaches its CV at 12 s |" in page
    assert "| sceneA | 8-14 | 0.560 | 0.591 | +0.031 (+0.004 .. +0.058) | learned better |" in page
    assert "-0.020 (-0.050 .. -0.001) | paper better" in page
    assert "+0.020 (-0.010 .. +0.050) | no clear difference" in page
    assert "matter: p_uni_edge -0.120 (F0.5 range 0.200); 1 of 2 on a plateau" in page
    assert "| 1 | 3 | 0.500 | learn refuses |" in page
    block = results_page.readme_block(tmp_path)
    assert "+0.031 (+0.004 .. +0.058)" in block and "-0.020" not in block  # sceneA once
    assert results_page.NOT_RUN in page  # tuners, transfer, figures and speed: absent here


@pytest.mark.slow
def test_mean_difference_of_one_draw_is_the_paired_bootstrap(synthetic_model, synthetic_prepared):
    from jaxseg import evaluate
    from jaxseg.scores.stats import bootstrap_difference

    test = synthetic_prepared._replace(
        frames=synthetic_prepared.frames[6:12], features=synthetic_prepared.features[6:12]
    )
    a = evaluate(synthetic_model, test).pairs
    other = research_data.with_natural(synthetic_model.params, "posterior_sigma", 1.0)
    b = evaluate(synthetic_model.with_params(other), test).pairs
    ours = research_data.mean_difference([(a, b)])
    theirs = research_data.interval_json(bootstrap_difference([(a, b)]))
    assert ours == theirs and ours["ci95"][0] <= ours["value"] <= ours["ci95"][1]
    twice = research_data.mean_difference([(a, b), (a, a)])  # the mean of b - a and of 0
    assert twice["value"] == pytest.approx(ours["value"] / 2, abs=1e-6)


def test_label_budget_draws_distinct_seeded_subsets():
    assert label_budget.draws(8, 2, 3, 0) == label_budget.draws(8, 2, 3, 0)
    assert label_budget.draws(8, 2, 3, 0) != label_budget.draws(8, 2, 3, 1)
    assert len(label_budget.draws(8, 1, 10, 0)) == 8  # every subset where there are fewer
    assert all(len(d) == 4 and len(set(d)) == 4 for d in label_budget.draws(8, 4, 5, 0))


@pytest.mark.slow
def test_sensitivity_sweeps_each_parameter_around_its_centre(tmp_path, synthetic_prepared):
    argv = ["--train", "synthetic:0-5", "--test", "synthetic:6-11", "--name", "tiny"]
    argv += ["--synthetic-frames", "12", "--synthetic-seed", "3", "--no-learned", "-q"]
    argv += ["--parameters", "posterior_sigma,p_uni_edge", "--out", str(tmp_path)]
    sensitivity.main(argv)
    record = json.loads((tmp_path / "tiny.json").read_text())
    sweeps = record["centres"]["paper"]["tests"]["synthetic:6-11"]["parameters"]
    assert list(sweeps) == ["posterior_sigma", "p_uni_edge"]
    sigma = sweeps["posterior_sigma"]
    assert sigma["values"] == [1.0, 2.0, 4.0, 8.0, 16.0]
    centre = sigma["values"].index(4.0)
    assert sigma["difference"][centre] == {"value": 0.0, "ci95": [0.0, 0.0]}
    assert all(0 <= f <= 1 for f in sigma["f05"]) and max(sigma["f05"]) > min(sigma["f05"])
    real = [research_data.excludes_zero(d["ci95"]) for d in sigma["difference"]]
    assert sigma["plateau"] == (not any(real))
    assert len(sweeps["p_uni_edge"]["values"]) == 8  # the grid and its centre, 0.4
    assert 0.4 in sweeps["p_uni_edge"]["values"]
    assert cv2.imread(str(tmp_path / "tiny.png")).shape[2] == 3


@pytest.mark.slow
def test_label_budget_with_one_frame_scores_the_paper_only(tmp_path):
    argv = ["--train", "scene:3:2", "--test", "scene:3:4", "--test-frames", "2-3"]
    argv += ["--budgets", "1", "--draws", "2", "--name", "tiny", "--out", str(tmp_path), "-q"]
    label_budget.main(argv)
    record = json.loads((tmp_path / "tiny.json").read_text())
    summary = record["budgets"]["1"]["summary"]
    assert summary["draws"] == 2 and summary["learned"] is None and "2 frames" in summary["note"]
    assert [row["frames"] for row in record["budgets"]["1"]["draws"]] == [[0], [1]]
    assert 0 <= summary["paper"] <= 1
    with pytest.raises(JaxsegError, match="include training frame"):
        label_budget.main([*argv[:4], "--test-frames", "1-2", *argv[6:], "--force"])
