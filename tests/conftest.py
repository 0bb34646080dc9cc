"""Shared fixtures and markers.

JAX compiles are slow (seconds per shape), running is fast: frames, features and models are
built once per session, and the tests reuse their shapes. The synthetic frames all lie on
320 x 320 canvases with 1-4 candidates; whatever learns trains on the frames ``TRAIN`` (all six
objects, 4 candidates each) and validates on ``VALIDATION``, in batches of 2; extra candidates
are added to the frames ``FEW_CANDIDATES`` only. Tests of the real data sets are marked
``real_data`` (those using the ``bin_b`` and ``pencilcup`` fixtures automatically) and skip
with the reason when the data is absent; tests of the optional extras skip without them
(``pymaxflow``, ``sklearn`` fixtures).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import jax
import pytest

import jaxseg
from jaxseg.console import CACHE_ENV, use_compilation_cache
from jaxseg.io import data_root

jax.config.update("jax_numpy_rank_promotion", "raise")
SESSION_CACHE_ENV = "JAXSEG_TEST_CACHE"

BIN_B = "apc2016-mit-binB"
PENCILCUP = "apc2016-mit-pencilcup"
REAL_DATA_FIXTURES = {"bin_b", "bin_b_prepared", "pencilcup"}
TRAIN = (0, 2)  # of the synthetic frames: together they show every object
VALIDATION = (6, 10)  # as many candidates as TRAIN's frames: the same compiled shapes
SLOW_DOCTESTS = {  # ICP runs, compiles
    f"jaxseg/{path}::jaxseg.{path[:-3].replace('/', '.')}.{name}"
    for path, name in [
        ("shelf/icp.py", "refine_bin_pose"),
        ("shelf/icp.py", "rotation_matrix"),
        ("shelf/stage.py", "refine_frames"),
        ("variants/extras.py", "with_objects"),
    ]
}
FEW_CANDIDATES = (1, 3, 4, 5, 7)  # 1-3 candidates: with an extra one, still shapes compiled


def pytest_configure(config):
    """One persistent compilation cache for the whole run, made by the first process (pytest,
    or pytest-xdist's controller, before its workers start) and inherited by every worker and
    every ``jaxseg`` process: a program one of them compiled, the others load. Never the
    user's own cache; removed when the run ends."""
    if SESSION_CACHE_ENV not in os.environ:
        os.environ[SESSION_CACHE_ENV] = tempfile.mkdtemp(prefix="jaxseg-test-cache-")
        config.made_compilation_cache = os.environ[SESSION_CACHE_ENV]
    os.environ[CACHE_ENV] = os.environ[SESSION_CACHE_ENV]  # in-process main() uses it too
    use_compilation_cache(Path(os.environ[SESSION_CACHE_ENV]))


def pytest_unconfigure(config):
    made = getattr(config, "made_compilation_cache", None)
    if made:
        shutil.rmtree(made, ignore_errors=True)


def pytest_collection_modifyitems(items):
    """Mark the tests that use a real-data fixture ``real_data``, and the doctests of
    ``SLOW_DOCTESTS`` ``slow``."""
    for item in items:
        if REAL_DATA_FIXTURES & set(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.real_data)
        if item.nodeid in SLOW_DOCTESTS:
            item.add_marker(pytest.mark.slow)


def shared_path(name: str):
    """The folder of a shared real data set, or skip the test with the reason. Tests calling it
    directly carry ``@pytest.mark.real_data``."""
    path = data_root() / name
    if not path.is_dir():
        pytest.skip(f"real data {path} is absent (set JAXSEG_DATA to the shared data folder)")
    return path


@pytest.fixture(scope="session")
def compilation_cache() -> Path:
    """The run's persistent compilation cache (``JAXSEG_CACHE``; see ``pytest_configure``),
    for every ``jaxseg`` process the tests start."""
    return Path(os.environ[SESSION_CACHE_ENV])


@pytest.fixture(scope="session")
def cli_env(compilation_cache) -> dict[str, str]:
    """The environment of a ``jaxseg`` process the tests start: this tree's code, the shared
    compilation cache."""
    root = str(Path(__file__).resolve().parents[1])
    return {**os.environ, "PYTHONPATH": root, "JAXSEG_CACHE": str(compilation_cache)}


@pytest.fixture(scope="session")
def pymaxflow():
    """PyMaxflow (graph cuts, the ``variants`` extra), or skip."""
    return pytest.importorskip("maxflow", reason="graph cuts need PyMaxflow (jaxseg[variants])")


@pytest.fixture(scope="session")
def sklearn():
    """scikit-learn (random forests, the ``variants`` extra), or skip."""
    return pytest.importorskip("sklearn", reason="forests need scikit-learn (jaxseg[variants])")


@pytest.fixture(scope="session")
def synthetic_frames():
    return jaxseg.generate_frames(12, seed=3)


@pytest.fixture(scope="session")
def synthetic_prepared(synthetic_frames):
    return jaxseg.prepare(synthetic_frames)


@pytest.fixture(scope="session")
def synthetic_model(synthetic_prepared):
    frames, features = synthetic_prepared.frames, synthetic_prepared.features
    return jaxseg.fit_model(frames[:6], features[:6])


@pytest.fixture(scope="session")
def bin_b():
    return jaxseg.open_dataset(shared_path(BIN_B))


@pytest.fixture(scope="session")
def pencilcup():
    """apc2016-mit-pencilcup, opened once (its estimated pose is refined by ICP on opening)."""
    return jaxseg.open_dataset(shared_path(PENCILCUP))


@pytest.fixture(scope="session")
def bin_b_prepared(bin_b):
    return jaxseg.prepare([bin_b[index] for index in range(len(bin_b))])
