"""What the research scripts (sensitivity.py, label_budget.py) share: their data specs, the
paired interval of a difference, and setting one natural parameter.

A spec is a harness spec (``apc2016-mit-binB:0-7``, ``synthetic:0-23``) or one of two small
synthetic sets made on the fly at 240 x 320 (seed 0):
  ``bench:SPLIT:N``  the first N frames of a warehouse benchmark split (lab-train, lab-test,
                     venue-test: the same bins under the lab light and the venue light);
  ``scene:SEED:N``   the first N views of the varied synthetic scene SEED
                     (``jaxseg.generate_scene``: one bin, the same objects in every view).
"""

from __future__ import annotations

import numpy as np

import jaxseg
from jaxseg.core.params import SLOTS, Params
from jaxseg.scores.stats import f05_of_sums, frame_sums, paired_frames, resample_indices
from jaxseg.synthetic.benchmark import generate_split

SHAPE = (240, 320)  # the synthetic sets' image size (height, width)


def load(spec: str, args):
    """The labelled frames of ``spec`` with their features, as a ``harness.Split``."""
    import harness  # here, so that this module's pure helpers import without matplotlib

    kind, _, rest = spec.partition(":")
    if kind not in ("bench", "scene"):
        return harness.load(spec, args)
    first, _, count = rest.partition(":")
    if not count.isdigit() or int(count) < 1:
        raise jaxseg.JaxsegError(f"{spec}: expected {kind}:NAME:FRAMES, e.g. bench:lab-test:12")
    if kind == "bench":
        frames = list(generate_split(first, int(count), seed=0, shape=SHAPE))
    else:
        if not first.isdigit():
            raise jaxseg.JaxsegError(f"{spec}: the scene's seed must be a whole number")
        frames = list(jaxseg.generate_scene(int(count), seed=int(first), shape=SHAPE))
    return harness.Split(spec, jaxseg.prepare(frames))


def subset(split, indices, label: str):
    """The frames ``indices`` of a split (features shared, not recomputed)."""
    prepared = split.prepared
    return type(split)(
        label,
        prepared._replace(
            frames=[prepared.frames[i] for i in indices],
            features=[prepared.features[i] for i in indices],
        ),
    )


def with_natural(params: Params, name: str, value: float) -> Params:
    """``params`` with the natural parameter ``name`` (``params.SLOTS``) set to ``value``.

    >>> from jaxseg.core.params import describe, paper_params
    >>> round(describe(with_natural(paper_params(), "p_uni_edge", 0.7))["p_uni_edge"], 4)
    0.7
    """
    field, index = SLOTS[name]
    raw = np.log(value) - np.log1p(-value) if field.startswith("logit_") else np.log(value)
    array = getattr(params, field)
    return params._replace(**{field: array.at[index].set(float(raw))})


def interval_json(interval) -> dict:
    """A ``stats.Interval`` as JSON numbers rounded to 6 decimals."""
    ci = None if interval.low is None else [round(interval.low, 6), round(interval.high, 6)]
    return {"value": round(interval.value, 6), "ci95": ci}


def mean_difference(draws, resamples: int = 2000, seed: int = 0) -> dict:
    """Mean over draws of F0.5(B) - F0.5(A), each draw (A's pairs, B's pairs) scoring the same
    test frames, with its paired 95 % bootstrap interval: each resample draws the test frames
    once and uses them for every draw (``stats`` building blocks), so the interval is over
    test frames, the spread between draws inside it."""
    aligned = [paired_frames(a, b) for a, b in draws]
    frames = len(frame_sums(draws[0][0])[0])
    value = float(np.mean([f05_of_sums(b) - f05_of_sums(a) for a, b in aligned]))
    if frames < 2:
        return {"value": round(value, 6), "ci95": None}
    index = resample_indices([frames], resamples, np.random.default_rng(seed))
    values = np.mean([f05_of_sums(b[index]) - f05_of_sums(a[index]) for a, b in aligned], axis=0)
    low, high = np.percentile(values, [2.5, 97.5])
    return {"value": round(value, 6), "ci95": [round(float(low), 6), round(float(high), 6)]}


def excludes_zero(ci) -> bool:
    """Whether an interval [low, high] lies wholly above or below 0 (None: no interval)."""
    return ci is not None and (ci[0] > 0 or ci[1] < 0)
