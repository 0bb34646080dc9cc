"""Parameters that transfer: fit --params, the shipped set, multi-scene learning, augmentation,
scene-held-out validation."""

import json

import jax
import numpy as np
import pytest

from jaxseg import (
    FEATURES,
    LearnConfig,
    fit_model,
    load_model,
    make_params,
    paper_params,
    save_model,
)
from jaxseg.cli import main
from jaxseg.core.params import describe
from jaxseg.errors import JaxsegError
from jaxseg.learn import make_batches
from jaxseg.learn import scenes as scenes_module
from jaxseg.learn.augment import Augmentation, augmented, parse_kinds
from jaxseg.learn.gradient import loss_and_grad, step_data
from jaxseg.learn.scenes import Scene, learn_scenes, mean_loss, scene_loss, scene_model
from jaxseg.parameter_sets.sets import load_parameter_set
from jaxseg.runs import Prepared

from .conftest import TRAIN, VALIDATION


def subset(prepared, indices) -> Prepared:
    return Prepared(
        [prepared.frames[i] for i in indices], [prepared.features[i] for i in indices], 0
    )


@pytest.fixture(scope="module")
def two_scenes(synthetic_prepared):
    return [
        Scene("a", subset(synthetic_prepared, TRAIN)),
        Scene("b", subset(synthetic_prepared, VALIDATION)),
    ]


def test_fit_with_params_takes_the_files_parameters_and_the_datas_histograms(
    tmp_path, synthetic_frames, synthetic_prepared
):
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset(synthetic_frames[:2], tmp_path / "two")
    donor = fit_model(synthetic_frames[4:6], synthetic_prepared.features[4:6])
    donor = donor.with_params(make_params(posterior_sigma=2.5, p_uni={"edge": 0.3}))
    save_model(donor, tmp_path / "donor.json")
    out = tmp_path / "fitted.json"
    assert (
        main(["-q", "fit", str(data), "--params", str(tmp_path / "donor.json"), "-o", str(out)])
        == 0
    )
    fitted = load_model(out)
    direct = fit_model(synthetic_frames[:2], synthetic_prepared.features[:2])
    assert describe(fitted.params) == describe(donor.params) != describe(paper_params())
    np.testing.assert_array_equal(fitted.counts, direct.counts)
    assert fitted.sizes == direct.sizes and fitted.info["params"] == str(tmp_path / "donor.json")
    paper = tmp_path / "paper.json"
    assert main(["-q", "fit", str(data), "--params", "paper", "-o", str(paper)]) == 0
    assert describe(load_model(paper).params) == describe(paper_params())
    assert main(["-q", "fit", str(data), "--params", str(tmp_path / "no.json"), "-o", "x"]) == 2


def test_the_withdrawn_shipped_set_is_refused_in_one_line_that_says_to_learn_per_scene(
    tmp_path, synthetic_frames, capsys
):
    from jaxseg.errors import ModelFileError
    from jaxseg.io import write_generic_dataset
    from jaxseg.parameter_sets import NAMES

    with pytest.raises(ModelFileError, match="withdrawn.*jaxseg learn"):
        load_parameter_set("learned")
    assert "learned" not in NAMES
    data = write_generic_dataset(synthetic_frames[:2], tmp_path / "two")
    out = tmp_path / "fitted.json"
    assert main(["-q", "fit", str(data), "--params", "learned", "-o", str(out)]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "withdrawn" in error[0] and "jaxseg learn" in error[0]
    assert not out.exists()


def options(model, config):
    return {
        "shelf_row": model.shelf_row,
        "feature_weights": model.feature_weights,
        "temperature": config.temperature,
    }


@pytest.mark.slow
def test_multi_scene_loss_is_the_mean_of_the_scenes_soft_losses(two_scenes):
    config = LearnConfig(batch_size=2)
    params = make_params(posterior_sigma=3.0)
    losses = [
        scene_loss(scene, scene_model(scene, FEATURES), params, config, None)
        for scene in two_scenes
    ]
    value, _ = mean_loss(losses, params, 1)
    direct = []
    for scene in two_scenes:
        model = fit_model(scene.prepared.frames, scene.prepared.features)
        batch = make_batches(scene.prepared, model, batch_size=2)[0]
        direct.append(float(loss_and_grad(params, step_data(batch), **options(model, config))[0]))
    assert direct[0] != pytest.approx(direct[1], abs=1e-3)  # the two scenes differ
    assert value == pytest.approx(np.mean(direct), rel=1e-4)


@pytest.mark.slow
def test_multi_scene_learning_runs_and_never_trains_on_a_held_out_scene(
    two_scenes, synthetic_prepared, monkeypatch
):
    batched = []
    real = scenes_module.make_batches

    def spy(prepared, model, **options):
        scored = options.get("scored")
        batched.extend(f.name for f in (scored.prepared if scored else prepared).frames)
        return real(prepared, model, **options)

    monkeypatch.setattr(scenes_module, "make_batches", spy)
    held = Scene("held", subset(synthetic_prepared, (4, 8)))
    learned = learn_scenes(two_scenes, LearnConfig(steps=2, eval_every=1, batch_size=2), val=[held])
    assert learned.model.info["scenes"] == ["a", "b"] and learned.model.info["val_scenes"] == [
        "held"
    ]
    assert learned.validation == "held-out scenes, cross-validated"
    assert len(learned.history) == 3 and all(s.val_f05 is not None for s in learned.history)
    assert set(batched) == {f.name for s in two_scenes for f in s.prepared.frames}
    assert not {f.name for f in held.prepared.frames} & set(batched)
    with pytest.raises(JaxsegError, match="also a training scene"):
        learn_scenes(two_scenes, LearnConfig(steps=1), val=[two_scenes[0]])


@pytest.mark.slow
def test_multi_scene_learning_fits_each_scene_once_and_learns_as_with_fits_apart(
    two_scenes, monkeypatch
):
    fitted = []
    real = scenes_module.fit_model

    def counting(frames, features, **options):
        fitted.append(tuple(frame.name for frame in frames))
        return real(frames, features, **options)

    monkeypatch.setattr(scenes_module, "fit_model", counting)
    names = [tuple(frame.name for frame in scene.prepared.frames) for scene in two_scenes]
    config = LearnConfig(steps=2, eval_every=1, batch_size=2)
    shared = learn_scenes(two_scenes, config)  # validated on the training scenes' own fits
    assert sorted(fitted) == sorted([names[0] + names[1], *names])  # the pooled fit, each once
    # validated on copies of the training scenes under other names, each fitted on its own
    fitted.clear()
    copies = [Scene(f"{scene.name}-copy", scene.prepared) for scene in two_scenes]
    apart = learn_scenes(two_scenes, config, val=copies)
    assert sorted(fitted) == sorted([names[0] + names[1], *names, *names])
    assert len(shared.history) == 3
    assert [s.val_f05 for s in apart.history] == pytest.approx(
        [s.val_f05 for s in shared.history], abs=1e-9
    )
    assert shared.best_step == apart.best_step
    for ours, theirs in zip(
        jax.tree.leaves(shared.model.params), jax.tree.leaves(apart.model.params), strict=True
    ):
        np.testing.assert_allclose(np.asarray(ours), np.asarray(theirs), rtol=1e-6, atol=1e-9)


def test_augmentation_is_seeded_and_changes_pixels_within_its_bounds(two_scenes):
    prepared = two_scenes[0].prepared
    aug = Augmentation(kinds=("exposure",), exposure=1.2)
    first, again = augmented(prepared, aug, 5), augmented(prepared, aug, 5)
    other = augmented(prepared, aug, 6)
    assert first.sources == [0, 1, 0, 1]
    copy, original = first.prepared.frames[2], prepared.frames[0]
    np.testing.assert_array_equal(copy.color, again.prepared.frames[2].color)
    assert not np.array_equal(copy.color, other.prepared.frames[2].color)
    assert not np.array_equal(copy.color, original.color)
    old, new = original.color.astype(float), copy.color.astype(float)
    assert np.all(new <= np.minimum(255, old * 1.2) + 0.5)
    assert np.all(new >= old / 1.2 - 0.5)
    for name, mask in original.masks.items():
        np.testing.assert_array_equal(copy.masks[name], mask)
    geometric = augmented(prepared, Augmentation(kinds=parse_kinds("geometric")), 1)
    moved = geometric.prepared.frames[2]
    shift = np.abs(moved.bin_pose[:3, 3] - original.bin_pose[:3, 3])
    assert 0 < shift.max() <= 0.008 + 0.35 * np.radians(2) * 3  # mm plus the turn's reach
    assert not np.any(np.isfinite(moved.depth) & ~np.isfinite(original.depth))  # only loses
    assert np.array_equal(moved.color, original.color)
    with pytest.raises(JaxsegError, match="unknown augmentation 'glare'"):
        parse_kinds("photometric,glare")


@pytest.mark.slow
def test_learn_takes_several_scenes_on_the_command_line(tmp_path, synthetic_frames):
    from jaxseg.io import write_generic_dataset

    a = write_generic_dataset([synthetic_frames[i] for i in TRAIN], tmp_path / "a")
    b = write_generic_dataset([synthetic_frames[i] for i in VALIDATION], tmp_path / "b")
    out = tmp_path / "m.json"
    args = ["-q", "learn", str(a), f"{b}:0-1", "--steps", "1", "--batch-size", "2", "-o", str(out)]
    assert main(args) == 0
    info = load_model(out).info
    assert info["scenes"] == [f"{a}:all", f"{b}:0-1"] and info["steps"] == 1
    assert json.loads(out.read_text())["info"]["val_scenes"] == []
