"""The synthetic warehouse benchmark: determinism, splits, lighting regimes, object properties."""

import importlib.util

import cv2
import numpy as np
import pytest

from jaxseg.cli import main
from jaxseg.features import BLACK, compute_features
from jaxseg.synthetic import (
    BOX,
    Placement,
    benchmark,
    intrinsics_for,
    light_reaching,
    look_at,
    object_hit,
    object_parts,
    render,
)
from jaxseg.synthetic.benchmark import (
    CATALOGUE,
    LIGHTING,
    bin_orders,
    generate_benchmark,
    generate_split,
)

SMALL = (120, 160)
BY_NAME = {obj.name: obj for obj in CATALOGUE}
FRONT = look_at(np.array([-0.35, 0.0, 0.14]), np.array([0.25, 0.0, 0.05]))


@pytest.fixture(scope="module")
def small_benchmark():
    sizes = {"lab-train": len(CATALOGUE), "lab-test": 4, "venue-test": 4}
    return {
        split: list(frames)
        for split, frames in generate_benchmark(seed=2, frames_per_split=sizes, shape=SMALL).items()
    }


def alone(name, *, lighting=LIGHTING["lab"], x=0.2, shape=SMALL, others=()):
    """Render one catalogue object in front of the camera (plus ``others`` placements)."""
    placements = [Placement(BY_NAME[name], x, 0.0, 0.0), *others]
    rng = np.random.default_rng(0)
    return render(placements, FRONT, intrinsics_for(shape), rng, shape=shape, lighting=lighting)


def test_the_same_seed_gives_the_same_frames_and_another_seed_others():
    first = list(generate_split("venue-test", 2, seed=7, shape=SMALL))
    again = list(generate_split("venue-test", 2, seed=7, shape=SMALL))
    other = list(generate_split("venue-test", 2, seed=8, shape=SMALL))
    for a, b in zip(first, again):
        assert np.array_equal(a.color, b.color)
        assert np.array_equal(a.depth, b.depth, equal_nan=True)
        assert a.masks.keys() == b.masks.keys()
        assert all(np.array_equal(a.masks[k], b.masks[k]) for k in a.masks)
        assert np.array_equal(a.camera_pose, b.camera_pose) and a.bin_box == b.bin_box
    assert not any(np.array_equal(a.color, b.color) for a, b in zip(first, other))


@pytest.mark.slow
def test_splits_are_disjoint_and_lab_train_shows_every_object(small_benchmark):
    frames = [frame for split in small_benchmark.values() for frame in split]
    assert len({frame.name for frame in frames}) == len(frames)
    for i, a in enumerate(frames):
        assert not any(np.array_equal(a.color, b.color) for b in frames[i + 1 :])
    visible = {
        name for frame in small_benchmark["lab-train"] for name, m in frame.masks.items() if m.any()
    }
    assert visible == set(BY_NAME)
    assert all(1 <= len(frame.candidates) <= 4 for frame in frames)
    # the test splits fill other bins, arranged anew, with the same orders
    lab, venue = small_benchmark["lab-test"], small_benchmark["venue-test"]
    orders = [tuple(obj.name for obj in order) for order in bin_orders("test", 4, seed=2)]
    assert all(a.bin_box != b.bin_box for a, b in zip(lab, venue))
    assert all(set(f.candidates) <= set(o) for f, o in zip(lab + venue, orders + orders))
    assert sum(f.candidates == o for f, o in zip(lab + venue, orders + orders)) >= 7
    assert [f.candidates for f in small_benchmark["lab-train"][:4]] != orders  # its own orders


def test_split_sizes_are_checked():
    with pytest.raises(benchmark.JaxsegError, match="at least 25"):
        generate_benchmark(frames_per_split={"lab-train": 3, "lab-test": 1, "venue-test": 1})
    with pytest.raises(benchmark.JaxsegError, match="unknown split"):
        generate_benchmark(frames_per_split={"lab-train": 30, "sunny-test": 1})
    with pytest.raises(benchmark.JaxsegError, match="bad frames per split"):
        benchmark.parse_split_sizes("10,x")


def black_and_clipped(frames):
    """Fractions of bin pixels coded black, and with a channel at 255."""
    black = clipped = total = 0
    for frame in frames:
        features = compute_features(frame)
        inside = features.bin_mask
        black += np.sum(features.feature("color")[inside] == BLACK)
        clipped += np.sum(features.crop_image(frame.color)[inside].max(axis=1) == 255)
        total += inside.sum()
    return black / total, clipped / total


@pytest.mark.slow
def test_the_venue_light_saturates_and_blackens_far_more_pixels(small_benchmark):
    lab_black, lab_clipped = black_and_clipped(small_benchmark["lab-test"])
    venue_black, venue_clipped = black_and_clipped(small_benchmark["venue-test"])
    assert venue_black > 3 * lab_black and venue_black > 0.05
    assert venue_clipped > 5 * lab_clipped and venue_clipped > 0.01


def test_relit_scenes_keep_their_geometry_and_change_their_light():
    lab = list(generate_split("lab-test", 2, seed=4, shape=SMALL))
    relit = list(generate_split("lab-test", 2, seed=4, shape=SMALL, lighting="venue"))
    for a, b in zip(lab, relit):
        assert b.name == a.name.replace("lab-test", "lab-test-as-venue")
        assert a.candidates == b.candidates and a.bin_box == b.bin_box
        assert all(np.array_equal(a.masks[k], b.masks[k]) for k in a.masks)
        # the lamp only washes depth out
        assert not np.any(np.isfinite(b.depth) & ~np.isfinite(a.depth))
        both = np.isfinite(a.depth) & np.isfinite(b.depth)
        assert np.array_equal(a.depth[both], b.depth[both])
        assert np.mean(np.isfinite(a.depth) & ~np.isfinite(b.depth)) > 0.05
    assert black_and_clipped(relit)[0] > 3 * black_and_clipped(lab)[0]
    with pytest.raises(benchmark.JaxsegError, match="unknown lighting"):
        next(generate_split("lab-test", 1, lighting="sunset"))


def test_transparent_and_shiny_objects_have_no_depth_and_show_what_is_behind():
    for obj in CATALOGUE:
        if obj.no_depth:
            view = alone(obj.name)
            mask = view.labels == 1
            assert mask.sum() > 50 and np.all(np.isnan(view.depth[mask])), obj.name
    behind = Placement(BY_NAME["cheezit_big_original"], 0.3, 0.0, 0.0)
    bottle = alone("dr_browns_bottle_brush")
    in_front = alone("dr_browns_bottle_brush", others=[behind])
    overlap = (bottle.labels == 1) & (in_front.labels == 1)
    assert overlap.sum() > 50  # the bottle keeps its label in front of the box
    difference = np.abs(bottle.color.astype(int) - in_front.color.astype(int))[overlap]
    assert np.median(difference.max(axis=1)) > 20  # ... and its colour shows the box through it
    opaque = alone("cheezit_big_original")
    assert np.isfinite(opaque.depth[opaque.labels == 1]).mean() > 0.9


@pytest.mark.parametrize(
    "name",
    [
        "kong_air_dog_squeakair_tennis_ball",
        "highland_6539_self_stick_notes",
        "first_years_take_and_toss_straw_cup",
        "paper_mate_12_count_mirado_black_warrior",
    ],
)
def test_objects_of_loose_parts_have_masks_of_several_pieces(name):
    assert len(BY_NAME[name].parts) > 1
    mask = (alone(name, shape=(240, 320)).labels == 1).astype(np.uint8)
    count, _ = cv2.connectedComponents(mask, connectivity=8)
    assert count - 1 >= 2, name


def test_soft_objects_change_shape_between_instances():
    duck = BY_NAME["kong_duck_dog_toy"]
    areas = set()
    for variant, scale in enumerate([(1.0, 1.0, 1.0), (1.15, 0.85, 0.9), (0.85, 1.1, 1.15)]):
        placement = Placement(duck, 0.2, 0.0, 0.0, scale, variant)
        view = render(
            [placement], FRONT, intrinsics_for(SMALL), np.random.default_rng(0), shape=SMALL
        )
        areas.add(int((view.labels == 1).sum()))
    assert len(areas) == 3 and max(areas) > 1.1 * min(areas)


def test_bumpy_surfaces_are_hit_at_their_first_crossing():
    """Sphere tracing against a dense scan along each ray (1 mm steps)."""
    placement = Placement(BY_NAME["kong_duck_dog_toy"], 0.2, 0.0, 0.3, variant=5)
    (part,) = object_parts(placement)
    rng = np.random.default_rng(1)
    origin = np.array([-0.3, 0.0, 0.1])
    targets = part.centre + rng.uniform(-1, 1, (400, 3)) * part.half * 1.2
    rays = (targets - origin) / np.linalg.norm(targets - origin, axis=1)[:, None]
    t, _, _ = object_hit(origin, rays, placement)
    steps = np.arange(0.3, 0.8, 0.001)
    points = origin + steps[None, :, None] * rays[:, None, :]  # (rays, steps, 3)
    local = ((points - part.centre) @ part.rotation) / part.half
    length = np.linalg.norm(local, axis=2)
    amplitude, waves, phases = part.bumps
    radius = 1 + amplitude * np.mean(np.sin((local / length[..., None]) @ waves.T + phases), -1)
    inside = length < radius
    scanned = np.where(inside.any(axis=1), steps[np.argmax(inside, axis=1)], np.inf)
    hit = np.isfinite(scanned) & np.isfinite(t)
    assert hit.sum() > 100
    assert np.mean(np.isfinite(scanned) == np.isfinite(t)) > 0.97  # grazing rays may differ
    assert np.percentile(np.abs(scanned[hit] - t[hit]), 95) < 0.002


def test_the_shelf_and_objects_cast_shadows_from_a_light_above_the_front():
    light = np.array(LIGHTING["venue"].direction)
    light = light / np.linalg.norm(light)
    floor = np.array([[0.05, 0.0, 0.0], [0.40, 0.0, 0.0], [0.25, 0.0, 0.0]])
    up = np.tile([0.0, 0.0, 1.0], (3, 1))
    box = Placement(BY_NAME["cheezit_big_original"], 0.17, 0.0, 0.0)
    lit = light_reaching(floor, up, BOX, [box], light)
    assert lit.tolist() == [1.0, 0.0, 0.0]  # front lit; back under the ceiling; behind the box
    assert light_reaching(floor[:1], up[:1], BOX, [], light).tolist() == [1.0]


@pytest.mark.slow
def test_the_benchmark_verb_writes_the_generic_format_or_says_what_it_lacks(tmp_path, capsys):
    out = tmp_path / "bench"
    arguments = ["-q", "benchmark", "-o", str(out), "--frames-per-split", "25,1,1"]
    code = main([*arguments, "--size", "160x120"])
    if importlib.util.find_spec("jaxseg.io.generic") is None:
        assert code == 2 and "needs the generic format writer" in capsys.readouterr().err
        return
    assert code == 0
    from jaxseg import open_dataset

    data = open_dataset(out)
    assert {split: len(names) for split, names in data.splits.items()} == {
        "lab-train": 25,
        "lab-test": 1,
        "venue-test": 1,
    }
    assert data[26].name == "venue-test-0000" and data[26].color.shape == (120, 160, 3)


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["--frames-per-split", "3,2,2"], "at least 25"),
        (["--size", "big"], "bad image size"),
        (["--frames-per-split", "1,2"], "bad frames per split"),
    ],
)
def test_bad_benchmark_arguments_end_with_one_line(tmp_path, capsys, arguments, message):
    assert main(["-q", "benchmark", "-o", str(tmp_path / "b"), *arguments]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith("jaxseg: error:") and message in error and "\n" not in error
