"""Overlays that explain themselves (jaxseg.viz.overlay): colours fixed by the model's object list,
dashed ground truth, a legend with the frame's scores, error maps; segment's posteriors file."""

import io
import json

import numpy as np
import pytest

import jaxseg
from jaxseg.cli import main
from jaxseg.io import write_generic_dataset
from jaxseg.runs import records
from jaxseg.viz.overlay import (
    CORRECT,
    FALSE_NEGATIVE,
    FALSE_POSITIVE,
    PANEL,
    error_counts,
    error_image,
    legend_lines,
    object_colors,
    overlay_image,
)


def _square(shape, top, left, size):
    mask = np.zeros(shape, bool)
    mask[top : top + size, left : left + size] = True
    return mask


def test_an_object_has_its_colour_from_the_model_list_in_every_frame():
    colors = object_colors(["shelf", "a", "b", "c"])
    color = np.zeros((40, 40, 3), np.uint8)
    only_c = overlay_image(color, {"c": _square((40, 40), 5, 5, 20)}, colors=colors, alpha=1)
    assert tuple(only_c[9, 21]) == colors["c"]  # not the first palette colour
    assert colors["c"] != object_colors(["c"])["c"]


def test_ground_truth_is_dashed_in_the_object_colour_and_white():
    color = np.zeros((60, 60, 3), np.uint8)
    segments = {"a": np.zeros((60, 60), bool)}
    truth = {"a": _square((60, 60), 10, 10, 30)}
    picture = overlay_image(color, segments, truth, colors={"a": (255, 0, 0)})
    edge = picture[10, 10:40]
    assert {tuple(p) for p in edge} == {(255, 0, 0), (255, 255, 255)}  # both, alternating
    assert tuple(picture[25, 25]) == (0, 0, 0)  # inside untouched


def test_the_legend_names_colours_scores_and_the_truth():
    shape = (120, 160)
    color = np.full((*shape, 3), 90, np.uint8)
    segments = {"shelf": np.zeros(shape, bool), "a": _square(shape, 10, 10, 40)}
    truth = {"a": _square(shape, 10, 10, 20), "b": np.zeros(shape, bool)}
    lines = legend_lines(segments, truth, {"a": (1, 2, 3)})
    texts = [text for text, _ in lines]
    assert texts[0] == "frame F0.5 0.294" and texts[1] == "  P 0.250  R 1.000"
    assert ("a", (1, 2, 3)) in lines and "dashed line: ground truth" in texts
    assert any("1600 px, truth 400" in text for text in texts)
    picture = overlay_image(color, segments, truth, legend=True)
    assert picture.shape[0] == shape[0] and picture.shape[1] > shape[1]
    panel = picture[:, shape[1] :]
    assert (panel == PANEL).all(axis=2).mean() > 0.5 and (panel != PANEL).any()  # text drawn
    without = legend_lines(segments, None, {"a": (1, 2, 3)})
    assert not any("F0.5" in text or "truth" in text for text, _ in without)


def test_the_error_map_marks_correct_false_positive_and_false_negative_pixels():
    shape = (40, 40)
    color = np.full((*shape, 3), 200, np.uint8)
    segment, true = _square(shape, 0, 0, 20), _square(shape, 10, 10, 20)
    picture = error_image(color, {"shelf": ~segment, "a": segment}, {"a": true})
    assert tuple(picture[15, 15]) == CORRECT
    assert tuple(picture[2, 2]) == FALSE_POSITIVE
    assert tuple(picture[25, 25]) == FALSE_NEGATIVE
    assert tuple(picture[38, 2]) == (100, 100, 100)  # neither: the dimmed grey image
    assert error_counts({"a": segment}, {"a": true}) == (100, 300, 300)


@pytest.mark.slow
def test_segment_writes_posteriors_and_error_maps_and_the_masks_stay(
    tmp_path, synthetic_frames, synthetic_model
):
    data = write_generic_dataset(synthetic_frames[6:7], tmp_path / "data")
    model = tmp_path / "model.json"
    jaxseg.save_model(synthetic_model, model)
    segment = ["-q", "segment", str(model), str(data), "-o"]
    assert main([*segment, str(tmp_path / "plain")]) == 0
    assert main([*segment, str(tmp_path / "rich"), "--posteriors", "--error-map"]) == 0
    frame = synthetic_frames[6]
    plain, rich = tmp_path / "plain" / frame.name, tmp_path / "rich" / frame.name
    names = ["shelf", *frame.candidates]
    for name in names:
        assert (plain / f"{name}.png").read_bytes() == (rich / f"{name}.png").read_bytes()
    record = json.loads((rich / records.FRAME_SETTINGS).read_text())
    assert records.POSTERIORS in record["files"]
    assert records.recorded_files(record) == record["files"]
    with np.load(io.BytesIO((rich / records.POSTERIORS).read_bytes())) as stored:
        assert sorted(stored.files) == sorted(names)
        planes = {name: stored[name] / records.POSTERIOR_SCALE for name in names}
    assert all(
        plane.dtype == np.float64 and plane.shape == frame.color.shape[:2]
        for plane in planes.values()
    )
    total = sum(planes.values())
    assert np.allclose(total, 1, atol=1e-3)  # probabilities: they sum to one at every pixel
    segmenter = jaxseg.Segmenter(synthetic_model, keep_posteriors=True)
    features = jaxseg.compute_features(frame)
    (result,) = segmenter.segment([features], [frame.candidates])
    top, left, bottom, right = features.crop
    for slot, name in enumerate(names):
        inside = planes[name][top:bottom, left:right]
        assert np.abs(inside - np.clip(result.smoothed[slot], 0, 1)).max() <= 1 / 65535
    assert (rich / "overlay.png").stat().st_size > (plain / "overlay.png").stat().st_size
