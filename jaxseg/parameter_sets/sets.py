"""Loading and writing parameter sets (see the package's docstring)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..core.params import Params, paper_params
from ..core.tables import MAX_BINS
from ..errors import ModelFileError
from ..frame import SHELF
from ..model import Model
from ..model_file import load_model, save_model
from . import NAMES, PAPER, SHIPPED, WITHDRAWN


def shipped_path(name: str) -> Path:
    """The file of the shipped set ``name`` (one of ``SHIPPED``)."""
    return Path(__file__).with_name(f"{name}.json")


def load_parameter_set(spec: str) -> tuple[Params, dict]:
    """The parameters of ``spec`` ("paper", a shipped set's name, or a model file's path) and
    what they record of where they come from (``{"params": spec, ...}``, the file's learning
    info where it has one); a withdrawn set's name (``WITHDRAWN``), or a file that is not a
    model, is a ``ModelFileError`` in one line."""
    if spec == PAPER:
        return paper_params(), {"params": PAPER}
    if spec in WITHDRAWN and not Path(spec).exists():
        raise ModelFileError(WITHDRAWN[spec])
    path = shipped_path(spec) if spec in SHIPPED else Path(spec)
    if spec not in SHIPPED and not path.exists():
        raise ModelFileError(
            f"--params {spec!r}: no such model file; name a model file, or one of "
            f"{', '.join(NAMES)}"
        )
    model = load_model(path)
    keys = ("scenes", "selected_on", "data", "frames")
    learned_on = {key: model.info[key] for key in keys if key in model.info}
    return model.params, {"params": spec, "params_learned_on": learned_on}


def parameter_set(params: Params, info: dict) -> Model:
    """A model that carries only ``params`` and ``info`` (the shelf, no histograms)."""
    counts = np.zeros((1, 6, MAX_BINS))
    return Model((SHELF,), counts, {}, params, info=info)


def save_parameter_set(model: Model, path: str | Path) -> None:
    """Write ``model``'s parameters and info as a parameter set (``parameter_set``)."""
    save_model(parameter_set(model.params, model.info), path)
