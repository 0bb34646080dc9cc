"""More candidates than present: frames whose candidate lists also name known objects that are not
in the bin (a seeded draw: the extras of count k are the first k of those of count k + 1), and
models that know more objects than a data set shows.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from ..errors import DataError
from ..frame import SHELF, Frame
from ..model import Model


def add_extra_candidates(
    frames: Sequence[Frame],
    known: Sequence[str],
    count: int,
    *,
    seed: int = 0,
    positions: Sequence[int] | None = None,
) -> list[Frame]:
    """Copies of ``frames`` with ``count`` random extra names from ``known`` (the shelf and the
    frame's own candidates excluded) appended to each candidate list. A frame's draw depends
    on ``seed`` and its position only (``positions``, default 0, 1, ...), so a selection
    handled in chunks or in part (its frames' positions in the whole given) gets the same
    extras as handled whole.

    >>> import jaxseg
    >>> frame = jaxseg.generate_frames(1, seed=0)[0]
    >>> extra = add_extra_candidates([frame], ["a", "b", "c"], 2, seed=1)[0]
    >>> n = len(frame.candidates)
    >>> extra.candidates[:n] == frame.candidates, len(extra.candidates) - n
    (True, 2)
    """
    if count < 0:
        raise DataError(f"the number of extra candidates must be >= 0, got {count}")
    positions = range(len(frames)) if positions is None else positions
    if len(positions) != len(frames):
        raise DataError(f"{len(positions)} positions given for {len(frames)} frames")
    result = []
    for position, frame in zip(positions, frames):
        pool = sorted(set(known) - {SHELF} - set(frame.candidates))
        if count > len(pool):
            raise DataError(
                f"frame {frame.name!r}: {count} extra candidates asked for, but only "
                f"{len(pool)} known objects are not already candidates"
            )
        order = np.random.default_rng([seed, position]).permutation(len(pool))
        extras = tuple(pool[i] for i in order[:count])
        result.append(dataclasses.replace(frame, candidates=frame.candidates + extras))
    return result


def with_objects(model: Model, other: Model) -> Model:
    """``model`` extended by the objects of ``other`` it does not know (their histograms and
    sizes); its own objects, the shelf included, are unchanged.

    >>> import jaxseg
    >>> frames = jaxseg.generate_frames(8, seed=0)
    >>> prepared = jaxseg.prepare(frames)
    >>> small = jaxseg.fit_model(frames[:1], prepared.features[:1])
    >>> big = with_objects(small, jaxseg.fit_model(frames, prepared.features))
    >>> len(small.objects) < len(big.objects), big.objects[: len(small.objects)] == small.objects
    (True, True)
    """
    new = [name for name in other.objects if name not in model.objects]
    rows = [other.objects.index(name) for name in new]
    return dataclasses.replace(
        model,
        objects=(*model.objects, *new),
        counts=np.concatenate([model.counts, other.counts[rows]]),
        sizes={**model.sizes, **{name: list(other.sizes.get(name, [])) for name in new}},
        info={**model.info, "added_objects": new},
    )
