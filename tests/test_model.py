"""Model fitting, the model file (versioned, atomic, damage reported), unknown objects."""

import dataclasses
import json
import re
from pathlib import Path

import numpy as np
import pytest

from jaxseg import (
    DataError,
    JaxsegError,
    ModelFileError,
    Segmenter,
    UnknownObjectError,
    fit_model,
    load_model,
    save_model,
)
from jaxseg.cli.commands import print_objects
from jaxseg.core.params import make_params
from jaxseg.errors import SettingError
from jaxseg.model import Model, known_features
from jaxseg.model_file import VERSION, model_from_json, model_to_json


def test_fit_counts_labelled_pixels_and_sizes(synthetic_prepared, synthetic_model):
    frames, features = synthetic_prepared.frames[:6], synthetic_prepared.features[:6]
    name = frames[0].candidates[0]
    row = synthetic_model.objects.index(name)
    expected = sum(
        int((f.crop_image(fr.masks[name]) & f.bin_mask).sum())
        for fr, f in zip(frames, features)
        if name in fr.candidates
    )
    assert synthetic_model.counts[row, 0].sum() == expected  # colour: every labelled pixel
    assert synthetic_model.counts[row, 2].sum() == expected  # miss3d: every labelled pixel
    with_depth = synthetic_model.counts[row, 3].sum()
    assert with_depth == synthetic_model.counts[row, 4].sum() < expected
    assert with_depth + synthetic_model.counts[row, 5].sum() == expected
    assert synthetic_model.size_stats(name).max == max(synthetic_model.sizes[name])
    shelf = synthetic_model.counts[synthetic_model.shelf_row, 0].sum()
    assert shelf > 0


def test_the_committed_models_load():
    models = sorted(Path(__file__).parents[1].glob("experiments/models/*.json"))
    assert len(models) >= 6
    for path in models:
        assert "shelf" in load_model(path).objects


def test_parameters_are_checked_where_they_are_made(synthetic_model):
    with pytest.raises(ValueError, match="p_uni has no 'colour'; its names are color, edge"):
        make_params(p_uni={"colour": 0.9})
    with pytest.raises(SettingError, match="posterior_sigma comes to 0.0 in float32"):
        make_params(posterior_sigma=1e-50)
    make_params(p_uni={"color": 1 - 1e-9})  # 1.0 in float32: colour ignored, still usable
    zero = synthetic_model.params._replace(log_posterior_sigma=np.float32(-200))
    with pytest.raises(ModelFileError, match="posterior_sigma comes to 0.0"):
        synthetic_model.with_params(zero)  # nothing unloadable is ever saved
    with pytest.raises(JaxsegError, match="unknown feature 'colour'"):
        known_features(["color", "colour"])
    with pytest.raises(SettingError, match="posterior_sigma must be a number, got '3'"):
        make_params(posterior_sigma="3")


def test_a_model_built_in_python_is_checked_as_a_loaded_one(synthetic_model):
    def build(**changes):
        return dataclasses.replace(synthetic_model, **changes)

    counts = synthetic_model.counts.copy()
    counts[0, 0, 0] = np.nan
    with pytest.raises(ModelFileError, match="'counts': the color histogram of 'shelf' is not fin"):
        build(counts=counts)
    counts[0, 0, 0] = -1
    with pytest.raises(ModelFileError, match="the color histogram of 'shelf' must be 183 counts"):
        build(counts=counts)
    with pytest.raises(ModelFileError, match="field 'sizes': has sizes for 'zebra', which"):
        build(sizes={"zebra": [10]})
    with pytest.raises(ModelFileError, match="field 'objects': has no 'shelf' entry"):
        build(objects=("a", *synthetic_model.objects[1:]))
    with pytest.raises(ModelFileError, match="field 'objects': a model lists each object once"):
        build(objects=(*synthetic_model.objects[:-1], synthetic_model.objects[1].upper()))
    with pytest.raises(ModelFileError, match="whole pixel counts from 1 to 1e.15, got -5"):
        build(sizes={synthetic_model.objects[1]: [-5]})
    sized = build(sizes={synthetic_model.objects[1]: [np.int64(40)]})  # NumPy counts save too
    assert model_from_json(json.loads(json.dumps(model_to_json(sized)))).sizes == sized.sizes


def test_round_trip_keeps_everything(tmp_path, synthetic_model):
    model = synthetic_model.with_params(make_params(posterior_sigma=2.25, p_uni={"edge": 0.15}))
    path = tmp_path / "model.json"
    save_model(model, path)
    loaded = load_model(path)
    assert loaded.objects == model.objects and loaded.features == model.features
    np.testing.assert_array_equal(loaded.counts, model.counts)
    assert loaded.sizes == model.sizes
    for ours, theirs in zip(loaded.params, model.params):
        np.testing.assert_array_equal(np.asarray(ours), np.asarray(theirs))
    assert [p.name for p in tmp_path.iterdir()] == ["model.json"]  # no temporary file left
    plain = tmp_path / "plain.txt"
    plain.write_text("")
    assert path.stat().st_mode == plain.stat().st_mode  # permissions as open() gives them


@pytest.mark.parametrize(
    "content, message",
    [
        (b"\x89PNG\r\n\x1a\n\x00\x00", "not valid JSON"),
        (b'{"format": "something-else"}', "not a jaxseg model"),
        (b'{"format": "jaxseg-model", "version": 99}', "version 99"),
        (None, "damaged"),
    ],
)
def test_damaged_model_files_give_one_clear_error(tmp_path, synthetic_model, content, message):
    path = tmp_path / "model.json"
    if content is None:
        save_model(synthetic_model, path)
        data = json.loads(path.read_text())
        data["counts"]["shelf"]["color"] = data["counts"]["shelf"]["color"][:10]
        content = json.dumps(data).encode()
    path.write_bytes(content)
    with pytest.raises(ModelFileError, match=message):
        load_model(path)
    with pytest.raises(ModelFileError, match="cannot read"):
        load_model(tmp_path / "missing.json")
    assert VERSION == 1


@pytest.mark.slow
def test_unknown_objects_and_unlabelled_frames_are_refused(
    synthetic_model, synthetic_frames, synthetic_prepared
):
    with pytest.raises(UnknownObjectError, match="'rubber_chicken' is not in the model"):
        synthetic_model.rows(["rubber_chicken"])
    features, frames = synthetic_prepared.features[:2], synthetic_frames[:2]
    candidates = [frames[0].candidates, ("rubber_chicken", frames[1].candidates[0])]
    segmenter = Segmenter(synthetic_model)
    with pytest.raises(UnknownObjectError, match=r"1 of 2 frames .*: rubber_chicken \(in 1: #1\)"):
        segmenter.segment(features, candidates)
    with pytest.raises(UnknownObjectError, match=f"rubber_chicken \\(in 1: '{frames[1].name}'\\)"):
        segmenter.segment(features, candidates, frames=frames)
    for bad, message in [
        ([frames[0].candidates], "one entry per frame in each list"),
        ([(), frames[1].candidates], "the candidates of frame #0, \\(\\), must be a list"),
        (["duck", frames[1].candidates], "the candidates of frame #0, 'duck'"),
        ([("shelf",), frames[1].candidates], "distinct objects \\(at least one, not 'shelf'\\)"),
        ([frames[0].candidates * 2, frames[1].candidates], "must be a list of distinct"),
    ]:
        with pytest.raises(JaxsegError, match=message):
            segmenter.segment(features, bad)
    one = [features[0]], [np.array(frames[0].candidates)]  # NumPy names and sizes are fine
    assert len(Segmenter(synthetic_model, batch_size=np.int64(1)).segment(*one)) == 1
    for size in (0, -1, 1.5):
        with pytest.raises(
            JaxsegError, match=f"batch_size must be a whole number >= 1, got {size}"
        ):
            Segmenter(synthetic_model, batch_size=size)
    unlabelled = synthetic_frames[0].__class__(
        "u", synthetic_frames[0].color, ("a",), bin_mask=np.ones(synthetic_frames[0].shape, bool)
    )
    from jaxseg import compute_features

    with pytest.raises(DataError, match="no labels"):
        fit_model([unlabelled], [compute_features(unlabelled)])


def test_a_never_visible_candidate_gets_uniform_tables_and_no_sizes(synthetic_prepared, capsys):
    frame = synthetic_prepared.frames[0]
    hidden = frame.__class__(
        frame.name,
        frame.color,
        (*frame.candidates, "ghost"),
        frame.depth,
        frame.intrinsics,
        frame.camera_pose,
        frame.bin_pose,
        frame.bin_box,
        {**frame.masks, "ghost": np.zeros(frame.shape, bool)},
    )
    model = fit_model([hidden], synthetic_prepared.features[:1])
    assert model.size_stats("ghost") is None
    assert model.counts[model.objects.index("ghost")].sum() == 0
    assert isinstance(model, Model)
    print_objects(dataclasses.replace(model, sizes={}))  # as a model file may have it
    assert "  ghost: never visible" in capsys.readouterr().out


def _damage(data: dict, field: str) -> None:
    """Damage one field of a saved model's JSON (``data``, changed in place)."""
    name = next(name for name in data["objects"] if name != "shelf")
    if field == "negative size":
        data["sizes"][name] = [-5, *data["sizes"][name]]
    elif field == "size too large":
        data["sizes"][name] = [10**400]
    elif field == "count too large":
        data["counts"][name]["color"][0] = 1e308
    elif field == "parameter misspelt":
        data["params"]["log_shelf_prio"] = data["params"]["log_shelf_prior"]
    elif field == "natural copy misspelt":
        data["params_natural"]["shelf_pri"] = 3.0
    elif field == "version as text":
        data["version"] = "1"
    elif field == "size not a number":
        data["sizes"][name] = ["a"]
    elif field == "size of an unknown object":
        data["sizes"]["ghost"] = [100]
    elif field == "object twice":
        data["objects"].append("shelf")
    elif field == "counts of an unknown object":
        data["counts"]["ghost"] = data["counts"][name]
    elif field == "counts missing an object":
        del data["counts"][name]
    elif field == "parameter not a number":
        data["params"]["log_shelf_prior"] = "a"
    elif field == "parameter overflowing":
        data["params"]["log_shelf_prior"] = 1e6
    elif field == "natural copy edited":
        data["params_natural"]["posterior_sigma"] = 100
    elif field == "object name a path":
        rename(data, name, "../../escaped")
    elif field == "object named overlay":
        rename(data, name, "overlay")


def rename(data: dict, old: str, new: str) -> None:
    data["objects"] = [new if name == old else name for name in data["objects"]]
    data["counts"][new] = data["counts"].pop(old)
    data["sizes"][new] = data["sizes"].pop(old)


@pytest.mark.parametrize(
    "damage, message",
    [
        ("negative size", "field 'sizes': the sizes of '.+' must be whole pixel counts from 1"),
        ("size too large", "field 'sizes': the sizes of '.+' must be .+, got 1000000000000000000"),
        ("count too large", "field 'counts': the color histogram of '.+' must be 183 counts from"),
        ("version as text", "field 'version' must be a whole number, got '1'"),
        ("parameter misspelt", "field 'params': has an unknown parameter 'log_shelf_prio'"),
        ("natural copy misspelt", "field 'params_natural': has an unknown parameter 'shelf_pri'"),
        ("size not a number", "field 'sizes': the sizes of '.+' must be .+, got 'a'"),
        ("size of an unknown object", "field 'sizes': has sizes for 'ghost', which 'objects'"),
        ("object twice", "field 'objects': 'shelf' is listed twice"),
        ("counts of an unknown object", "field 'counts': has histograms for 'ghost', which"),
        ("counts missing an object", "field 'counts': has no histograms for '.+'"),
        ("parameter not a number", "field 'params': log_shelf_prior must be a finite number"),
        ("parameter overflowing", "field 'params': shelf_prior comes to inf in float32, which"),
        ("natural copy edited", "field 'params_natural': posterior_sigma is 100, but params"),
        ("object name a path", "field 'objects': object name '../../escaped' is not usable"),
        ("object named overlay", "field 'objects': object name 'overlay' is taken"),
    ],
)
def test_a_damaged_field_is_named(tmp_path, synthetic_model, damage, message):
    path = tmp_path / "b17.json"
    save_model(synthetic_model, path)
    data = json.loads(path.read_text())
    _damage(data, damage)
    path.write_text(json.dumps(data))
    with pytest.raises(ModelFileError, match=f"^{re.escape(str(path))} is damaged: {message}"):
        load_model(path)


def test_frames_without_any_visible_object_are_refused(synthetic_prepared):
    import dataclasses

    frame = synthetic_prepared.frames[0]
    empty = {name: np.zeros_like(mask) for name, mask in frame.masks.items()}
    blank = dataclasses.replace(frame, masks=empty)
    with pytest.raises(DataError, match="no object is visible in the 1 training frame "):
        fit_model([blank], synthetic_prepared.features[:1])


def test_with_features_keeps_only_the_models_features(synthetic_model):
    colour = synthetic_model.with_features(["edge", "color"])
    assert colour.features == ("color", "edge")
    with pytest.raises(
        JaxsegError, match="not fitted with feature height3d; its features are color,edge$"
    ):
        colour.with_features(["color", "height3d"])
