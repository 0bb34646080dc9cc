"""The library's data-set workflows (jaxseg.runs) called directly, as a script or an engine
calls them: one frame segmented into a folder with its record, chunks, resume, variants."""

import dataclasses
import json

import numpy as np
import pytest

from jaxseg import runs, save_model
from jaxseg.errors import JaxsegError
from jaxseg.io import write_generic_dataset
from jaxseg.segments.shapes import SegmentConfig

from .conftest import FEW_CANDIDATES


def _files(folder):
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


@pytest.mark.slow
def test_one_frame_is_segmented_into_a_folder_with_its_record(
    tmp_path, synthetic_frames, synthetic_model
):
    data = write_generic_dataset(synthetic_frames[:3], tmp_path / "three")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    dataset = runs.open_data(data)
    settings = runs.segment_settings(model, data, {"frames": None, "seed": 0})
    assert settings["data"] == str(data.resolve()) and len(settings["code_sha256"]) == 64
    output = tmp_path / "out"
    output.mkdir()
    segmenter = runs.variant_segmenter(synthetic_model)
    name = dataset.frame_names[1]
    assert runs.segment_into(output, [dataset[1]], segmenter, settings=settings) == [name]
    record = runs.recorded_settings(output / name)
    assert record["seed"] == 0 and "overlay.png" in record["files"]
    assert sorted(runs.recorded_files(record)) == sorted(
        path.name for path in (output / name).iterdir() if path.suffix == ".png"
    )
    records = runs.frame_records(output, dataset.frame_names)
    assert runs.frames_written(output, records, settings) == {name}
    assert runs.frames_written(output, records, {**settings, "seed": 1}) == set()
    (output / name / "overlay.png").unlink()  # a listed file missing: not complete
    assert runs.frames_written(output, records, settings) == set()


@pytest.mark.slow
def test_segment_and_evaluate_in_chunks_give_what_a_whole_run_gives(
    tmp_path, synthetic_frames, synthetic_model
):
    frames = [synthetic_frames[index] for index in FEW_CANDIDATES[:3]]
    data = write_generic_dataset(frames, tmp_path / "three")
    dataset = runs.open_data(data)
    segmenter = runs.variant_segmenter(synthetic_model)
    outputs, scores = {}, {}
    for chunk in (2, 32):  # 2 and 1 frames; then all three at once
        outputs[chunk] = tmp_path / f"chunks-of-{chunk}"
        outputs[chunk].mkdir()
        options = {"extra_candidates": 1, "seed": 0, "chunk": chunk}
        plan = runs.RunPlan(dataset, (0, 1, 2), segmenter, output=outputs[chunk], **options)
        clock = runs.Clock()
        made = [frame.name for frame, _ in runs.written_frames(plan, clock=clock)]
        assert made == list(dataset.frame_names[:3]) and clock.timing().frames == 3
        scores[chunk], unlabelled = runs.evaluate_plan(plan)
        assert unlabelled == []
    written = _files(outputs[2])
    assert written == _files(outputs[32]) and len(written) > 3 * 4
    for name in written:
        if name.endswith(".png"):
            assert (outputs[2] / name).read_bytes() == (outputs[32] / name).read_bytes(), name
    chunked, whole = (scores[chunk].to_json() for chunk in (2, 32))
    assert chunked["pairs"] == whole["pairs"] and len(whole["pairs"]) >= 6
    assert chunked["f05"] == whole["f05"] and chunked["objects"] == whole["objects"]


def test_frames_to_segment_skips_and_refuses_unknown_objects_before_reading(
    tmp_path, synthetic_frames, synthetic_model
):
    frames = list(synthetic_frames[:3])
    frames[2] = dataclasses.replace(frames[2], name="odd", candidates=("zebra",), masks=None)
    dataset = runs.open_data(write_generic_dataset(frames, tmp_path / "data"))
    first = dataset.frame_names[0]
    assert runs.frames_to_segment(dataset, synthetic_model, "0-1", {first}) == (
        [1],
        [1],
    )
    with pytest.raises(JaxsegError, match="zebra"):
        runs.frames_to_segment(dataset, synthetic_model)


def test_frame_warnings_name_the_frames_lacking_depth(synthetic_frames):
    first, second = synthetic_frames[:2]
    blind = dataclasses.replace(first, depth=np.full(first.shape, np.nan, np.float32))
    warnings = runs.FrameWarnings()
    warnings.add([blind, second])
    assert warnings.lines() == [
        f"1 of 2 frames ({first.name}) has no valid depth (no pixel has a depth value): the "
        "3D features are missing there"
    ]


def test_variant_segmenter_and_its_forest_source(synthetic_model, synthetic_prepared):
    model = runs.variant_model(synthetic_model, ("color", "height3d"))
    config = SegmentConfig(labelling="max", selection="largest")
    segmenter = runs.variant_segmenter(model, config)
    assert segmenter.config == config and segmenter.model.features == ("color", "height3d")
    with pytest.raises(JaxsegError, match="the forest posteriors need training frames"):
        runs.variant_segmenter(model, posterior="forest")
    with pytest.raises(JaxsegError, match="does not say what it was fitted on"):
        runs.forest_source(synthetic_model)
    recorded = dataclasses.replace(synthetic_model, info={"data": "elsewhere", "frames": "0-7"})
    assert runs.forest_source(recorded) == ("elsewhere", "0-7")
    assert runs.forest_source(recorded, "mine:3") == ("mine", "3")
    with pytest.raises(JaxsegError, match="names no frames after the colon"):
        runs.forest_source(recorded, "mine:")
    prepared = synthetic_prepared._replace(
        frames=synthetic_prepared.frames[6:8], features=synthetic_prepared.features[6:8]
    )
    extended = runs.with_extra_candidates(prepared, model.objects, 1, seed=4)
    for before, after in zip(prepared.frames, extended.frames):
        assert len(after.candidates) == len(before.candidates) + 1
    assert runs.with_extra_candidates(prepared, model.objects, 0) is prepared


def test_a_forest_is_trained_on_the_frames_a_loader_reads(synthetic_prepared, synthetic_model):
    pytest.importorskip("sklearn")
    recorded = dataclasses.replace(synthetic_model, info={"data": "synthetic", "frames": "0-1"})
    asked = []

    def load(data, selection):
        asked.append((data, selection))
        return synthetic_prepared._replace(
            frames=synthetic_prepared.frames[:2], features=synthetic_prepared.features[:2]
        )

    train, shared = runs.forest_training(recorded, load=load)
    assert asked == [("synthetic", "0-1")] and len(train.frames) == 2 and shared == []
    segmenter = runs.variant_segmenter(recorded, posterior="raw_forest", train=train, n_trees=2)
    assert segmenter.forests.kind == "raw"

    def fail(data, selection):
        raise JaxsegError("no data set folder synthetic")

    with pytest.raises(JaxsegError, match=r"fitted on 'synthetic'; pass --forest-train"):
        runs.forest_training(recorded, load=fail)


def _tasks_without_dask(monkeypatch):
    """``jaxseg.distributed.tasks``, the cluster worker's per-frame task (it imports no Dask),
    loaded without its package's check for Dask where Dask is not installed."""
    import importlib.util
    import sys
    import types
    from pathlib import Path

    try:
        from jaxseg.distributed import tasks

        return tasks
    except JaxsegError:
        pass
    folder = Path(runs.__file__).parents[1] / "distributed"
    package = types.ModuleType("jaxseg.distributed")
    package.__path__ = [str(folder)]
    monkeypatch.setitem(sys.modules, "jaxseg.distributed", package)
    spec = importlib.util.spec_from_file_location("jaxseg.distributed.tasks", folder / "tasks.py")
    module = importlib.util.module_from_spec(spec)
    monkeypatch.setitem(sys.modules, spec.name, module)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_a_cluster_worker_makes_the_files_a_local_run_writes(
    tmp_path, monkeypatch, synthetic_frames, synthetic_model
):
    from jaxseg.viz.overlay import object_colors

    tasks = _tasks_without_dask(monkeypatch)
    frames = [synthetic_frames[index] for index in FEW_CANDIDATES[:2]]
    dataset = runs.open_data(write_generic_dataset(frames, tmp_path / "data"))
    segmenter = runs.variant_segmenter(synthetic_model).with_posteriors()
    colors = object_colors(synthetic_model.objects)
    options = runs.FileOptions({"made": "here"}, colors, error_map=True, posteriors=True)
    output = tmp_path / "out"
    output.mkdir()
    plan = runs.RunPlan(
        dataset, (0, 1), segmenter, extra_candidates=1, output=output, files=options
    )
    local = {
        frame.name: runs.frame_files(frame, result, options)
        for frame, result in runs.segmented(plan)
    }
    for index in (0, 1):
        job = tasks.FrameJob(dataset, index, index, 1, 0, options, tasks.worker_code())
        done = tasks.run_frame(job, segmenter)
        assert done.error is None and done.files == local[done.name]
        names = list(done.files)
        assert names[-1] == runs.FRAME_SETTINGS and runs.records.POSTERIORS in names
        assert json.loads(done.files[runs.FRAME_SETTINGS])["files"] == names[:-1]
    assert [frame.name for frame, _ in runs.written_frames(plan)] == list(local)
    for name, files in local.items():  # the local writer writes exactly those bytes
        on_disk = {path.name: path.read_bytes() for path in (output / name).iterdir()}
        assert on_disk == files


def test_a_segmenter_is_set_when_made_and_its_twin_shares_its_compiled_canvases(
    synthetic_model,
):
    segmenter = runs.variant_segmenter(synthetic_model)
    with pytest.raises(AttributeError):
        segmenter.keep_posteriors = True
    kept = segmenter.with_posteriors()
    assert kept.keep_posteriors and not segmenter.keep_posteriors
    assert kept.with_posteriors() is kept and kept.with_posteriors(False).keep_posteriors is False
    assert kept._compiled is segmenter._compiled and kept.config == segmenter.config


@pytest.mark.slow
@pytest.mark.real_data
def test_only_a_failed_refinement_keeps_the_pose_other_errors_stop_the_run(monkeypatch):
    """The shelf stage catches ``IcpError`` around the refinement alone: any other error, even
    one whose message reads like a refinement's, is not mistaken for one."""
    from jaxseg.errors import DataError
    from jaxseg.shelf import IcpError, stage

    from .conftest import BIN_B, shared_path

    def fails(error):
        def refine(*args, **kwargs):
            raise error

        return refine

    monkeypatch.setattr(stage, "refine_bin_pose", fails(DataError("shelf refinement: a bug")))
    with pytest.raises(DataError, match="a bug"):
        runs.open_data(shared_path(BIN_B), refine_shelf=True).bin_pose
    monkeypatch.setattr(stage, "refine_bin_pose", fails(IcpError("did not converge")))
    scene = runs.open_data(shared_path(BIN_B), refine_shelf=True)
    np.testing.assert_array_equal(scene.bin_pose, scene.reader.bin_pose)
    assert runs.shelf_report(scene) is None
    assert runs.shelf_warnings(scene) == [
        "scene apc2016-mit-binB: shelf refinement failed (did not converge); it keeps the given "
        "bin pose"
    ]


@pytest.mark.slow
def test_the_label_image_holds_each_segment_and_resume_counts_it(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    import cv2

    from jaxseg.cli import main
    from jaxseg.frame import SHELF
    from jaxseg.runs.records import LABELS, label_image

    frames = [synthetic_frames[index] for index in FEW_CANDIDATES[:2]]
    data = write_generic_dataset(frames, tmp_path / "data")
    save_model(synthetic_model, tmp_path / "m.json")
    output = tmp_path / "out"
    common = ["-q", "segment", str(tmp_path / "m.json"), str(data), "-o", str(output)]
    assert main([*common, "--masks", "labels", "--no-overlay"]) == 0
    objects = [name for name in synthetic_model.objects if name != SHELF]
    for frame in frames:
        folder = output / frame.name
        assert sorted(path.name for path in folder.iterdir()) == [LABELS, runs.FRAME_SETTINGS]
        labels = cv2.imread(str(folder / LABELS), cv2.IMREAD_UNCHANGED)
        assert labels.dtype == np.uint8 and labels.shape == frame.shape
        assert set(np.unique(labels)) - {0} <= set(range(1, len(objects) + 1))
        assert set(np.unique(labels)) - {0}, "no segment at all"
    dataset = runs.open_data(data)
    plan = runs.RunPlan(dataset, (0, 1), runs.variant_segmenter(synthetic_model))
    for frame, result in runs.segmented(plan):
        masks = result.full_masks()
        labels = cv2.imread(str(output / frame.name / LABELS), cv2.IMREAD_UNCHANGED)
        np.testing.assert_array_equal(labels, label_image(masks, synthetic_model.objects))
        claimed = sum(mask.astype(int) for name, mask in masks.items() if name != SHELF)
        for place, name in enumerate(objects, 1):  # alone, each segment is its label
            if name in masks:
                np.testing.assert_array_equal(
                    labels == place,
                    masks[name] & (claimed == 1) | (labels == place) & (claimed > 1),
                )
        assert ((labels == 0) == (claimed == 0)).all()
    capsys.readouterr()
    assert main([*common, "--masks", "labels", "--no-overlay", "--resume"]) == 0
    assert "segmented 0 frames" in capsys.readouterr().out  # both complete
    assert main([*common, "--resume", "--force"]) == 0  # other files: segmented again
    assert "segmented 2 frames" in capsys.readouterr().out
    names = sorted(path.name for path in (output / frames[0].name).iterdir())
    assert LABELS in names and "overlay.png" in names and f"{SHELF}.png" in names
