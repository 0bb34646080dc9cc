"""Direct NumPy / OpenCV transcriptions of the method's formulas, written for clarity, not
speed, in float64: the JAX stages are checked against these (tests/test_core.py and others)."""

from __future__ import annotations

import numpy as np

from jaxseg.features import FEATURES, N_BINS

MAX_BINS = max(N_BINS.values())

HUE = 180


def gaussian_weights(sigma: float, radius: int) -> np.ndarray:
    offsets = np.arange(-radius, radius + 1)
    weights = np.exp(-0.5 * (offsets / sigma) ** 2)
    return weights / weights.sum()


def smooth_circular(histogram, sigma):
    """out[i] = sum_k w_k h[(i + k) mod n] over offsets k = -n..n, renormalised."""
    n = len(histogram)
    weights = gaussian_weights(sigma, n)
    index = np.arange(n)
    out = sum(w * histogram[(index + k) % n] for k, w in zip(range(-n, n + 1), weights))
    return out / weights.sum()


def smooth_clamped(histogram, sigma):
    """out[i] = sum_k w_k h[clip(i + k, 0, n - 1)] over offsets k = -n..n (edges replicate)."""
    n = len(histogram)
    weights = gaussian_weights(sigma, n)
    index = np.arange(n)
    return sum(
        w * histogram[np.clip(index + k, 0, n - 1)] for k, w in zip(range(-n, n + 1), weights)
    )


def likelihood(counts, feature, sigma, p_uni, is_shelf):
    """One object's likelihood table for one feature, float64."""
    n = N_BINS[feature]
    histogram = np.asarray(counts[:n], np.float64)
    if feature == "color":
        histogram = np.concatenate(
            [
                smooth_circular(histogram[:HUE], sigma["hue"]),
                smooth_clamped(histogram[HUE:], sigma["achromatic"]),
            ]
        )
    elif feature == "dist2shelf":
        d = np.arange(n)
        histogram = np.exp(-(d**2) / (2 * sigma["dist2shelf"] ** 2)) if is_shelf else np.ones(n)
    elif feature in ("height3d", "height2d"):
        histogram = smooth_clamped(histogram, sigma[feature])
    return uniform_mixture(histogram, p_uni[feature])


def uniform_mixture(histogram, p_uni):
    """The histogram as a distribution (uniform if it is empty), mixed with the uniform."""
    n = len(histogram)
    total = histogram.sum()
    distribution = histogram / total if total > 0 else np.full(n, 1.0 / n)
    return p_uni / n + (1 - p_uni) * distribution


def likelihood_tables(counts, is_shelf, sigma, p_uni):
    """Log-likelihood tables (O, 6, MAX_BINS) as ``jaxseg.core.tables`` lays them out: each
    feature's bins first, 0 beyond its range."""
    tables = np.zeros((len(counts), len(FEATURES), MAX_BINS))
    for o in range(len(counts)):
        for f, name in enumerate(FEATURES):
            table = likelihood(counts[o, f], name, sigma, p_uni, is_shelf[o])
            tables[o, f, : N_BINS[name]] = np.log(table)
    return tables


def log_prior(shelf_prior, valid):
    """Log prior over candidate slots: the shelf's in slot 0, 1 for objects, 0 for padding."""
    prior = np.ones(len(valid))
    prior[0] = shelf_prior
    with np.errstate(divide="ignore"):
        return np.log(np.where(valid, prior, 0.0))


def posterior(codes, bin_mask, tables, prior, weights):
    """Per-pixel Bayes: P(o | x) ~ P(o) prod_f P(x_f | o)^w_f over the features a pixel has.

    codes (6, h, w) with -1 = no value; tables[o][f] a likelihood array; prior (O,)."""
    slots = len(tables)
    _, height, width = codes.shape
    out = np.zeros((slots, height, width))
    for row in range(height):
        for column in range(width):
            if not bin_mask[row, column]:
                out[0, row, column] = 1.0
                continue
            log = np.log(np.asarray(prior, np.float64))
            for f in range(len(FEATURES)):
                code = codes[f, row, column]
                if code >= 0:
                    log += weights[f] * np.log([tables[o][f][code] for o in range(slots)])
            log -= log.max()
            out[:, row, column] = np.exp(log) / np.exp(log).sum()
    return out


def blur(image, sigma, radius=15):
    import cv2

    size = 2 * radius + 1
    return cv2.GaussianBlur(image, (size, size), sigma, borderType=cv2.BORDER_REFLECT_101)


def segment_frame(posterior, bin_mask, sizes, sigma, label_image=None):
    """Segmentation steps 2-7 (paper configuration), the slow way: every change re-smooths
    all posteriors; labels by np.argmax of the smoothed posteriors (or by
    ``label_image(posterior)``, e.g. a graph cut run afresh after every change); regions by
    connected components; holes filled by a flood fill of the background from outside."""
    import cv2

    posterior = np.array(posterior, np.float32)
    slots = len(posterior)

    def smoothed():
        return np.stack([blur(channel, sigma) for channel in posterior])

    def labels():
        if label_image is not None:
            return np.where(bin_mask, label_image(posterior), 0)
        return np.where(bin_mask, np.argmax(smoothed(), axis=0), 0)

    def segment(slot):
        current = smoothed()
        mine = (labels() == slot) & bin_mask
        if not mine.any():
            return mine
        count, regions = cv2.connectedComponents(mine.astype(np.uint8), connectivity=8)
        peak = np.unravel_index(np.argmax(np.where(mine, current[slot], -np.inf)), mine.shape)
        region = (regions == regions[peak]).astype(np.uint8)
        outside = np.pad(1 - region, 1, constant_values=1)
        flood = np.zeros((outside.shape[0] + 2, outside.shape[1] + 2), np.uint8)
        cv2.floodFill(outside, flood, (0, 0), 2)
        filled = outside[1:-1, 1:-1] != 2
        hull = np.zeros(mine.shape, np.uint8)
        points = np.argwhere(filled)[:, ::-1].astype(np.int32)
        cv2.fillConvexPoly(hull, cv2.convexHull(points), 1)
        return hull.astype(bool) & bin_mask

    initial = labels()
    order = sorted(range(1, slots), key=lambda s: -np.sum(initial == s))
    result = [None] * slots
    for slot in order:
        seg = segment(slot)
        mean, largest = sizes[slot]
        for _ in range(21):  # lowering 21 x 0.05 puts the posterior below the shelf's
            if seg.sum() <= 1.2 * largest:
                break
            posterior[slot] -= 0.05
            seg = segment(slot)
        result[slot] = seg
        if 0.5 * mean <= seg.sum() <= 1.2 * largest:
            posterior[slot] = np.where(seg, posterior[slot], 0.2 * posterior[slot])
    result[0] = labels() == 0
    return result


def features_whole_frame(frame):
    """The six feature codes computed on the whole frame, then cropped: every feature from
    ``geometry_images`` and the plain ``color_code`` / ``edge_code`` (the fast path of
    ``compute_features`` works on the crop only and must give the same codes)."""
    from jaxseg import features as F

    geometry = F.geometry_images(frame) if frame.has_geometry else dict(frame.precomputed)
    bin_mask = frame.bin_mask if frame.bin_mask is not None else geometry["bin_mask"]
    top, left, bottom, right = F.bin_mask_crop(bin_mask)
    nothing = np.full(frame.shape, np.nan)
    if frame.depth is not None:
        miss3d = (~np.isfinite(frame.depth)).astype(np.int16)
    elif "height3d" in frame.precomputed:
        miss3d = (~np.isfinite(np.asarray(frame.precomputed["height3d"]))).astype(np.int16)
    else:
        miss3d = np.full(frame.shape, F.NO_VALUE, np.int16)
    codes = np.stack(
        [
            F.color_code(frame.color),
            F.edge_code(frame.color),
            miss3d,
            F.dist2shelf_code(np.asarray(geometry.get("dist2shelf", nothing), np.float64)),
            F.height_code(np.asarray(geometry.get("height3d", nothing), np.float64)),
            F.height_code(np.asarray(geometry.get("height2d", nothing), np.float64)),
        ]
    )
    return codes[:, top:bottom, left:right], (top, left, bottom, right)
