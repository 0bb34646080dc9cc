"""The shelf stage: fit the bin's box and, where the pose is an estimate, refine the pose by ICP.

``fit_shelf`` runs it on a data set that ``jaxseg.io`` read and returns the data set with its
frames' box and pose, and the refinement (None when the pose was kept); ``open_dataset`` reads
and tracks in one call, the fit done once, when first needed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from functools import cached_property
from pathlib import Path

import numpy as np

from ..errors import DataError
from ..frame import Frame
from ..geometry import BinBox, backproject, transform_points
from ..io import Dataset, MitScene, RboFolder, read_dataset
from .box import box_from_model, fit_bin_box
from .icp import IcpError, Refinement, refine_bin_pose
from .reference import ShelfReference, reference_from_box, reference_from_model


def depth_points(
    depth: np.ndarray, intrinsics: np.ndarray, pose: np.ndarray, *, stride: int = 4
) -> np.ndarray:
    """The 3D points (M, 3) of every ``stride``-th pixel (both ways) with depth, mapped by
    ``pose`` (4x4, from the camera frame)."""
    cloud = backproject(depth, intrinsics)[::stride, ::stride]
    return transform_points(pose, cloud[np.isfinite(cloud[..., 2])])


def refine_frames(
    frames: Sequence[Frame],
    reference: ShelfReference,
    *,
    stride: int = 4,
    fit_box: Callable[[np.ndarray], BinBox] | None = None,
    **options,
) -> tuple[list[Frame], Refinement]:
    """Refine the bin pose that ``frames`` share (one bin, one camera pose per frame, as in a
    robot's sequence; for a single frame pass a list of one) from their depth points, and return
    the frames with the refined ``bin_pose`` and box. ``options`` go to ``refine_bin_pose``.

    >>> from jaxseg.synthetic import BOX, generate_frames
    >>> frames = generate_frames(2, seed=0)
    >>> refined, refinement = refine_frames(frames, reference_from_box(BOX))
    >>> refinement.report.translation_mm < 2 and refinement.report.rotation_deg < 0.2
    True
    """
    if not frames:
        raise DataError("shelf refinement needs at least one frame")
    missing = [frame.name for frame in frames if not frame.has_geometry or frame.depth is None]
    if missing:
        raise DataError(f"shelf refinement needs depth, intrinsics and poses: {missing[0]!r}")
    initial = frames[0].bin_pose
    if not all(np.allclose(frame.bin_pose, initial, atol=1e-9) for frame in frames):
        raise DataError("shelf refinement of several frames needs them to share one bin pose")
    points = np.concatenate(
        [
            depth_points(frame.depth, frame.intrinsics, frame.bin_from_camera, stride=stride)
            for frame in frames
        ]
    )
    refinement = refine_bin_pose(
        points, reference, box=frames[0].bin_box, fit_box=fit_box, **options
    )
    world_from_bin = refinement.world_from_bin(initial)
    refined = [
        dataclasses.replace(frame, bin_pose=world_from_bin, bin_box=refinement.box)
        for frame in frames
    ]
    return refined, refinement


def pose_looks_estimated(fitted: BinBox, model: BinBox, *, tolerance: float = 0.01) -> bool:
    """Whether a bin pose is evidently only an estimate: the side walls the scene shows (``fitted``
    to its depth points with that pose) are centred more than ``tolerance`` (m) away from the
    model's walls. (The model's walls are where the bin's walls are; its floor, ceiling and
    depth are not measured well enough to judge by.)

    >>> model = BinBox(depth=0.42, right=-0.15, left=0.15, floor=0.0, ceiling=0.25)
    >>> pose_looks_estimated(model._replace(right=-0.128, left=0.165), model)
    True
    """
    shift = (fitted.left + fitted.right) / 2 - (model.left + model.right) / 2
    return bool(abs(shift) > tolerance)


def _fit_scene(
    scene: MitScene, refine: bool | None, fallbacks: dict[str, str]
) -> tuple[np.ndarray, BinBox, Refinement | None]:
    """The bin pose (world_from_bin) of a scene, its box, fitted to the model and to every fourth
    depth pixel of all frames, and the ICP refinement (None if the given pose is kept). A
    refinement that fails (``IcpError``) keeps the given pose; ``fallbacks`` notes why."""
    world = np.concatenate(
        [depth_points(depth, intrinsics, pose) for depth, intrinsics, pose in scene.depth_views()]
    )
    model = scene.bin_model_points()
    given = scene.bin_pose
    points = transform_points(np.linalg.inv(given), world)
    box = fit_bin_box(model, points)
    if refine is None:
        refine = pose_looks_estimated(box, box_from_model(model))
    if not refine:
        return given, box, None
    try:
        refinement = refine_bin_pose(
            points,
            reference_from_model(model),
            box=box,
            fit_box=lambda moved: fit_bin_box(model, moved),
        )
    except IcpError as error:
        fallbacks[scene.name] = fallback_line(f"scene {scene.name}", error)
        return given, box, None
    return refinement.world_from_bin(given), refinement.box, refinement


def fallback_line(where: str, error: DataError) -> str:
    """The warning for a refinement that failed and left the given pose.

    >>> fallback_line("frame 'a'", DataError("only 87 points lie on the right wall"))[:46]
    "frame 'a': shelf refinement failed (only 87 po"
    """
    return f"{where}: shelf refinement failed ({error}); it keeps the given bin pose"


class TrackedDataset:
    """A data set with its shelf tracked: the reader's frame names and notes, its frames with the
    fitted box and pose. ``shelf_report`` is the ICP refinement (None when the pose was kept);
    the reader (``reader``) answers for what only its format has (``path``, ``splits``, ...)."""

    shelf_report: Refinement | None = None

    def __init__(self, reader: Dataset, refine: bool | None):
        self.reader = reader
        self.refine = refine
        self.shelf_fallbacks: dict[str, str] = {}

    @property
    def name(self) -> str:
        return self.reader.name

    @property
    def format(self) -> str:
        return self.reader.format

    @property
    def frame_names(self) -> tuple[str, ...]:
        return self.reader.frame_names

    @property
    def notes(self) -> tuple[str, ...]:
        return self.reader.notes

    def __len__(self) -> int:
        return len(self.reader)

    def frame_candidates(self, index: int) -> tuple[str, ...]:
        return self.reader.frame_candidates(index)

    def __getattr__(self, name: str):
        if name.startswith("_") or name == "reader":  # not set yet (copies, pickles)
            raise AttributeError(name)
        return getattr(self.reader, name)

    def __getitem__(self, index: int) -> Frame:
        raise NotImplementedError


class TrackedScene(TrackedDataset):
    """A MIT-Princeton scene: one box and pose for all its frames, fitted (and, where ``refine``
    is True, or None and ``pose_looks_estimated``, refined) once, when first needed. A
    refinement that fails keeps the given pose; ``shelf_fallbacks`` says why."""

    @cached_property
    def _shelf(self) -> tuple[np.ndarray, BinBox, Refinement | None]:
        return _fit_scene(self.reader, self.refine, self.shelf_fallbacks)

    @property
    def bin_pose(self) -> np.ndarray:
        return self._shelf[0]

    @property
    def bin_box(self) -> BinBox:
        return self._shelf[1]

    @property
    def shelf_report(self) -> Refinement | None:
        return self._shelf[2]

    def __getitem__(self, index: int) -> Frame:
        if not -len(self) <= index < len(self):
            raise IndexError(f"frame index {index} out of range")
        return self.reader.read_frame(index, bin_pose=self.bin_pose, bin_box=self.bin_box)


class TrackedFrames(TrackedDataset):
    """A data set whose frames carry their own box: a frame's pose is refined by ICP against its
    box as it is read, when ``refine`` is True, or None and the frame marks its pose as an
    estimate (``shelf_report`` stays None: each frame is refined on its own). A frame whose
    refinement fails keeps its given pose; ``shelf_fallbacks`` (frame name -> warning) says
    why."""

    def __getitem__(self, index: int) -> Frame:
        frame = self.reader[index]
        refine = frame.pose_is_estimate if self.refine is None else self.refine
        if not refine:
            return frame
        if not frame.has_geometry or frame.depth is None:
            raise DataError(
                f"frame {frame.name!r} has no depth and poses: its shelf cannot be refined"
            )
        try:
            return refine_frames([frame], reference_from_box(frame.bin_box))[0][0]
        except IcpError as error:
            self.shelf_fallbacks[frame.name] = fallback_line(f"frame {frame.name!r}", error)
            return frame


def _tracked(dataset: Dataset, refine: bool | None) -> TrackedDataset:
    if isinstance(dataset, MitScene):
        return TrackedScene(dataset, refine)
    if isinstance(dataset, RboFolder) and refine:
        raise DataError(
            f"{dataset.path}: RBO frames carry no poses, so their shelf cannot be refined"
        )
    return TrackedFrames(dataset, refine)


def fit_shelf(
    dataset: Dataset, *, refine: bool | None = None
) -> tuple[TrackedDataset, Refinement | None]:
    """Run the shelf stage on a data set from ``jaxseg.io.read_dataset``, now.

    Returns the data set with its frames' bin box and pose, and the ICP refinement of a scene's
    pose (None when the pose was kept; ``shelf_report`` of the data set too).

    Args:
      refine: refine the bin pose by ICP: True always, False never, None where the data set
        marks the pose as an estimate (or, for MIT scenes, it evidently is:
        ``pose_looks_estimated``). Frames that carry their own box are refined as they are read.
    """
    tracked = _tracked(dataset, refine)
    return tracked, tracked.shelf_report


def open_dataset(
    path: str | Path,
    *,
    shelf_models: str | Path | None = None,
    refine_shelf: bool | None = None,
) -> TrackedDataset:
    """Open a data set folder, detecting its format (``jaxseg.io.read_dataset``), with the shelf
    stage (``fit_shelf``) run when its frames, box, pose or ``shelf_report`` are first needed.

    Args:
      path: the folder (a generic data set, a MIT-Princeton scene, an RBO 2015 or 2016 folder:
        see ``jaxseg.io.KNOWN_FORMATS``), or a folder name under ``jaxseg.io.data_root()``.
      shelf_models: folder of bin models, for formats that need them.
      refine_shelf: refine the bin pose by ICP: True always, False never, None where the data
        set marks the pose as an estimate (or, for MIT scenes, it evidently is).
    """
    return _tracked(read_dataset(path, shelf_models=shelf_models), refine_shelf)
