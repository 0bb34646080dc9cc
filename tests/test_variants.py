"""Extra candidates, models with added objects, and the variant options of the command line
(jaxseg.cli.variants: from the options to the segmenter ``jaxseg.runs`` builds)."""

import dataclasses
import json
import os

import numpy as np
import pytest

from jaxseg import fit_model, open_dataset, prepare
from jaxseg.cli import main
from jaxseg.cli.parser import build_parser
from jaxseg.cli.variants import variant_segmenter, with_extra_candidates  # options -> library
from jaxseg.errors import DataError, JaxsegError
from jaxseg.runs import recorded_data
from jaxseg.variants.extras import add_extra_candidates, with_objects
from jaxseg.variants.forest import ForestSegmenter

from .conftest import BIN_B, shared_path

KNOWN = tuple(f"object_{i}" for i in range(12))


def test_extra_candidates_are_added_seeded_and_nested(synthetic_frames):
    frames = synthetic_frames[:4]
    three = add_extra_candidates(frames, KNOWN, 3, seed=7)
    again = add_extra_candidates(frames, KNOWN, 3, seed=7)
    five = add_extra_candidates(frames, KNOWN, 5, seed=7)
    other = add_extra_candidates(frames, KNOWN, 3, seed=8)
    for frame, a, b, c, d in zip(frames, three, again, five, other):
        n = len(frame.candidates)
        assert a.candidates[:n] == frame.candidates and len(a.candidates) == n + 3
        assert set(a.candidates[n:]) <= set(KNOWN) and len(set(a.candidates)) == n + 3
        assert a.candidates == b.candidates and c.candidates[: n + 3] == a.candidates
        assert a.masks.keys() == frame.masks.keys()
    assert any(a.candidates != d.candidates for a, d in zip(three, other))
    assert add_extra_candidates(frames, KNOWN, 0)[0].candidates == frames[0].candidates
    with pytest.raises(DataError, match="only 12 known objects"):
        add_extra_candidates(frames, KNOWN, 13)


def test_with_objects_keeps_the_model_and_adds_rows(synthetic_prepared):
    frames, features = synthetic_prepared.frames, synthetic_prepared.features
    small = fit_model(frames[:2], features[:2])
    large = fit_model(frames, features)
    merged = with_objects(small, large)
    assert merged.objects[: len(small.objects)] == small.objects
    assert set(merged.objects) == set(large.objects)
    np.testing.assert_array_equal(merged.counts[: len(small.objects)], small.counts)
    for name in merged.objects[len(small.objects) :]:
        row = large.objects.index(name)
        np.testing.assert_array_equal(merged.counts[merged.objects.index(name)], large.counts[row])
        assert merged.sizes[name] == large.sizes[name]


def test_variant_options_reach_the_segmenter(synthetic_prepared, synthetic_model):
    args = build_parser().parse_args(
        [
            "evaluate",
            "model.json",
            "data",
            "--labelling",
            "graph_cut_depth",
            "--selection",
            "largest",
            "--no-shrink",
            "--features",
            "color,height3d",
            "--extra-candidates",
            "1",
            "--seed",
            "4",
        ]
    )
    prepared = synthetic_prepared._replace(
        frames=synthetic_prepared.frames[6:8], features=synthetic_prepared.features[6:8]
    )
    segmenter = variant_segmenter(args, synthetic_model)
    extended = with_extra_candidates(args, synthetic_model, prepared, [0, 1])
    config = segmenter.config
    assert (config.labelling, config.selection) == ("graph_cut_depth", "largest")
    assert config.convex and not config.shrink and config.greedy
    assert segmenter.model.features == ("color", "height3d")
    for before, after in zip(prepared.frames, extended.frames):
        assert len(after.candidates) == len(before.candidates) + 1
    expected = add_extra_candidates(prepared.frames, synthetic_model.objects, 1, seed=4)
    assert [f.candidates for f in extended.frames] == [f.candidates for f in expected]
    args.posterior = "forest"
    with pytest.raises(JaxsegError, match="pass --forest-train"):
        variant_segmenter(args, synthetic_model)
    args.forest_train = "data:"
    with pytest.raises(JaxsegError, match="--forest-train 'data:' names no frames after the"):
        variant_segmenter(args, synthetic_model)
    args.forest_train = None
    moved = dataclasses.replace(synthetic_model, info={"data": "no-such-data-set-here"})
    with pytest.raises(JaxsegError, match="fitted on 'no-such-data-set-here'.*--forest-train"):
        variant_segmenter(args, moved)


@pytest.mark.real_data
@pytest.mark.slow
@pytest.mark.usefixtures("pymaxflow", "sklearn")
def test_forest_and_depth_cut_from_the_command_line(tmp_path, capsys, monkeypatch):
    """A forest trained on the model's recorded data and a depth-edge cut, end to end; the
    cut's post-processing (shrinking, greedy relabelling) is tested in test_graphcut.py."""
    data = str(shared_path(BIN_B).resolve())
    model = tmp_path / "model.json"
    typed = os.path.relpath(data)  # the forest finds it again from another folder
    assert main(["-q", "fit", typed, "--frames", "0-1", "-o", str(model)]) == 0
    info = json.loads(model.read_text())["info"]
    assert (info["data"], info["data_path"]) == (typed, data)
    assert recorded_data(info) == data
    monkeypatch.chdir(tmp_path)
    report = tmp_path / "scores.json"
    argv = ["-q", "evaluate", str(model), data, "--frames", "8", "--json", str(report)]
    variant = ["--posterior", "forest", "--forest-trees", "5", "--labelling", "graph_cut_depth"]
    variant += ["--no-shrink", "--no-greedy"]  # each shrinking step re-cuts a 640 x 480 frame
    assert main(argv + variant) == 0
    scores = json.loads(report.read_text())
    assert scores["n_pairs"] == 4 and 0 < scores["recall"] <= 1
    assert main(argv + ["--force", "--extra-candidates", "1"]) == 2
    assert "only 0 known objects" in capsys.readouterr().err
    assert main(argv + ["--force", "--features", "colour"]) == 2
    assert "unknown feature 'colour'" in capsys.readouterr().err


@pytest.mark.real_data
@pytest.mark.slow
def test_forest_segmenter_is_built_for_forest_posteriors(tmp_path, capsys):
    data = str(shared_path(BIN_B))
    args = build_parser().parse_args(
        ["evaluate", "m.json", data, "--posterior", "raw_forest", "--forest-train", f"{data}:0"]
    )
    frame = open_dataset(data)[0]
    prepared = prepare([frame])
    model = fit_model(prepared.frames, prepared.features)
    segmenter = variant_segmenter(args, model, ["frame-000008"])
    assert isinstance(segmenter, ForestSegmenter) and segmenter.forests.kind == "raw"
    assert len(segmenter.forests.samples) == 5
    assert "warning" not in capsys.readouterr().err
    variant_segmenter(args, model, [frame.name, "frame-000008"])  # tested on its training frame
    assert (
        "warning: the forest is trained on 1 frame it segments (frame-000000): they are not "
        "held out" in capsys.readouterr().err
    )


def test_extra_candidates_drawn_in_chunks_or_in_part_equal_those_drawn_whole(synthetic_frames):
    known = sorted({name for frame in synthetic_frames for name in frame.candidates})
    whole = add_extra_candidates(synthetic_frames[:5], known, 1, seed=7)
    chunks = add_extra_candidates(synthetic_frames[:2], known, 1, seed=7)
    chunks += add_extra_candidates(synthetic_frames[2:5], known, 1, seed=7, positions=[2, 3, 4])
    assert [f.candidates for f in chunks] == [f.candidates for f in whole]
    shifted = add_extra_candidates(synthetic_frames[2:5], known, 1, seed=7)
    assert [f.candidates for f in shifted] != [f.candidates for f in whole[2:]]
    part = add_extra_candidates(
        [synthetic_frames[1], synthetic_frames[4]], known, 1, seed=7, positions=[1, 4]
    )
    assert [f.candidates for f in part] == [whole[1].candidates, whole[4].candidates]
    with pytest.raises(DataError, match="1 positions given for 2 frames"):
        add_extra_candidates(synthetic_frames[:2], known, 1, positions=[3])
