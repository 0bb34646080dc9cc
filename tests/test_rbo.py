"""The RBO 2015 and 2016 readers on their real samples, the safe unpickler, damaged folders."""

import os
import pickle
import shutil

import cv2
import numpy as np
import pytest

from jaxseg import DataError, compute_features, open_dataset
from jaxseg.features import FEATURES, NO_VALUE, dist2shelf_code, height_code
from jaxseg.files import read_mask
from jaxseg.frame import SHELF, Frame
from jaxseg.io.rbo import load_pickle
from jaxseg.model import training_masks

from .conftest import shared_path

RBO2016 = "rbo-apc2016-sample"
RBO2015 = "rbo-apc2015-sample"
FRAME2015 = "2015-05-06_15-13-27-911687_bin_A"


def codes(features, name):
    return features.codes[FEATURES.index(name)]


@pytest.mark.real_data
def test_rbo2016_sample_loads_its_precomputed_3d_images():
    path = shared_path(RBO2016)
    dataset = open_dataset(path)
    assert dataset.format == "rbo2016" and len(dataset) == 1 and dataset.shelf_report is None
    with pytest.raises(DataError, match="RBO frames carry no poses, so their shelf cannot be"):
        open_dataset(path, refine_shelf=True)
    assert len(dataset.notes) == 1 and "height3D is nearly uninformative" in dataset.notes[0]
    frame = dataset[0]
    assert frame.candidates == (
        "barkely_hide_bones",
        "easter_turtle_sippy_cup",
        "laugh_out_loud_joke_book",
    )
    assert dataset.frame_candidates(0) == frame.candidates
    assert frame.fully_labelled and frame.shelf_mask is None and frame.depth is None
    assert all(mask.sum() > 5000 for mask in frame.masks.values())
    assert frame.bin_mask.sum() == 63756  # the 8-bit P5 ".pbm"
    raw = load_pickle(path / f"{frame.name}.pkl")
    stored = np.asarray(raw["height3D_image"], np.float32)
    height = frame.precomputed["height3d"]
    np.testing.assert_array_equal(np.isfinite(height), stored > 0)  # "has 3D" = height3D > 0
    np.testing.assert_allclose(height[stored > 0], stored[stored > 0] / 510 - 0.04, atol=1e-6)
    distance = frame.precomputed["dist2shelf"]
    assert np.nanmax(distance) == 50 and set(frame.precomputed) == {"dist2shelf", "height3d"}
    features = compute_features(frame)
    inside = features.bin_mask
    np.testing.assert_array_equal(
        codes(features, "miss3d"), (~np.isfinite(features.crop_image(height))).astype(np.int16)
    )
    assert 0.08 < (codes(features, "height3d")[inside] != NO_VALUE).mean() < 0.10  # 8.8 %
    assert np.all(codes(features, "height2d") == NO_VALUE)
    assert np.all(codes(features, "color") >= 0) and np.all(codes(features, "edge") >= 0)


@pytest.mark.real_data
def test_rbo2015_sample_loads_colour_only_and_says_so():
    dataset = open_dataset(shared_path(RBO2015))
    assert dataset.format == "rbo2015"
    assert len(dataset.notes) == 1 and "colour features only" in dataset.notes[0]
    frame = dataset[0]
    assert len(frame.candidates) == 5 and frame.fully_labelled
    assert dataset.frame_candidates(0) == frame.candidates  # from the mask files' names
    assert frame.masks["champion_copper_plus_spark_plug"].sum() == 0  # empty: not in view
    assert frame.masks["oreo_mega_stuf"].sum() == 6253  # a 1-bit P4 file
    assert frame.shelf_mask is None  # its X_shelf.pbm is empty
    assert frame.depth is None and frame.precomputed == {}
    features = compute_features(frame)
    assert np.all(features.codes[2:] == NO_VALUE) and np.all(features.codes[:2] >= 0)
    shelf = training_masks(frame, features)[SHELF]
    objects = np.logical_or.reduce([features.crop_image(m) for m in frame.masks.values()])
    np.testing.assert_array_equal(shelf, features.bin_mask & ~objects)


def _copy_2015(tmp_path):
    folder = tmp_path / "rbo2015"
    folder.mkdir()
    for file in shared_path(RBO2015).glob(f"{FRAME2015}*"):
        shutil.copy(file, folder / file.name)
        (folder / file.name).chmod(0o644)
    return folder


@pytest.mark.real_data
def test_rbo2015_pickle_and_explicit_shelf_mask(tmp_path):
    folder = _copy_2015(tmp_path)
    rng = np.random.default_rng(0)

    def uniform(low, high):
        return rng.uniform(low, high, (480, 640)).astype(np.float32)

    has3d = rng.random((480, 640)) < 0.6
    depth = np.where(has3d, uniform(0.5, 1.0), np.float32(-1))
    data = {
        "objects": ["oreo_mega_stuf", "crayola_64_ct", "oreo_mega_stuf"],  # a repeated object
        "has3D_image": has3d,
        "depth_image": depth,
        "dist2shelf_image": uniform(0, 150),
        "height3D_image": uniform(-0.2, 0.5),
        "height2D_image": uniform(-0.2, 0.5),
    }
    (folder / f"{FRAME2015}.pkl").write_bytes(pickle.dumps(data, protocol=2))
    shelf = np.zeros((480, 640), np.uint8)
    shelf[200:260, 300:400] = 255
    cv2.imwrite(str(folder / f"{FRAME2015}_shelf.pbm"), shelf)
    dataset = open_dataset(folder)
    assert dataset.notes == ()
    frame = dataset[0]
    assert frame.candidates == dataset.frame_candidates(0) == ("oreo_mega_stuf", "crayola_64_ct")
    np.testing.assert_array_equal(np.isfinite(frame.depth), has3d)
    np.testing.assert_array_equal(frame.depth[has3d], depth[has3d])
    features = compute_features(frame)
    expected = {
        "dist2shelf": dist2shelf_code(np.where(has3d, data["dist2shelf_image"], np.nan)),
        "height3d": height_code(np.where(has3d, data["height3D_image"], np.nan)),
        "height2d": height_code(np.where(has3d, np.nan, data["height2D_image"])),
        "miss3d": (~has3d).astype(np.int16),
    }
    for name, image in expected.items():
        np.testing.assert_array_equal(codes(features, name), features.crop_image(image), name)
    masks = training_masks(frame, features)
    np.testing.assert_array_equal(
        masks[SHELF], features.crop_image(shelf > 0) & features.bin_mask
    )  # the explicit shelf mask, not bin minus objects


def test_safe_unpickler_refuses_code(tmp_path):
    marker = tmp_path / "pwned"

    class Exploit:
        def __reduce__(self):
            return os.system, (f"touch {marker}",)

    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"objects": ["a"], "x": Exploit()}, protocol=2))
    with pytest.raises(DataError, match=r"refusing to load (posix|os)\.system"):
        load_pickle(path)
    path.write_bytes(pickle.dumps(eval, protocol=2))
    with pytest.raises(DataError, match=r"refusing to load (builtins|__builtin__)\.eval"):
        load_pickle(path)
    assert not marker.exists()
    arrays = {"a": np.arange(6, dtype=np.float16).reshape(2, 3), "s": np.float32(2.5)}
    for protocol in (2, 5):  # what Python 3 writes; the RBO sample covers Python 2
        path.write_bytes(pickle.dumps(arrays, protocol=protocol))
        loaded = load_pickle(path)
        np.testing.assert_array_equal(loaded["a"], arrays["a"])
        assert loaded["a"].dtype == np.float16 and loaded["s"] == np.float32(2.5)


@pytest.mark.real_data
def test_damaged_rbo_folders_give_clear_errors(tmp_path):
    folder = _copy_2015(tmp_path)
    (folder / f"{FRAME2015}.pkl").write_bytes(b"\x80\x02}q\x00(")  # truncated
    with pytest.raises(DataError, match="not a readable pickle"):
        open_dataset(folder)[0]
    (folder / f"{FRAME2015}.pkl").write_bytes(pickle.dumps([1, 2], protocol=2))
    with pytest.raises(DataError, match="expected a dict with a list 'objects'"):
        open_dataset(folder)[0]
    (folder / f"{FRAME2015}.pkl").write_bytes(
        pickle.dumps({"objects": ["oreo_mega_stuf"], "has3D_image": np.ones((4, 4))}, protocol=2)
    )
    with pytest.raises(DataError, match="has3D_image is float64 \\(4, 4\\)"):
        open_dataset(folder)[0]
    (folder / f"{FRAME2015}.pkl").unlink()
    (folder / f"{FRAME2015}_oreo_mega_stuf.pbm").write_bytes(b"P5 640 480 255\n\x00")
    with pytest.raises(DataError, match="cannot decode image .*oreo_mega_stuf.pbm"):
        open_dataset(folder)[0]
    (folder / f"{FRAME2015}.jpg").write_bytes(b"")
    with pytest.raises(DataError, match="cannot decode image .*bin_A.jpg"):
        open_dataset(folder)[0]
    shutil.copy(shared_path(RBO2015) / f"{FRAME2015}.jpg", folder / "other_bin_B.jpg")
    with pytest.raises(DataError, match="missing file .*other_bin_B.pbm"):
        open_dataset(folder)[1]
    (folder / "other_bin_c.jpg").write_bytes(b"")
    with pytest.raises(DataError, match="mixes RBO 2015"):
        open_dataset(folder)
    (tmp_path / "photos").mkdir()
    (tmp_path / "photos" / "holiday.jpg").write_bytes(b"")
    with pytest.raises(DataError, match="unknown data set format; known formats: jaxseg generic"):
        open_dataset(tmp_path / "photos")


def test_read_mask_accepts_p4_and_p5(tmp_path):
    """White is the mask: in a 1-bit P4 file bit 0 (white), as in RBO's GIMP-written masks."""
    path = tmp_path / "m.pbm"
    path.write_bytes(b"P4\n# CREATOR: GIMP\n8 2\n\x81\x00")
    np.testing.assert_array_equal(read_mask(path)[0], [0, 1, 1, 1, 1, 1, 1, 0])
    path.write_bytes(b"P5 3 1 255\n\x00\xff\x07")
    np.testing.assert_array_equal(read_mask(path), [[False, True, True]])


def test_a_shelf_mask_must_match_the_frame():
    color = np.zeros((4, 5, 3), np.uint8)
    with pytest.raises(DataError, match="shelf mask has shape \\(4, 4\\)"):
        Frame("f", color, ("duck",), bin_mask=np.ones((4, 5)), shelf_mask=np.ones((4, 4)))
