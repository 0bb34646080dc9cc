"""What the RBO 2016 pickle's images hold, measured on a sample frame (the figures quoted in
jaxseg/io/rbo.py).

    python experiments/inspect_rbo2016.py [FOLDER]   (default: rbo-apc2016-sample)

Prints, inside the frame's bin mask: the distinct height3D values and the share that is 0, the
heights they stand for, the share of pixels with 3D features, and how well the pickle's depth
image lines up with its feature images (intersection over union of "has depth" and "has a
feature value", unshifted and at the best integer shift).
"""

from __future__ import annotations

import argparse

import harness
import numpy as np

import jaxseg
from jaxseg.io import resolve_data_path
from jaxseg.io.rbo import HEIGHT3D_2016_OFFSET, HEIGHT3D_2016_SCALE, load_pickle, read_mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max((a | b).sum(), 1))


def best_shift(moving: np.ndarray, fixed: np.ndarray, reach: int = 90, step: int = 2):
    """(IoU, dx, dy) of the integer shift of ``moving`` that best overlaps ``fixed``, measured
    away from the borders that the shift wraps around."""
    inner = (slice(reach, -reach), slice(reach, -reach))
    best = (0.0, 0, 0)
    for dy in range(-reach, reach + 1, step):
        for dx in range(-reach, reach + 1, step):
            shifted = np.roll(moving, (dy, dx), axis=(0, 1))
            best = max(best, (iou(shifted[inner], fixed[inner]), dx, dy))
    return best


def main(folder: str = "rbo-apc2016-sample") -> None:
    dataset = jaxseg.open_dataset(folder)
    if getattr(dataset, "format", None) != "rbo2016":
        raise jaxseg.JaxsegError(f"{folder} is not an RBO 2016 data set")
    path = resolve_data_path(folder)
    for name in dataset.frame_names:
        data = load_pickle(path / f"{name}.pkl")
        bin_mask = read_mask(path / f"{name}.pbm")
        height = np.asarray(data["height3D_image"], np.float32)
        dist = np.asarray(data["dist2shelf_image"], np.float32)
        depth = np.asarray(data["depth_image"], np.float32)
        values = np.unique(height)
        inside = height[bin_mask]
        positive = inside[inside > 0]
        metres = positive / HEIGHT3D_2016_SCALE - HEIGHT3D_2016_OFFSET
        print(f"{name}: bin mask {bin_mask.sum()} px")
        integers = bool(np.all(values == np.round(values)))
        print(
            f"  height3D: {values.size} distinct values in the image "
            f"({values.min():.0f}..{values.max():.0f}, all integers: {integers})"
        )
        print(
            f"  in the bin: {100 * (inside == 0).mean():.1f} % are 0; the rest take "
            f"{np.unique(positive).size} values {positive.min():.0f}..{positive.max():.0f} = "
            f"h {metres.min():+.3f}..{metres.max():+.3f} m"
        )
        print(
            f"  in the bin: dist2shelf > 0 on {100 * (dist[bin_mask] > 0).mean():.1f} %, "
            f"{dist[bin_mask].max():.0f} mm at most"
        )
        has_depth, has_feature = np.isfinite(depth), (height > 0) | (dist > 0)
        print(
            f"  depth on {100 * has_depth.mean():.1f} % of the image, feature values on "
            f"{100 * has_feature.mean():.1f} %: IoU {iou(has_depth, has_feature):.2f} as stored, "
            "{:.2f} at the best shift (dx {}, dy {})".format(*best_shift(has_depth, has_feature))
        )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", default="rbo-apc2016-sample")
    harness.run(lambda: main(parser.parse_args().folder))
