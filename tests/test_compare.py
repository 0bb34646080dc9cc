"""Two models on the same frames: ``jaxseg.compare_models`` and ``jaxseg compare``."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import jaxseg
from jaxseg.cli import main
from jaxseg.errors import JaxsegError
from jaxseg.runs import check_comparable, compare_pairs, score_results
from jaxseg.scores.stats import bootstrap_difference, bootstrap_f05
from tests.conftest import BIN_B, shared_path

TEST = slice(6, 12)  # of the session's synthetic frames (the model is fitted on 0-5)


pytestmark = pytest.mark.slow  # every test here segments (compiles) or needs a fixture that does


@pytest.fixture(scope="module")
def other_model(synthetic_model):
    """The synthetic model with another shelf prior (same tables, shapes and objects)."""
    return dataclasses.replace(synthetic_model, params=jaxseg.make_params(shelf_prior=0.5))


@pytest.fixture(scope="module")
def test_prepared(synthetic_prepared):
    frames, features = synthetic_prepared.frames[TEST], synthetic_prepared.features[TEST]
    return synthetic_prepared._replace(frames=frames, features=features)


@pytest.fixture(scope="module")
def comparison(synthetic_model, other_model, test_prepared):
    return jaxseg.compare_models(synthetic_model, other_model, [test_prepared])


def renamed(model, old: str, new: str):
    objects = tuple(new if name == old else name for name in model.objects)
    sizes = {(new if name == old else name): value for name, value in model.sizes.items()}
    return dataclasses.replace(model, objects=objects, sizes=sizes)


@pytest.mark.slow
def test_each_side_equals_its_own_evaluation(
    synthetic_model, other_model, test_prepared, comparison
):
    for model, side in ((synthetic_model, comparison.total.a), (other_model, comparison.total.b)):
        evaluation = jaxseg.evaluate(model, test_prepared)
        assert side.summary == evaluation.summary
        assert side.f05 == evaluation.f05_interval()
    total = comparison.total
    assert total.difference.value == pytest.approx(total.b.summary.f05 - total.a.summary.f05)
    assert total.difference.low <= total.difference.value <= total.difference.high
    assert total.n_frames == 6


def test_the_per_object_rows_are_each_objects_own_pairs(synthetic_model, test_prepared, comparison):
    evaluation = jaxseg.evaluate(synthetic_model, test_prepared)
    assert set(comparison.objects) == set(evaluation.per_object)
    for name, row in comparison.objects.items():
        assert row.a.summary == evaluation.per_object[name]
        only = [pair for pair in evaluation.pairs if pair.target == name]
        assert row.n_frames == len({pair.frame for pair in only})


@pytest.mark.slow
def test_a_model_against_itself_differs_by_zero_everywhere(synthetic_model, test_prepared):
    comparison = jaxseg.compare_models(synthetic_model, synthetic_model, [test_prepared])
    rows = [comparison.total, *comparison.objects.values()]
    for row in rows:
        if row.n_frames >= 2:
            assert row.difference == (0.0, 0.0, 0.0)
        else:
            assert row.difference == (0.0, None, None)
    assert comparison.to_json()["ci95"] == [0.0, 0.0]


def test_models_over_other_objects_or_features_are_refused(synthetic_model):
    fewer = dataclasses.replace(synthetic_model, features=("color", "edge"))
    with pytest.raises(JaxsegError, match=r"^a.json and b.json differ in features \(only a.json"):
        check_comparable(synthetic_model, fewer, ("a.json", "b.json"))
    other = renamed(synthetic_model, synthetic_model.objects[1], "rubber_chicken")
    with pytest.raises(JaxsegError, match="differ in objects .*only model B has rubber_chicken"):
        jaxseg.compare_models(synthetic_model, other, [])


def test_one_frame_gives_the_figures_and_no_interval(synthetic_model, other_model, test_prepared):
    one = test_prepared._replace(
        frames=test_prepared.frames[:1], features=test_prepared.features[:1]
    )
    comparison = jaxseg.compare_models(synthetic_model, other_model, [one])
    record = comparison.to_json()
    assert record["ci95"] is None and record["n_frames"] == 1
    assert record["difference"] == pytest.approx(record["f05_b"] - record["f05_a"])


@pytest.mark.slow
def test_several_scenes_are_resampled_as_scenes_then_frames(
    synthetic_model, other_model, test_prepared
):
    first = test_prepared._replace(
        frames=test_prepared.frames[:2], features=test_prepared.features[:2]
    )
    second = test_prepared._replace(
        frames=test_prepared.frames[2:], features=test_prepared.features[2:]
    )
    comparison = jaxseg.compare_models(synthetic_model, other_model, [first, second], seed=3)
    segmenters = [jaxseg.Segmenter(m) for m in (synthetic_model, other_model)]
    scenes = []
    for prepared in (first, second):
        results = [
            s.segment(prepared.features, [f.candidates for f in prepared.frames])
            for s in segmenters
        ]
        scenes.append(tuple(score_results(prepared.frames, r) for r in results))
    assert comparison.total.difference == bootstrap_difference(scenes, seed=3)
    assert comparison.total.a.f05 == bootstrap_f05([a for a, _ in scenes], seed=3)
    assert comparison.n_scenes == 2 and comparison.total.n_frames == 6
    assert compare_pairs(scenes, seed=3) == comparison


def write_data_and_models(tmp_path, synthetic_frames, synthetic_model, other_model):
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[TEST], tmp_path / "data")
    paths = tmp_path / "a.json", tmp_path / "b.json"
    for model, path in zip((synthetic_model, other_model), paths):
        jaxseg.save_model(model, path)
    return data, *paths


@pytest.mark.slow
def test_the_command_prints_the_table_and_writes_the_json(
    tmp_path, capsys, synthetic_frames, synthetic_model, other_model, comparison
):
    data, a, b = write_data_and_models(tmp_path, synthetic_frames, synthetic_model, other_model)
    out = tmp_path / "compare.json"
    assert main(["-q", "compare", str(a), str(b), str(data), "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    record = json.loads(out.read_text())
    assert record["f05_a"] == pytest.approx(comparison.total.a.summary.f05, abs=1e-12)
    assert record["f05_b"] == pytest.approx(comparison.total.b.summary.f05, abs=1e-12)
    assert record["ci95"] == pytest.approx(list(comparison.total.difference[1:]), abs=1e-12)
    assert set(record["objects"]) == set(comparison.objects)
    assert {"f05_a", "f05_b", "difference", "ci95"} <= set(next(iter(record["objects"].values())))
    total = comparison.total
    low, high = total.difference.low, total.difference.high
    row = f"{total.difference.value:+7.3f}  {low:+.3f} .. {high:+.3f}"
    assert "ALL (F0.5 of mean P, R)" in printed and row in printed, printed
    assert f"A = {a}, B = {b}: 6 frames" in printed

    assert main(["-q", "compare", str(a), str(b), str(data), "--json", str(out)]) == 2  # kept
    assert "--force" in capsys.readouterr().err


def test_the_command_on_one_frame_says_no_interval(
    tmp_path, capsys, synthetic_frames, synthetic_model, other_model
):
    data, a, b = write_data_and_models(tmp_path, synthetic_frames, synthetic_model, other_model)
    out = tmp_path / "one.json"
    assert main(["-q", "compare", str(a), str(b), f"{data}:0", "--json", str(out)]) == 0
    assert "none (fewer than 2 frames)" in capsys.readouterr().out
    assert json.loads(out.read_text())["ci95"] is None


def test_the_command_refuses_mismatched_models_in_one_line(
    tmp_path, capsys, synthetic_frames, synthetic_model, other_model
):
    data, a, _ = write_data_and_models(tmp_path, synthetic_frames, synthetic_model, other_model)
    fewer = tmp_path / "colour.json"
    jaxseg.save_model(dataclasses.replace(synthetic_model, features=("color", "edge")), fewer)
    assert main(["-q", "compare", str(a), str(fewer), str(data)]) == 2
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and error.startswith(f"jaxseg: error: {a} and {fewer} differ in")


@pytest.mark.slow
def test_evaluate_prints_and_writes_its_interval(
    tmp_path, capsys, synthetic_frames, synthetic_model, other_model, test_prepared
):
    data, a, _ = write_data_and_models(tmp_path, synthetic_frames, synthetic_model, other_model)
    out = tmp_path / "scores.json"
    assert main(["-q", "evaluate", str(a), str(data), "--json", str(out)]) == 0
    interval = jaxseg.evaluate(synthetic_model, test_prepared).f05_interval()
    record = json.loads(out.read_text())["bootstrap_f05"]
    assert record["value"] == pytest.approx(interval.value, abs=1e-12)
    assert record["ci95"] == pytest.approx([interval.low, interval.high], abs=1e-12)
    assert f"95 % interval {interval.low:.3f} .. {interval.high:.3f}" in capsys.readouterr().out


@pytest.mark.real_data
@pytest.mark.slow
def test_the_paper_against_the_withdrawn_set_on_bin_b(tmp_path, capsys):
    data = shared_path(BIN_B)
    withdrawn = Path(__file__).parents[1] / "experiments" / "models" / "transfer-all.json"
    paths = tmp_path / "paper.json", tmp_path / "withdrawn.json"
    for params, path in zip(("paper", str(withdrawn)), paths):
        fit = ["-q", "fit", str(data), "--frames", "0-7", "--params", params, "-o", str(path)]
        assert main(fit) == 0
    out = tmp_path / "binb.json"
    arguments = [
        "-q",
        "compare",
        *map(str, paths),
        str(data),
        "--frames",
        "8-14",
        "--json",
        str(out),
    ]
    assert main(arguments) == 0
    record = json.loads(out.read_text())
    assert record["n_frames"] == 7 and len(record["objects"]) == 4
    assert record["difference"] == pytest.approx(record["f05_b"] - record["f05_a"])
    low, high = record["ci95"]
    assert low <= record["difference"] <= high and high - low < 0.5
    assert np.isclose(
        sum(o["a"]["n_pairs"] for o in record["objects"].values()), record["a"]["n_pairs"]
    )


@pytest.mark.slow
def test_the_command_takes_several_scenes(
    tmp_path, capsys, synthetic_frames, synthetic_model, other_model, test_prepared
):
    data, a, b = write_data_and_models(tmp_path, synthetic_frames, synthetic_model, other_model)
    out = tmp_path / "two.json"
    scenes = [f"{data}:0-1", f"{data}:2-5"]
    assert main(["-q", "compare", str(a), str(b), *scenes, "--json", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["data"] == [f"{data}:0-1", f"{data}:2-5"]
    assert record["n_scenes"] == 2 and record["n_frames"] == 6
    halves = [
        test_prepared._replace(frames=test_prepared.frames[s], features=test_prepared.features[s])
        for s in (slice(0, 2), slice(2, 6))
    ]
    expected = jaxseg.compare_models(synthetic_model, other_model, halves).to_json()
    assert record["ci95"] == pytest.approx(expected["ci95"], abs=1e-12)
    assert "6 frames of 2 scenes" in capsys.readouterr().out
