"""What a model knows of an object's size: the pixel counts of its training masks."""

from __future__ import annotations

from typing import NamedTuple

SHRINK_LIMIT = 1.2  # x the largest training size
PLAUSIBLE_MIN = 0.5  # x the mean training size


class SizeStats(NamedTuple):
    """Pixel counts of an object's training masks: their mean and maximum."""

    mean: float
    max: float

    def too_large(self, size: int) -> bool:
        return size > SHRINK_LIMIT * self.max

    def plausible(self, size: int) -> bool:
        return PLAUSIBLE_MIN * self.mean <= size <= SHRINK_LIMIT * self.max
