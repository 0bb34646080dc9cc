"""Shelf tracking by ICP on the real scenes: pose recovery, fit to the shelf, segmentation scores.

    python experiments/icp_check.py [--perturbations 5]

Prints, for apc2016-mit-binB and apc2016-mit-pencilcup:
- recovery: the given bin pose perturbed by 3 cm and 5 degrees (random axis and direction, seeds
  0..n-1), refined by ICP from all frames; its distance to the ICP result from the given pose
  ("vs ICP") and to the given pose itself ("vs given");
- the median distance of the in-bin background points (depth pixels inside the bin mask, outside
  every object mask) to the shelf box, with the given pose and with the refined one (each with
  its own bin mask, and on the pixels both masks share);
- F0.5 of fit on frames 0-7, evaluate on 8-14, without and with refinement
  (what ``jaxseg fit DATA --frames 0-7 [--refine-shelf|--no-refine-shelf] -o M && jaxseg
  evaluate M DATA --frames 8-14 [...]`` prints), and with the refined pose but the unrefined
  box's ceiling (the top of the opening), which separates the two effects of refinement; each
  also without shrinking, and without shrinking and convex hulls, with the count of target
  segments under 1000 px.
"""

from __future__ import annotations

import argparse
import dataclasses

import cv2
import harness
import numpy as np

import jaxseg
from jaxseg.console import whole_number
from jaxseg.features import geometry_images
from jaxseg.geometry import backproject, distance_to_shelf, transform_points
from jaxseg.io.ply import read_ply_points
from jaxseg.shelf import depth_points, fit_bin_box, reference_from_model, refine_bin_pose

SCENES = ("apc2016-mit-binB", "apc2016-mit-pencilcup")


def perturbation(seed: int, metres: float = 0.03, degrees: float = 5.0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    axis, direction = rng.normal(size=(2, 3))
    transform = np.eye(4)
    transform[:3, :3] = cv2.Rodrigues(axis / np.linalg.norm(axis) * np.radians(degrees))[0]
    transform[:3, 3] = metres * direction / np.linalg.norm(direction)
    return transform


def pose_error(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    difference = np.linalg.inv(a) @ b
    angle = np.degrees(np.linalg.norm(cv2.Rodrigues(difference[:3, :3])[0]))
    return 1000 * float(np.linalg.norm(difference[:3, 3])), float(angle)


def describe(error: tuple[float, float]) -> str:
    return f"{error[0]:.2f} mm, {error[1]:.3f} deg"


def background(frame) -> tuple[np.ndarray, np.ndarray]:
    """In-bin background pixels of a frame (its bin mask minus all object masks, with depth) and
    their bin-frame points, in pixel order."""
    mask = geometry_images(frame)["bin_mask"] & np.isfinite(frame.depth)
    for object_mask in frame.masks.values():
        mask &= ~object_mask
    points = transform_points(
        frame.bin_from_camera, backproject(frame.depth, frame.intrinsics)[mask]
    )
    return mask, points


def background_distances(given, refined) -> tuple[float, float, float, float]:
    """Median background distance (mm) to the box: given and refined frames, each with its own
    bin mask, then both on the pixels the two masks share."""
    own, shared = ([], []), ([], [])
    for before, after in zip(given, refined):
        masks, points = zip(background(before), background(after))
        both = masks[0] & masks[1]
        for i, frame in enumerate((before, after)):
            distances = distance_to_shelf(frame.bin_box, points[i])
            own[i].append(distances)
            shared[i].append(distances[both[masks[i]]])
    return tuple(1000 * float(np.median(np.concatenate(values))) for values in (*own, *shared))


CONFIGS = {
    "paper": jaxseg.SegmentConfig(),
    "no shrinking": jaxseg.SegmentConfig(shrink=False),
    "no shrinking, no hulls": jaxseg.SegmentConfig(shrink=False, convex=False),
}


def scores(frames) -> dict[str, str]:
    """F0.5 of fit on frames 0-7, evaluate on 8-14, per post-processing configuration, with the
    number of target segments under 1000 px."""
    prepared = jaxseg.prepare(frames)
    train = prepared._replace(frames=prepared.frames[:8], features=prepared.features[:8])
    test = prepared._replace(frames=prepared.frames[8:], features=prepared.features[8:])
    model = jaxseg.fit_model(train.frames, train.features)
    result = {}
    for name, config in CONFIGS.items():
        evaluation = jaxseg.evaluate(model, test, config)
        tiny = sum(int(pair.predicted < 1000) for pair in evaluation.pairs)
        result[name] = f"{evaluation.summary.f05:.3f} ({tiny} tiny)"
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--perturbations", type=whole_number(1), default=5)
    args = parser.parse_args()
    for name in SCENES:
        given_scene = jaxseg.open_dataset(name, refine_shelf=False)
        refined_scene = jaxseg.open_dataset(name, refine_shelf=True)
        given = [given_scene[i] for i in range(len(given_scene))]
        refined = [refined_scene[i] for i in range(len(refined_scene))]
        refinement = refined_scene.shelf_report
        print(f"== {name}\n{refinement.report.line()}")
        world = np.concatenate(
            [depth_points(frame.depth, frame.intrinsics, frame.camera_pose) for frame in given]
        )
        model = read_ply_points(given_scene.bin_model_path)
        reference = reference_from_model(model)
        initial = given_scene.info["bin_pose"]
        icp_pose = refined_scene.bin_pose
        print(f"given pose vs ICP result: {describe(pose_error(initial, icp_pose))}")
        for seed in range(args.perturbations):
            start = initial @ perturbation(seed)
            points = transform_points(np.linalg.inv(start), world)
            box = fit_bin_box(model, points)  # as the loader does with the pose it is given
            result = refine_bin_pose(points, reference, box=box).world_from_bin(start)
            print(
                f"  perturbation {seed} (3 cm, 5 deg): "
                f"vs ICP {describe(pose_error(icp_pose, result))}"
                f"; vs given {describe(pose_error(initial, result))}"
            )
        own_given, own_refined, shared_given, shared_refined = background_distances(given, refined)
        print(
            f"in-bin background, median distance to the box: given {own_given:.2f} mm -> refined "
            f"{own_refined:.2f} mm (on the pixels both bin masks share: {shared_given:.2f} -> "
            f"{shared_refined:.2f} mm)"
        )
        ceiling = refined_scene.bin_box._replace(ceiling=given_scene.bin_box.ceiling)
        mixed = [dataclasses.replace(frame, bin_box=ceiling) for frame in refined]
        before, after = given_scene.bin_box.ceiling, refined_scene.bin_box.ceiling
        print(
            f"box ceiling {before:.3f} -> {after:.3f} m; F0.5 fit 0-7, evaluate 8-14 (target "
            "segments under 1000 px):"
        )
        for label, frames in (
            ("given pose", given),
            ("refined", refined),
            ("refined pose, given box's ceiling", mixed),
        ):
            print(f"  {label}: {scores(frames)}", flush=True)


if __name__ == "__main__":
    harness.run(main)
