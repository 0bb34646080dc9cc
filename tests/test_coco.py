"""COCO files and COCO mask AP (jaxseg.io.coco): RLE round trips exactly, the files jaxseg writes
load in pycocotools, AP equals COCOeval's on the written files, segment scores, the CLI verbs."""

import contextlib
import io
import json

import numpy as np
import pytest
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval

import jaxseg
from jaxseg.cli import main
from jaxseg.errors import DataError
from jaxseg.io import write_generic_dataset
from jaxseg.io.coco import CocoCollector, decode_mask, encode_mask, segment_score


@pytest.fixture(scope="module")
def labelled(synthetic_frames, synthetic_model):
    """Test frames, their results with posteriors kept, and the COCO of both."""
    frames = synthetic_frames[6:]
    prepared = jaxseg.prepare(frames)
    segmenter = jaxseg.Segmenter(synthetic_model, keep_posteriors=True)
    results = segmenter.segment(prepared.features, [frame.candidates for frame in frames])
    coco = CocoCollector.for_frames(frames)
    coco.add(frames, results)
    return frames, results, coco


def test_masks_round_trip_exactly_through_rle():
    rng = np.random.default_rng(0)
    for shape in [(1, 1), (3, 7), (480, 640)]:
        for density in (0.0, 0.3, 1.0):
            mask = rng.random(shape) < density
            rle = encode_mask(mask)
            assert isinstance(rle["counts"], str) and rle["size"] == list(shape)
            back = decode_mask(json.loads(json.dumps(rle)))
            assert back.dtype == bool and np.array_equal(back, mask)


@pytest.mark.slow
def test_the_segments_of_real_results_round_trip(labelled):
    frames, results, coco = labelled
    masks = {
        (frame.name, name): mask
        for frame, result in zip(frames, results)
        for name, mask in result.full_masks().items()
        if name != "shelf" and mask.any()
    }
    names = {index: name for name, index in coco.ids.items()}
    categories = {index: name for name, index in coco.category_ids.items()}
    decoded = {
        (names[entry["image_id"]], categories[entry["category_id"]]): decode_mask(
            entry["segmentation"]
        )
        for entry in coco.results()
    }
    assert decoded.keys() == masks.keys()
    assert all(np.array_equal(decoded[key], masks[key]) for key in masks)
    for entry in coco.truth:  # ground truth: area and bbox agree with the mask
        mask = decode_mask(entry["segmentation"])
        rows, columns = np.nonzero(mask)
        assert entry["area"] == mask.sum() and entry["iscrowd"] == 0
        x, y = columns.min(), rows.min()
        assert entry["bbox"] == [x, y, columns.max() - x + 1, rows.max() - y + 1]


@pytest.mark.slow
def test_written_files_load_in_pycocotools_and_give_the_same_ap(labelled, tmp_path):
    _, _, coco = labelled
    truth_file, results_file = tmp_path / "truth.json", tmp_path / "results.json"
    truth_file.write_text(json.dumps(coco.ground_truth()))
    results_file.write_text(json.dumps(coco.results()))
    with contextlib.redirect_stdout(io.StringIO()):
        truth = COCO(str(truth_file))
        found = truth.loadRes(str(results_file))
        evaluation = COCOeval(truth, found, iouType="segm")
        evaluation.evaluate()
        evaluation.accumulate()
        evaluation.summarize()
    scores = coco.scores()
    assert len(truth.getImgIds()) == 6 and len(found.getAnnIds()) == len(coco.results())
    assert [scores.ap, scores.ap50, scores.ap75] == pytest.approx(list(evaluation.stats[:3]))
    assert 0 < scores.ap50 <= 1  # the synthetic frames segment well: not a vacuous AP


def test_perfect_segments_score_ap_one_and_scores_order_them(synthetic_frames):
    frames = [frame for frame in synthetic_frames[:3]]
    coco = CocoCollector.for_frames(frames)
    for frame in frames:
        coco.add_truth(frame)
    coco.segments = [{**entry, "score": 0.9} for entry in coco.truth]
    assert coco.scores().ap == pytest.approx(1.0)
    empty = CocoCollector.for_frames(frames)
    assert empty.scores().ap == -1.0  # no ground truth: COCOeval's -1


@pytest.mark.slow
def test_the_segment_score_is_the_mean_smoothed_posterior_inside_it(labelled):
    _, results, _ = labelled
    result = results[0]
    slot = 1
    name = list(result.segments)[slot]
    inside = result.segments[name].astype(bool)
    assert segment_score(result, slot) == pytest.approx(result.smoothed[slot][inside].mean())
    assert 0 < segment_score(result, slot) <= 1
    with pytest.raises(DataError, match="keep_posteriors"):
        segment_score(result._replace(smoothed=None), slot)


@pytest.mark.slow
def test_kept_posteriors_leave_the_masks_as_they_were(synthetic_model, labelled):
    frames, results, _ = labelled
    prepared = jaxseg.prepare(frames[:2])
    plain = jaxseg.Segmenter(synthetic_model).segment(
        prepared.features, [frame.candidates for frame in frames[:2]]
    )
    for kept, without in zip(results, plain):
        assert without.smoothed is None
        assert all(np.array_equal(kept.segments[n], without.segments[n]) for n in kept.segments)


@pytest.mark.slow
def test_evaluate_reports_coco_ap(synthetic_model, synthetic_prepared, labelled):
    _, _, coco = labelled
    test = synthetic_prepared._replace(
        frames=synthetic_prepared.frames[6:], features=synthetic_prepared.features[6:]
    )
    evaluation = jaxseg.evaluate(synthetic_model, test)
    assert evaluation.coco == coco.scores()
    assert all(result.smoothed is None for result in evaluation.results)  # not kept after
    assert evaluation.to_json()["coco"]["ap"] == evaluation.coco.ap


@pytest.mark.slow
def test_segment_and_convert_write_coco_files_that_match(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    data = write_generic_dataset(synthetic_frames, tmp_path / "data")
    model = tmp_path / "model.json"
    jaxseg.save_model(synthetic_model, model)
    results, truth = tmp_path / "results.json", tmp_path / "truth.json"
    segment = ["-q", "segment", str(model), str(data), "--frames", "6-11", "-o"]
    assert main([*segment, str(tmp_path / "seg"), "--coco", str(results)]) == 0
    assert main(["-q", "convert", str(data), str(truth), "--to", "coco", "--frames", "6-11"]) == 0
    assert main([*segment, str(tmp_path / "again"), "--coco", str(results)]) == 2  # not new
    assert main([*segment, str(tmp_path / "seg"), "--coco", str(results), "--resume"]) == 2
    assert "drop --resume or --coco" in capsys.readouterr().err
    evaluation = tmp_path / "scores.json"
    assert main(["-q", "evaluate", str(model), str(data), "--frames", "6-11"]) == 0
    assert "COCO mask AP" in capsys.readouterr().out
    assert (
        main(
            ["-q", "evaluate", str(model), str(data), "--frames", "6-11", "--json", str(evaluation)]
        )
        == 0
    )
    with contextlib.redirect_stdout(io.StringIO()):
        coco = COCO(str(truth))
        found = coco.loadRes(str(results))
        check = COCOeval(coco, found, iouType="segm")
        check.evaluate()
        check.accumulate()
        check.summarize()
    names = [image["file_name"] for image in coco.dataset["images"]]
    assert names == [f"frames/{frame.name}/color.png" for frame in synthetic_frames[6:]]
    assert all((data / name).is_file() for name in names)  # the image's real file
    assert json.loads(evaluation.read_text())["coco"]["ap"] == pytest.approx(check.stats[0])


def test_an_object_only_the_labels_name_gets_the_next_category(synthetic_frames):
    frame = synthetic_frames[0]
    visible = [name for name, mask in frame.masks.items() if mask.any()]
    coco = CocoCollector([visible[0]], {frame.name: 7})
    coco.add_truth(frame)
    assert len(visible) > 1 and coco.categories == visible  # in the labels' order
    assert {entry["image_id"] for entry in coco.truth} == {7}
    assert [c["id"] for c in coco.ground_truth()["categories"]] == list(range(1, len(visible) + 1))


@pytest.mark.real_data
def test_a_scenes_file_names_are_its_colour_images():
    from .conftest import BIN_B, shared_path

    scene = jaxseg.open_dataset(shared_path(BIN_B))
    coco = CocoCollector.for_dataset(scene)
    coco.add_truth(scene[0])
    (image,) = coco.ground_truth()["images"]
    assert image["file_name"] == "frame-000000.color.png"
    assert (shared_path(BIN_B) / image["file_name"]).is_file()
