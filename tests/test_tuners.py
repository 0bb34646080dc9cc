"""experiments/tuners.py, the black-box baselines (skipped without the ``tuners`` extra): the
search space, the samplers' loops on a cheap objective, the anytime curves, and its
cross-validated F0.5 equal to the learn loop's."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("optuna", reason="the tuners need optuna (jaxseg[tuners])")
pytest.importorskip("cmaes", reason="the tuners need cmaes (jaxseg[tuners])")

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))

import tuners  # noqa: E402

from jaxseg import make_params, paper_params  # noqa: E402
from jaxseg.core.params import describe

from .conftest import TRAIN, VALIDATION  # noqa: E402


def test_the_space_is_the_default_learns_parameters_in_a_box_around_the_papers():
    names = tuners.free_names(learn_trust=False)
    assert len(names) == 13 and not any(name.startswith("trust_") for name in names)
    assert len(tuners.free_names(learn_trust=True)) == 19
    x0 = tuners.start_vector(names)
    assert describe(tuners.params_of(names, x0)) == describe(paper_params())
    moved = x0 + np.array([tuners.half_width(n) for n in names])  # the box's upper corner
    natural = describe(tuners.params_of(names, moved))
    assert natural["sigma_hue"] == pytest.approx(12.0, rel=1e-5)  # 3 x 4
    assert natural["shelf_prior"] == pytest.approx(30.0, rel=1e-5)  # 3 x 10
    assert 0.8 < natural["p_uni_color"] < 0.85  # logit(0.2) + 3
    other = make_params(posterior_sigma=2.5)
    assert tuners.start_vector(["posterior_sigma"], other)[0] == pytest.approx(np.log(2.5))


@pytest.mark.slow
@pytest.mark.parametrize("run", [tuners.run_tpe, tuners.run_cmaes], ids=["tpe", "cmaes"])
def test_a_sampler_starts_at_the_paper_stays_in_the_box_and_stops_on_time(run, monkeypatch):
    """On a clock that each objective call moves by 0.02 s (no wall time: a busy machine
    changes nothing), a 0.5 s budget runs about 25 trials."""
    import time
    import types

    x0, low, high = np.zeros(3), -np.ones(3), np.ones(3)
    target = np.array([0.5, -0.3, 0.2])
    clock = [0.0]
    fake_time = types.SimpleNamespace(perf_counter=lambda: clock[0], process_time=time.process_time)
    monkeypatch.setattr(tuners, "time", fake_time)

    def objective(x):
        clock[0] += 0.02
        return float(-np.sum((x - target) ** 2))

    trials = run(objective, x0 + 0.1, low + 0.1, high + 0.1, budget=0.5, seed=0)
    assert 20 <= len(trials) <= 26 and trials[-1]["t"] == pytest.approx(0.5, abs=0.03)
    xs = np.array([trial["x"] for trial in trials])
    assert np.allclose(xs[0], x0 + 0.1)
    assert np.all(xs >= low + 0.1 - 1e-9) and np.all(xs <= high + 0.1 + 1e-9)
    times = [trial["t"] for trial in trials]
    assert times == sorted(times) and len(trials) > 5
    steps = tuners.best_so_far(trials)
    assert [s["cv"] for s in steps] == sorted(s["cv"] for s in steps)
    assert steps[-1]["cv"] == max(trial["cv"] for trial in trials) > trials[0]["cv"]


def test_the_anytime_curve_is_read_at_a_budget():
    steps = [{"t": 1.0, "cv": 0.5}, {"t": 3.0, "cv": 0.6}, {"t": 7.0, "cv": 0.7}]
    assert tuners.best_by(steps, 5.0)["cv"] == 0.6
    assert tuners.best_by(steps, 0.5)["cv"] == 0.5  # before the first: the start
    assert tuners.first_reaching(steps, 0.6) == 3.0
    assert tuners.first_reaching(steps, 0.71) is None


@pytest.mark.slow
def test_its_cross_validation_equals_the_learn_loops(synthetic_prepared):
    from jaxseg.learn.loop import cross_validated_f05

    frames = [*TRAIN, *VALIDATION]
    train = synthetic_prepared._replace(
        frames=[synthetic_prepared.frames[i] for i in frames],
        features=[synthetic_prepared.features[i] for i in frames],
    )
    models = tuners.held_out_models(train)
    params = make_params(shelf_prior=1.5)
    ours = tuners.cross_validated_f05(models, train, params)
    assert ours == cross_validated_f05(models, train, params)
    assert 0.0 < ours < 1.0
