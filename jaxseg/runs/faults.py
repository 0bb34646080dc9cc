"""A frame that cannot be read (a truncated or corrupt image, a missing file) fails alone: it is
set aside with its one-line reason, and the run goes on with the others."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

from ..errors import DataError
from ..frame import Frame
from ..io import Dataset


class FailedFrame(NamedTuple):
    """A frame of a run that could not be read: its name and the reason (one line)."""

    name: str
    reason: str


def read_frames(
    dataset: Dataset,
    indices: Sequence[int],
    positions: Sequence[int],
    failed: list[FailedFrame] | None,
) -> tuple[list[Frame], list[int]]:
    """The frames ``indices`` of ``dataset`` and their ``positions`` (places in the selection);
    with a ``failed`` list, a frame that cannot be read is added to it and left out, else its
    ``DataError`` stops the run."""
    frames, kept = [], []
    for index, position in zip(indices, positions, strict=True):
        try:
            frames.append(dataset[index])
        except DataError as error:
            if failed is None:
                raise
            failed.append(FailedFrame(dataset.frame_names[index], str(error)))
            continue
        kept.append(position)
    return frames, kept


def failure_message(failed: Sequence[FailedFrame], total: int) -> str:
    """The line that ends a run some of whose ``total`` frames could not be read.

    >>> failure_message([FailedFrame("f-3", "cannot decode image f-3/color.png")], 5)
    '1 of 5 frames could not be read and were not segmented (f-3); the others were written'
    """
    names = ", ".join(frame.name for frame in failed[:5]) + (", ..." if len(failed) > 5 else "")
    return (
        f"{len(failed)} of {total} frames could not be read and were not segmented ({names}); "
        "the others were written"
    )
