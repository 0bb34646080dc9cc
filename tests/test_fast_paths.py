"""The fast host paths equal their plain versions exactly: crop-only features, the windowed
greedy blur, the REFLECT_101 padding, the slot-by-slot labelling, the segmentation's finer
canvases, the overlay's drawing on bounding boxes, the depth tables and the RGB decoding."""

from __future__ import annotations

import hashlib

import cv2
import numpy as np
import pytest

import jaxseg
from jaxseg import features as F
from jaxseg.core.blur import RADIUS, reflect_pad
from jaxseg.files import read_image, read_rgb
from jaxseg.io.generic.read import millimetres_to_metres, read_depth
from jaxseg.io.mit import decode_depth, label_values, rotated_depth
from jaxseg.pipeline import CANVAS_STEP, SEGMENT_CANVAS_STEP, blur_nonzero
from jaxseg.runs.segmenting import chunk_bounds
from jaxseg.segments.shapes import label_pixels
from jaxseg.viz import overlay

from . import reference
from .conftest import BIN_B, PENCILCUP


@pytest.mark.slow
def test_features_equal_the_whole_frame_transcription(bin_b):
    for index in (0, 5, 9, 14):
        frame = bin_b[index]
        fast = F.compute_features(frame)
        codes, crop = reference.features_whole_frame(frame)
        assert fast.crop == crop
        assert fast.codes.dtype == codes.dtype == np.int16
        np.testing.assert_array_equal(fast.codes, codes)


@pytest.mark.parametrize("seed", range(3))
def test_blur_nonzero_equals_the_whole_blur(seed):
    rng = np.random.default_rng(seed)
    sigma = float(rng.uniform(2, 6))
    for _ in range(20):
        height, width = rng.integers(100, 480), rng.integers(100, 640)
        image = np.zeros((height, width), np.float32)
        top, left = rng.integers(0, height - 5), rng.integers(0, width - 5)
        bottom, right = top + rng.integers(1, 200), left + rng.integers(1, 300)
        patch = image[top:bottom, left:right]
        patch[...] = rng.random(patch.shape) * (rng.random(patch.shape) > 0.3)
        whole = cv2.GaussianBlur(image, (2 * RADIUS + 1,) * 2, sigma, borderType=4)
        np.testing.assert_array_equal(blur_nonzero(image, sigma), whole)
    assert not blur_nonzero(np.zeros((50, 60), np.float32), sigma).any()


def test_reflect_pad_equals_numpy_reflect():
    rng = np.random.default_rng(2)
    for dtype in (np.int32, np.uint8, bool, np.float32, np.int64):
        for _ in range(30):
            height, width = rng.integers(1, 40, 2)
            canvas = (height + rng.integers(0, 60), width + rng.integers(0, 60))
            image = rng.integers(0, 3, (2, height, width)).astype(dtype)
            expected = image
            for axis, target in zip((-2, -1), canvas):
                size = expected.shape[axis]
                widths = [(0, 0)] * 3
                widths[axis] = (RADIUS, target - size + RADIUS)
                expected = np.pad(expected, widths, mode="reflect" if size > 1 else "edge")
            padded = reflect_pad(image, RADIUS, canvas)
            assert padded.dtype == image.dtype
            np.testing.assert_array_equal(padded, expected)


def test_label_pixels_is_argmax():
    rng = np.random.default_rng(3)
    scores = rng.integers(0, 4, (5, 30, 40)).astype(np.float32)  # many ties
    mask = rng.random((30, 40)) > 0.2
    expected = np.where(mask, np.argmax(scores, axis=0), 0)
    np.testing.assert_array_equal(label_pixels(list(scores), mask), expected)


@pytest.mark.slow
def test_segmentation_canvases_give_the_same_posteriors(synthetic_prepared, synthetic_model):
    """The Segmenter's finer canvases hold the crop's values of the learning's canvases."""
    segmenter = jaxseg.Segmenter(synthetic_model)
    features = synthetic_prepared.features[:1]
    candidates = [frame.candidates for frame in synthetic_prepared.frames[:1]]
    fine = list(segmenter.posteriors(features, candidates))
    assert segmenter.canvas_step == SEGMENT_CANVAS_STEP < CANVAS_STEP
    segmenter.canvas_step = CANVAS_STEP
    coarse = list(segmenter.posteriors(features, candidates))
    for (_, p1, s1), (_, p2, s2) in zip(fine, coarse):
        np.testing.assert_array_equal(p1, p2)
        np.testing.assert_array_equal(s1, s2)


def test_joint_codes_follow_their_formula():
    from jaxseg.core.posterior import HEIGHT2D_OFFSET, HEIGHT3D_CODES
    from jaxseg.features import FEATURES, N_BINS, FeatureImages
    from jaxseg.pipeline import joint_codes

    rng = np.random.default_rng(4)
    codes = np.stack([rng.integers(-1, N_BINS[n], (30, 40)) for n in FEATURES]).astype(np.int16)
    features = FeatureImages(codes, np.ones((30, 40), bool), (0, 0, 30, 40), (30, 40))
    color, edge, miss3d, dist2shelf, height3d, height2d = codes.astype(np.int64) + 1
    shape3d = dist2shelf * HEIGHT3D_CODES + height3d
    appearance, geometry = joint_codes(features)
    assert appearance.dtype == geometry.dtype == np.int32
    np.testing.assert_array_equal(appearance, color * 9 + edge * 3 + miss3d)
    np.testing.assert_array_equal(
        geometry, np.where(shape3d > 0, shape3d, HEIGHT2D_OFFSET + height2d)
    )


def test_chunks_grow_from_one_frame_and_cover_every_frame_once():
    assert chunk_bounds(0, 32) == []
    for count in (1, 2, 5, 31, 32, 33, 100, 500):
        for size in (1, 2, 7, 32):
            bounds = chunk_bounds(count, size)
            assert [start for start, _ in bounds] == [0] + [stop for _, stop in bounds[:-1]]
            assert bounds[-1][1] == count
            sizes = [stop - start for start, stop in bounds]
            doubling = [min(2**k, size) for k in range(len(sizes))]
            assert sizes[:-1] == doubling[:-1] and 0 < sizes[-1] <= doubling[-1]


def _blobs(rng, shape, count, overlap=False):
    """Random rectangles and discs, some at the image's edges, as bool masks."""
    masks, taken = [], np.zeros(shape, bool)
    for _ in range(count):
        mask = np.zeros(shape, np.uint8)
        y, x = rng.integers(-10, shape[0]), rng.integers(-10, shape[1])
        if rng.random() < 0.5:
            cv2.rectangle(mask, (int(x), int(y)), (int(x) + 60, int(y) + 40), 1, -1)
        else:
            cv2.circle(mask, (int(x), int(y)), int(rng.integers(3, 50)), 1, -1)
        mask = mask.astype(bool) & (rng.random(shape) > 0.05)  # holes and specks
        masks.append(mask if overlap else mask & ~taken)
        taken |= mask
    return masks


def _plain_tint(color, masks, rgbs, alpha):
    picture = color.astype(np.float32)
    for mask, rgb in zip(masks, rgbs):
        picture[mask] = (1 - alpha) * picture[mask] + alpha * np.array(rgb, np.float32)
    return picture.astype(np.uint8)


def _overlay_cases(bin_b):
    rng = np.random.default_rng(6)
    for index in (0, 9):
        frame = bin_b[index]
        masks = [frame.masks[name] for name in frame.candidates]
        yield frame.color, masks
    color = rng.integers(0, 256, (120, 160, 3)).astype(np.uint8)
    for overlap in (False, True):
        for _ in range(10):
            yield color, _blobs(rng, color.shape[:2], 4, overlap)


@pytest.mark.slow
def test_tinting_on_bounding_boxes_equals_blending_the_float_image(bin_b):
    for color, masks in _overlay_cases(bin_b):
        rgbs = [overlay.object_color(k) for k in range(len(masks))]
        for alpha in (0.45, 0.3, np.float64(0.7), 1.0):
            expected = _plain_tint(color, masks, rgbs, alpha)
            np.testing.assert_array_equal(overlay.tinted(color, masks, rgbs, alpha), expected)


@pytest.mark.slow
def test_contours_and_centres_on_bounding_boxes_equal_the_whole_frames(bin_b):
    for _, masks in _overlay_cases(bin_b):
        for mask in masks:
            box = overlay.mask_box(mask)
            assert (box is None) == (not mask.any())
            for mode, method in (
                (cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE),
                (cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE),
            ):
                whole, _ = cv2.findContours(mask.astype(np.uint8), mode, method)
                windowed = overlay._contours(mask, box, mode, method)
                assert len(windowed) == len(whole)
                for a, b in zip(windowed, whole):
                    np.testing.assert_array_equal(a, b)
            if box is not None:
                rows, columns = np.nonzero(mask)
                assert overlay.mask_centre(mask, box) == (rows.mean(), columns.mean())


def _plain_dashes(picture, contours, rgb):
    height, width = picture.shape[:2]
    for contour in contours:
        points = contour[:, 0, :]
        white = (np.arange(len(points)) // overlay.DASH) % 2 == 1
        for dx, dy in overlay.DASH_OFFSETS:
            x = np.clip(points[:, 0] + dx, 0, width - 1)
            y = np.clip(points[:, 1] + dy, 0, height - 1)
            picture[y[~white], x[~white]] = rgb
            picture[y[white], x[white]] = (255, 255, 255)


@pytest.mark.slow
def test_dashed_outlines_drawn_at_once_equal_drawing_them_one_by_one(bin_b):
    rng = np.random.default_rng(9)
    for color, masks in _overlay_cases(bin_b):
        for mask in masks:
            contours, _ = cv2.findContours(
                mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE
            )
            rgb = tuple(int(v) for v in rng.integers(0, 255, 3))
            expected, drawn = color.copy(), color.copy()
            _plain_dashes(expected, contours, rgb)
            overlay._dashed_outline(drawn, mask, rgb)
            np.testing.assert_array_equal(drawn, expected)


def test_depth_tables_equal_their_formulas(tmp_path):
    every = np.arange(2**16, dtype=np.uint16).reshape(256, 256)
    for table, formula in ((decode_depth(every), rotated_depth(every)),):
        np.testing.assert_array_equal(table.view(np.uint32), formula.view(np.uint32))
    path = tmp_path / "depth.png"
    cv2.imwrite(str(path), every)
    expected = millimetres_to_metres(every)
    np.testing.assert_array_equal(read_depth(path).view(np.uint32), expected.view(np.uint32))


def test_label_values_are_the_unique_values():
    rng = np.random.default_rng(7)
    for dtype, high in ((np.uint8, 256), (np.uint16, 2**16), (np.int32, 50)):
        labels = (rng.integers(0, high, (40, 50)) // 6 * 6).astype(dtype)
        assert label_values(labels) == np.unique(labels).tolist()
        assert label_values(labels[::2, 1:]) == np.unique(labels[::2, 1:]).tolist()


def test_rgb_decoding_equals_bgr_swapped(tmp_path, bin_b):
    rng = np.random.default_rng(8)
    images = {
        "rgb8.png": rng.integers(0, 256, (30, 40, 3)).astype(np.uint8),
        "rgb16.png": rng.integers(0, 2**16, (30, 40, 3)).astype(np.uint16),
        "grey.png": rng.integers(0, 256, (30, 40)).astype(np.uint8),
        "rgba.png": rng.integers(0, 256, (30, 40, 4)).astype(np.uint8),
        "rgb.jpg": rng.integers(0, 256, (30, 40, 3)).astype(np.uint8),
    }
    paths = [bin_b.path / f"{bin_b.frame_names[0]}.color.png"]
    for name, image in images.items():
        paths.append(tmp_path / name)
        assert cv2.imwrite(str(paths[-1]), image)
    for path in paths:
        bgr = read_image(path, cv2.IMREAD_COLOR)
        np.testing.assert_array_equal(read_rgb(path), cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))


# ---------------------------------------------------------------- the fast dense path

TOLERANCE_IOU, TOLERANCE_F05 = 0.995, 0.002  # docs/performance.md#the-fast-dense-path
EXACT_MASKS_748D0AA = {  # sha256 of every frame's masks (fit on 0-7, all 15 frames segmented)
    BIN_B: "76260e0edf6d68d8d9ee4eb7f376bdbe87c63326f4380d91f98999a7ca6a55d8",
    PENCILCUP: "bbff15b77837b1c294ec104ede8794c6ebddc33479d2db9b17754799e25ea60e",
}


def masks_digest(results) -> str:
    """One sha256 over every frame's full-frame masks, objects in name order (as computed at
    commit 748d0aa for ``EXACT_MASKS_748D0AA``)."""
    digest = hashlib.sha256()
    for result in results:
        masks = result.full_masks()
        for name in sorted(masks):
            digest.update(name.encode())
            digest.update(np.packbits(masks[name]).tobytes())
    return digest.hexdigest()


def both_paths(model, prepared):
    candidates = [frame.candidates for frame in prepared.frames]
    return {
        path: jaxseg.Segmenter(model, jaxseg.SegmentConfig(dense=path)).segment(
            prepared.features, candidates
        )
        for path in ("fast", "exact")
    }


def f05(frames, results, indices) -> float:
    pairs = [
        jaxseg.score_pair(frames[i].name, name, results[i].full_masks()[name], truth)
        for i in indices
        for name, truth in frames[i].masks.items()
        if name != "shelf" and truth.any()
    ]
    return jaxseg.summarize(pairs).f05


def assert_within_tolerance(prepared, results, test_sets) -> None:
    """Per (frame, object) IoU of the fast masks against the exact ones >= TOLERANCE_IOU, and
    F0.5 within TOLERANCE_F05 on each set of frames."""
    for exact, fast in zip(results["exact"], results["fast"], strict=True):
        for name in exact.segments:
            a, b = exact.segments[name], fast.segments[name]
            union = np.count_nonzero(a | b)
            iou = 1.0 if union == 0 else np.count_nonzero(a & b) / union
            assert iou >= TOLERANCE_IOU, (name, iou)
    for indices in test_sets:
        scores = [f05(prepared.frames, results[path], indices) for path in ("fast", "exact")]
        assert abs(scores[0] - scores[1]) <= TOLERANCE_F05, scores


def real_scene_check(prepared, name) -> None:
    model = jaxseg.fit_model(prepared.frames[:8], prepared.features[:8])
    results = both_paths(model, prepared)
    assert masks_digest(results["exact"]) == EXACT_MASKS_748D0AA[name]
    assert_within_tolerance(prepared, results, [range(8, 15), range(15)])


@pytest.mark.slow
def test_fast_dense_path_on_bin_b_within_tolerance_and_exact_path_unchanged(bin_b_prepared):
    real_scene_check(bin_b_prepared, BIN_B)


@pytest.mark.slow
def test_fast_dense_path_on_pencilcup_within_tolerance_and_exact_path_unchanged(pencilcup):
    prepared = jaxseg.prepare([pencilcup[index] for index in range(len(pencilcup))])
    real_scene_check(prepared, PENCILCUP)


@pytest.mark.slow
def test_fast_dense_path_on_synthetic_frames_within_tolerance(synthetic_prepared, synthetic_model):
    """On the test frames 6-11 (the model is fitted on 0-5): their canvases are the ones the
    other segmentation tests compile."""
    test = synthetic_prepared._replace(
        frames=synthetic_prepared.frames[6:], features=synthetic_prepared.features[6:]
    )
    results = both_paths(synthetic_model, test)
    assert_within_tolerance(test, results, [range(6)])
    fast = [r.segments for r in results["fast"]]
    assert fast != [] and all(r.keys() == e.segments.keys() for r, e in zip(fast, results["exact"]))


def test_the_dense_path_is_a_checked_setting_and_exact_selects_it():
    from jaxseg.cli.parser import build_parser
    from jaxseg.cli.variants import segment_config

    with pytest.raises(jaxseg.JaxsegError, match="dense path"):
        jaxseg.SegmentConfig(dense="quick").check()
    assert jaxseg.SegmentConfig().dense == "fast"
    parser = build_parser()
    for command in ("segment", "evaluate"):
        base = [command, "m", "data"] + (["-o", "out"] if command == "segment" else [])
        assert segment_config(parser.parse_args(base)).dense == "fast"
        assert segment_config(parser.parse_args([*base, "--exact"])).dense == "exact"
