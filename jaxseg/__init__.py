"""jaxseg: probabilistic multi-class segmentation of known objects in RGB-D shelf images.

A reimplementation of Jonschkowski et al., "Probabilistic Multi-Class Segmentation for the Amazon
Picking Challenge" (IROS 2016), with the dense stages in JAX.

>>> import jaxseg
>>> frames = jaxseg.generate_frames(4, seed=0)
>>> prepared = jaxseg.prepare(frames)
>>> model = jaxseg.fit_model(frames[:2], prepared.features[:2])
>>> "shelf" in model.objects
True
"""

import importlib
import importlib.util

from .version import __version__ as __version__

_HOMES = {  # public name -> the module that defines it, imported on first use (no JAX at start)
    "generate_benchmark": "synthetic",
    "DataError": "errors",
    "JaxsegError": "errors",
    "ModelFileError": "errors",
    "UnknownObjectError": "errors",
    "Evaluation": "runs",
    "Prepared": "runs",
    "evaluate": "runs",
    "prepare": "runs",
    "FEATURES": "features",
    "FeatureImages": "features",
    "compute_features": "features",
    "SHELF": "frame",
    "Frame": "frame",
    "BinBox": "geometry",
    "fit_bin_box": "shelf",
    "reference_from_box": "shelf",
    "reference_from_model": "shelf",
    "refine_bin_pose": "shelf",
    "refine_frames": "shelf",
    "data_root": "io",
    "open_dataset": "shelf",
    "parse_frame_selection": "io",
    "select_frames": "io",
    "write_generic_dataset": "io",
    "import_frames": "io.importer",
    "Learned": "learn",
    "learn_parameters": "learn",
    "parameter_table": "learn",
    "f_beta": "scores.metrics",
    "score_pair": "scores.metrics",
    "summarize": "scores.metrics",
    "Model": "model",
    "fit_model": "model",
    "load_model": "model_file",
    "save_model": "model_file",
    "overlay_image": "viz.overlay",
    "Params": "core.params",
    "constrain": "core.params",
    "make_params": "core.params",
    "paper_params": "core.params",
    "Segmenter": "pipeline",
    "SegmentConfig": "segments.shapes",
    "generate_frames": "synthetic",
    "LearnConfig": "learn",
    "Augmentation": "learn",
    "Scene": "learn",
    "learn_scenes": "learn",
    "generate_scene": "synthetic",
    "load_parameter_set": "parameter_sets.sets",
    "fit_shelf": "shelf",
    "read_dataset": "io",
    "SettingError": "errors",
    "CocoCollector": "io.coco",
    "CocoScores": "io.coco",
    "decode_mask": "io.coco",
    "encode_mask": "io.coco",
    "error_image": "viz.overlay",
    "object_colors": "viz.overlay",
    "FrameViews": "viz.report",
    "build_report": "viz.report",
    "open_cluster": "distributed",
    "segment_on_cluster": "distributed",
    "evaluate_on_cluster": "distributed",
    "Comparison": "runs",
    "compare_models": "runs",
    "bootstrap_difference": "scores.stats",
    "bootstrap_f05": "scores.stats",
}

__all__ = [
    "__version__",
    "Augmentation",
    "BinBox",
    "bootstrap_difference",
    "bootstrap_f05",
    "build_report",
    "CocoCollector",
    "CocoScores",
    "compare_models",
    "Comparison",
    "compute_features",
    "constrain",
    "data_root",
    "DataError",
    "decode_mask",
    "encode_mask",
    "error_image",
    "evaluate",
    "evaluate_on_cluster",
    "Evaluation",
    "f_beta",
    "FeatureImages",
    "FEATURES",
    "fit_bin_box",
    "fit_model",
    "fit_shelf",
    "Frame",
    "FrameViews",
    "generate_benchmark",
    "generate_frames",
    "import_frames",
    "generate_scene",
    "JaxsegError",
    "learn_parameters",
    "learn_scenes",
    "LearnConfig",
    "Learned",
    "load_model",
    "load_parameter_set",
    "make_params",
    "Model",
    "ModelFileError",
    "object_colors",
    "open_cluster",
    "open_dataset",
    "overlay_image",
    "paper_params",
    "parameter_table",
    "Params",
    "parse_frame_selection",
    "prepare",
    "Prepared",
    "read_dataset",
    "reference_from_box",
    "reference_from_model",
    "refine_bin_pose",
    "refine_frames",
    "save_model",
    "Scene",
    "score_pair",
    "segment_on_cluster",
    "SegmentConfig",
    "Segmenter",
    "select_frames",
    "SettingError",
    "SHELF",
    "summarize",
    "UnknownObjectError",
    "write_generic_dataset",
]


def __getattr__(name: str):
    home = _HOMES.get(name)
    if home is None:  # a submodule, as ``jaxseg.learn`` was once the root imported it
        if name.startswith("_") or importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        return importlib.import_module(f".{name}", __name__)
    value = getattr(importlib.import_module(f".{home}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
