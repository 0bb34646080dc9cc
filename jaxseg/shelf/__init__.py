"""Shelf tracking, the stage after reading: fit the bin's box to the bin model and the depth
points, and refine an estimated bin pose by ICP. ``fit_shelf`` runs it on a data set and returns
its report; ``open_dataset`` reads a folder and runs it."""

from .box import box_from_model as box_from_model
from .box import fit_bin_box as fit_bin_box
from .icp import IcpError as IcpError
from .icp import IcpReport as IcpReport
from .icp import Refinement as Refinement
from .icp import refine_bin_pose as refine_bin_pose
from .reference import ShelfReference as ShelfReference
from .reference import reference_from_box as reference_from_box
from .reference import reference_from_model as reference_from_model
from .stage import TrackedDataset as TrackedDataset
from .stage import depth_points as depth_points
from .stage import fit_shelf as fit_shelf
from .stage import open_dataset as open_dataset
from .stage import pose_looks_estimated as pose_looks_estimated
from .stage import refine_frames as refine_frames

__all__ = [
    "IcpError",
    "IcpReport",
    "Refinement",
    "ShelfReference",
    "TrackedDataset",
    "box_from_model",
    "depth_points",
    "fit_bin_box",
    "fit_shelf",
    "open_dataset",
    "pose_looks_estimated",
    "reference_from_box",
    "reference_from_model",
    "refine_bin_pose",
    "refine_frames",
]
