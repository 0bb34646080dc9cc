"""Open a data set and read its frames with their features: the first stage of every run."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

from ..errors import JaxsegError
from ..frame import Frame, frame_warnings
from ..io import Dataset, load_frames, resolve_data_path, select_frames
from ..model import Model
from ..shelf import open_dataset
from .evaluation import Prepared, prepare


def open_data(
    data: str | Path, *, shelf_models: str | Path | None = None, refine_shelf: bool | None = None
) -> Dataset:
    """Open the data set ``data`` (a folder, or a folder name under $JAXSEG_DATA), its shelf
    pose refined where asked or needed (``refine_shelf``: True always, False never, None where
    the pose is an estimate). Its ``notes`` are the warnings its source carries."""
    return open_dataset(data, shelf_models=shelf_models, refine_shelf=refine_shelf)


def shelf_report(dataset: Dataset) -> str | None:
    """The shelf tracking's report line, where the data set's pose was refined (else None)."""
    refinement = dataset.shelf_report
    return None if refinement is None else refinement.report.line()


def shelf_warnings(dataset: Dataset) -> list[str]:
    """One line per frame (or scene) whose shelf refinement failed and kept the given pose."""
    return list(getattr(dataset, "shelf_fallbacks", {}).values())


class FrameWarnings:
    """``frame_warnings`` collected over the frames of a run; ``lines`` gives one line per kind
    of lack, naming the first few frames."""

    def __init__(self, shown: int = 3):
        self.shown, self.frames, self.lacking = shown, 0, defaultdict(list)

    def add(self, frames: Sequence[Frame]) -> None:
        self.frames += len(frames)
        for frame in frames:
            for warning in frame_warnings(frame):
                self.lacking[warning].append(frame.name)

    def lines(self) -> list[str]:
        lines = []
        for warning, names in self.lacking.items():
            listed = ", ".join(names[: self.shown]) + (", ..." if len(names) > self.shown else "")
            count = f"{len(names)} of {self.frames} frames ({listed}) " + (
                "has" if len(names) == 1 else "have"
            )
            lines.append(f"{count} {warning}")
        return lines


def load_selected(dataset: Dataset, selection: str | None = None) -> Prepared:
    """The frames of ``selection`` (e.g. "0-7", a split; None: all) with their features."""
    return prepare(load_frames(dataset, select_frames(dataset, selection)))


def training_info(data: str | Path, frames: str | None) -> dict:
    """What a model records of its training data: the data set as typed, the folder it was
    (absolute), the frames."""
    folder = str(resolve_data_path(data).resolve())
    return {"data": str(data), "data_path": folder, "frames": frames or "all"}


def recorded_data(info: dict) -> str:
    """The data set a model's ``info`` says it was fitted on: the folder it recorded where that
    is a folder here (wherever the command runs), else the name as typed (older models, and
    models from another machine: a name is looked up under $JAXSEG_DATA).

    >>> recorded_data({"data": "apc2016-mit-binB", "data_path": "/elsewhere/apc2016-mit-binB"})
    'apc2016-mit-binB'
    """
    folder = info.get("data_path")
    return folder if folder is not None and Path(folder).is_dir() else info["data"]


def training_overlap(model: Model, data: str | Path, dataset: Dataset, indices) -> list[str]:
    """The frames ``indices`` of ``dataset`` (opened from ``data``) that ``model`` was fitted on,
    as its ``info`` records (data set folder and frame selection); [] where it records none."""
    if "data" not in model.info:
        return []
    try:
        same = resolve_data_path(recorded_data(model.info)).resolve() == (
            resolve_data_path(data).resolve()
        )
        if not same:
            return []
        frames = model.info.get("frames")
        trained = set(select_frames(dataset, None if frames in (None, "all") else str(frames)))
    except (JaxsegError, OSError):
        return []
    return [dataset.frame_names[index] for index in indices if index in trained]
