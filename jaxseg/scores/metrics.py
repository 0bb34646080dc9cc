"""The paper's evaluation protocol: precision and recall per (frame, target) pair, and a data
set's mean P, mean R and F0.5 of those two means (docs/method.md#4-scoring).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable, Sequence
from typing import NamedTuple

import numpy as np

from ..errors import DataError


class PairScore(NamedTuple):
    frame: str
    target: str
    precision: float
    recall: float
    predicted: int
    true: int
    overlap: int


class Summary(NamedTuple):
    precision: float
    recall: float
    f05: float
    n_pairs: int


def f_beta(precision: float, recall: float, beta: float = 0.5) -> float:
    """F-beta of a precision and a recall (0 when both are 0).

    >>> round(f_beta(0.91, 0.73), 3)
    0.867
    """
    b2 = beta * beta
    denominator = b2 * precision + recall
    return (1 + b2) * precision * recall / denominator if denominator > 0 else 0.0


def score_pair(frame: str, target: str, predicted: np.ndarray, true: np.ndarray) -> PairScore:
    """Precision and recall of one predicted mask against the true one (same shape; any
    non-zero value is inside, so 0/255 masks read from PNGs score as they look).

    >>> a = np.array([255, 255, 0, 0], np.uint8); b = np.array([0, 1, 1, 0], bool)
    >>> score_pair("f", "o", a, b)[2:4]
    (0.5, 0.5)
    """
    predicted, true = np.asarray(predicted, bool), np.asarray(true, bool)
    if predicted.shape != true.shape:
        raise DataError(f"prediction {predicted.shape} and truth {true.shape} differ in shape")
    n_predicted, n_true = int(predicted.sum()), int(true.sum())
    overlap = int(np.logical_and(predicted, true).sum())
    precision = overlap / n_predicted if n_predicted else 0.0
    recall = overlap / n_true if n_true else 0.0
    return PairScore(frame, target, precision, recall, n_predicted, n_true, overlap)


def summarize(pairs: Sequence[PairScore]) -> Summary:
    """Mean precision, mean recall, and F0.5 of the means."""
    if not pairs:
        return Summary(0.0, 0.0, 0.0, 0)
    precision = float(np.mean([pair.precision for pair in pairs]))
    recall = float(np.mean([pair.recall for pair in pairs]))
    return Summary(precision, recall, f_beta(precision, recall), len(pairs))


def summarize_by(pairs: Iterable[PairScore], key: str) -> dict[str, Summary]:
    """``summarize`` per value of ``key`` ("frame" or "target")."""
    groups = defaultdict(list)
    for pair in pairs:
        groups[getattr(pair, key)].append(pair)
    return {name: summarize(group) for name, group in groups.items()}
