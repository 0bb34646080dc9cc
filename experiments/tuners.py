"""Gradient descent on the soft F0.5 against the black-box tuners a user would pick instead:
Optuna's TPE and CMA-ES (the ``cmaes`` package) on the hard F0.5, the same parameters, the same
training frames and cross-validation, at the gradient learn's wall-clock budget and at 5x.

    python experiments/tuners.py                      # binB, pencilcup, a synthetic scene
    python experiments/tuners.py --scenes synthetic --factor 5 --cap 600

Per scene: ``jaxseg.learn_parameters`` with its default ``LearnConfig`` is timed first (its
budget T), after an untimed one-step learn that compiles its gradient (and an untimed
cross-validation that compiles the hard pipeline the tuners use: both start warm); then each
tuner runs for ``factor`` x T (at most ``--cap`` seconds), and its anytime curve is read at T
and at factor x T (neither sampler knows its budget, so the first T seconds of the long run
are the run at T). The objective is the hard pipeline's F0.5 over the training
frames 0-7, each frame segmented by the model of the other seven (as the learn loop's
cross-validation); the test F0.5 (frames 8-14) of each best-so-far point is measured after the
run, off the clock. The search space: the parameters the default learn moves (trust exponents
too with ``--trust``), each unconstrained, in a box around the paper's value (``HALF_WIDTH``).
Needs the ``tuners`` extra (``pip install -e ".[tuners]"``). Writes
experiments/results/tuners/<scene>.json and .png and prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import jaxseg  # noqa: E402
from jaxseg.core.params import SLOTS, paper_params
from jaxseg.runs import Prepared, score_results  # noqa: E402
from jaxseg.scores.metrics import summarize

RESULTS = Path(__file__).resolve().parent / "results" / "tuners"
REAL = {"binB": "apc2016-mit-binB", "pencilcup": "apc2016-mit-pencilcup"}
TRAIN, TEST = range(0, 8), range(8, 15)
SYNTHETIC_SHAPE = (240, 320)  # the synthetic scene's frames: small, so that it runs in minutes
# Half-width of the box around the paper's unconstrained value, by the parameter's kind:
# log sigmas x/÷ 4, logit p_uni +-3 (0.2 -> 0.012 .. 0.83), log shelf prior x/÷ 10.
HALF_WIDTH = {"sigma": np.log(4.0), "p_uni": 3.0, "shelf": np.log(10.0), "trust": np.log(4.0)}

Objective = Callable[[np.ndarray], float]


def half_width(name: str) -> float:
    """The box's half-width for the parameter ``name`` (as ``jaxseg.core.params.SLOTS``)."""
    if name.startswith(("p_uni_", "trust_")):
        return float(HALF_WIDTH[name.rsplit("_", 1)[0]])
    return float(HALF_WIDTH["shelf" if name == "shelf_prior" else "sigma"])


def load_scene(name: str, seed: int = 0) -> tuple[Prepared, Prepared]:
    """(training frames 0-7, test frames 8-14) of a real scene or of a synthetic one."""
    if name == "synthetic":
        frames = list(jaxseg.generate_scene(15, seed=seed, shape=SYNTHETIC_SHAPE))
    else:
        data = jaxseg.open_dataset(REAL[name])
        frames = [data[index] for index in range(15)]
    return jaxseg.prepare([frames[i] for i in TRAIN]), jaxseg.prepare([frames[i] for i in TEST])


def free_names(learn_trust: bool) -> list[str]:
    """The parameters the default learn moves (``frozen_mask`` of its config)."""
    from jaxseg.learn import frozen_mask

    mask = frozen_mask(jaxseg.LearnConfig(learn_trust=learn_trust))
    return [name for name, frozen in mask.items() if not frozen]


def start_vector(names: Sequence[str], params=None) -> np.ndarray:
    """The unconstrained values of ``names`` in ``params`` (default the paper's)."""
    params = paper_params() if params is None else params
    return np.array([float(getattr(params, SLOTS[n][0])[SLOTS[n][1]]) for n in names])


def params_of(names: Sequence[str], vector: np.ndarray):
    """The paper's ``Params`` with the unconstrained values ``vector`` of ``names``."""
    fields = {
        field: np.array(value, np.float64) for field, value in paper_params()._asdict().items()
    }
    for name, value in zip(names, vector):
        field, index = SLOTS[name]
        fields[field][index] = value
    return jaxseg.Params(**{f: jnp.asarray(v, jnp.float32) for f, v in fields.items()})


def held_out_models(train: Prepared) -> list:
    """Per training frame, the model of the other training frames (the learn loop's)."""
    from jaxseg.learn.batches import leave_one_out_models

    return leave_one_out_models(train, jaxseg.fit_model(train.frames, train.features))


def cross_validated_pairs(models, train: Prepared, params) -> list:
    """The hard pipeline's pairs over the training frames, each by the model that did not see it."""
    pairs = []
    for model, frame, features in zip(models, train.frames, train.features):
        segmenter = jaxseg.Segmenter(model.with_params(params))
        pairs += score_results([frame], segmenter.segment([features], [frame.candidates]))
    return pairs


def cross_validated_f05(models, train: Prepared, params) -> float:
    """The F0.5 of ``cross_validated_pairs``: the tuners' objective."""
    return summarize(cross_validated_pairs(models, train, params)).f05


def test_pairs(train: Prepared, test: Prepared, params) -> list:
    """The test frames' pairs of the model fitted on the training frames with ``params``."""
    model = jaxseg.fit_model(train.frames, train.features, params=params)
    return jaxseg.evaluate(model, test).pairs


def test_f05(train: Prepared, test: Prepared, params) -> float:
    return summarize(test_pairs(train, test, params)).f05


def run_gradient(train: Prepared, learn_trust: bool) -> dict:
    """The default learn, timed: its validations (cross-validated F0.5) against seconds."""
    points, start = [], time.perf_counter()

    def heard(step, best: bool) -> None:
        points.append((time.perf_counter() - start, step.step, step.val_f05))

    config = jaxseg.LearnConfig(learn_trust=learn_trust)
    cpu = time.process_time()
    learned = jaxseg.learn_parameters(train, config, on_validation=heard)
    seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
    soft = [s.train_f05 for s in learned.history if np.isfinite(s.train_f05)]
    return {
        "seconds": seconds,
        "cpu_seconds": cpu,
        "validations": [{"t": t, "step": s, "cv": f} for t, s, f in points],
        "best_step": learned.best_step,
        "stopped": learned.stopped,
        "seconds_per_step": learned.seconds_per_step,
        "last_soft_f05": soft[-1] if soft else None,
        "params": learned.model.params,
    }


def run_tpe(objective: Objective, x0, low, high, budget: float, seed: int) -> list[dict]:
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(direction="maximize", sampler=optuna.samplers.TPESampler(seed=seed))
    study.enqueue_trial({f"x{i}": float(v) for i, v in enumerate(x0)})  # the paper's first
    trials, start, cpu = [], time.perf_counter(), time.process_time()
    while time.perf_counter() - start < budget:
        trial = study.ask()
        x = np.array(
            [trial.suggest_float(f"x{i}", lo, hi) for i, (lo, hi) in enumerate(zip(low, high))]
        )
        value = objective(x)
        study.tell(trial, value)
        trials.append({"t": time.perf_counter() - start, "cv": value, "x": x.tolist()})
    trials[-1]["cpu_seconds"] = time.process_time() - cpu
    return trials


def run_cmaes(objective: Objective, x0, low, high, budget: float, seed: int) -> list[dict]:
    """CMA-ES in the box scaled to [-1, 1] per coordinate, from the paper's values (sigma 0.3)."""
    from cmaes import CMA

    centre, half = (low + high) / 2, (high - low) / 2
    optimizer = CMA(
        mean=(x0 - centre) / half, sigma=0.3, bounds=np.tile([-1.0, 1.0], (len(x0), 1)), seed=seed
    )
    trials, start, cpu = [], time.perf_counter(), time.process_time()
    value = objective(x0)  # the paper's first, as TPE's
    trials.append({"t": time.perf_counter() - start, "cv": value, "x": list(map(float, x0))})
    while time.perf_counter() - start < budget:
        told = []
        for _ in range(optimizer.population_size):
            z = optimizer.ask()
            x = centre + half * z
            value = objective(x)
            trials.append({"t": time.perf_counter() - start, "cv": value, "x": x.tolist()})
            told.append((z, -value))
            if time.perf_counter() - start >= budget:
                break
        if len(told) == optimizer.population_size:
            optimizer.tell(told)
    trials[-1]["cpu_seconds"] = time.process_time() - cpu
    return trials


def best_so_far(trials: Sequence[dict]) -> list[dict]:
    """The trials that improved on all before them (the anytime curve's steps)."""
    steps, best = [], -np.inf
    for trial in trials:
        if trial["cv"] > best:
            best = trial["cv"]
            steps.append(trial)
    return steps


def best_by(steps: Sequence[dict], seconds: float) -> dict:
    """The best-so-far point at ``seconds``."""
    return [s for s in steps if s["t"] <= seconds][-1] if steps[0]["t"] <= seconds else steps[0]


def first_reaching(points: Sequence[dict], score: float) -> float | None:
    """The seconds at which a curve first reaches ``score`` (None: never)."""
    return next((p["t"] for p in points if p["cv"] >= score - 1e-12), None)


def note(text: str) -> None:
    print(f"{time.strftime('%H:%M:%S')} {text}", file=sys.stderr, flush=True)


def compare_scene(name: str, factor: float, cap: float, learn_trust: bool, seed: int) -> dict:
    """The whole comparison on one scene (see the module's docstring)."""
    load = {"before": os.getloadavg()}
    train, test = load_scene(name, seed)
    names = free_names(learn_trust)
    x0 = start_vector(names)
    half = np.array([half_width(n) for n in names])
    low, high = x0 - half, x0 + half
    models = held_out_models(train)
    paper_cv = cross_validated_f05(models, train, paper_params())  # compiles: off every clock
    started = time.perf_counter()  # one untimed step compiles the soft loss's gradient
    jaxseg.learn_parameters(train, jaxseg.LearnConfig(steps=1, learn_trust=learn_trust))
    warm_up = time.perf_counter() - started
    gradient = run_gradient(train, learn_trust)
    budget = min(factor * gradient["seconds"], cap)
    note(
        f"{name}: paper CV {paper_cv:.3f}; learn {gradient['seconds']:.0f} s; tuners {budget:.0f} s"
    )
    gradient_cv = cross_validated_f05(models, train, gradient["params"])

    def objective(x):
        return cross_validated_f05(models, train, params_of(names, x))

    tuners = {}
    for tuner, run in (("tpe", run_tpe), ("cmaes", run_cmaes)):
        trials = run(objective, x0, low, high, budget, seed)
        steps = best_so_far(trials)
        for step in steps:  # off the clock
            step["test"] = test_f05(train, test, params_of(names, np.array(step["x"])))
        tuners[tuner] = {
            "cpu_seconds": trials[-1]["cpu_seconds"],
            "trials": len(trials),
            "steps": steps,
            "cv_all": [t["cv"] for t in trials],
        }
        note(f"{name}: {tuner} {len(trials)} trials, best CV {steps[-1]['cv']:.3f}")
    load["after"] = os.getloadavg()
    return {
        "scene": name,
        "parameters": names,
        "box_half_width": dict(zip(names, half.tolist())),
        "paper": {"cv": paper_cv, "test": test_f05(train, test, paper_params())},
        "gradient": {
            **{k: v for k, v in gradient.items() if k != "params"},
            "kept_cv": gradient_cv,
            "test": test_f05(train, test, gradient["params"]),
            "x": start_vector(names, gradient["params"]).tolist(),
        },
        "warm_up_seconds": warm_up,
        "budget_seconds": {"1x": gradient["seconds"], f"{factor:g}x": budget, "cap": cap},
        "tuners": tuners,
        "load_average": load,
    }


def summary(record: dict) -> dict:
    """Per tuner and budget: its best CV, when it got there and that point's test F0.5; when
    the gradient's curve reaches that CV (its validations, then its kept parameters at the
    end); when the tuner reaches the gradient's kept CV."""
    gradient = record["gradient"]
    kept = {"t": gradient["seconds"], "cv": gradient["kept_cv"]}
    curve = [*gradient["validations"], kept]
    (label, budget) = list(record["budget_seconds"].items())[1]
    rows = {}
    for tuner, result in record["tuners"].items():
        for name, seconds in (("1x", min(gradient["seconds"], budget)), (label, budget)):
            best = best_by(result["steps"], seconds)
            rows[f"{tuner} {name}"] = {
                "cv": best["cv"],
                "test": best["test"],
                "seconds_to_best": best["t"],
                "x": best["x"],
                "gradient_reaches_at": first_reaching(curve, best["cv"]),
                "reaches_gradient_at": first_reaching(result["steps"], kept["cv"]),
            }
    return rows


def plot(record: dict, path: Path) -> None:
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6), sharex=True)
    gradient = record["gradient"]
    budgets = list(record["budget_seconds"].values())[:2]
    for axis, key in zip(axes, ("cv", "test")):
        for tuner, result in record["tuners"].items():
            steps = result["steps"]
            end = budgets[1]
            axis.step(
                [s["t"] for s in steps] + [end],
                [s[key] for s in steps] + [steps[-1][key]],
                where="post",
                label=tuner,
            )
        if key == "cv":
            best, ts, ys = -np.inf, [], []
            for v in gradient["validations"]:
                best = max(best, v["cv"])
                ts.append(v["t"])
                ys.append(best)
            axis.step(ts, ys, where="post", label="gradient (validations)", color="k")
        axis.plot(
            [gradient["seconds"]],
            [gradient["kept_cv" if key == "cv" else "test"]],
            "k*",
            ms=10,
            label="gradient, kept",
        )
        axis.axhline(record["paper"][key], color="grey", ls=":", label="paper")
        for b in budgets:
            axis.axvline(b, color="grey", ls="--", lw=0.8)
        axis.set_xscale("symlog", linthresh=1.0)
        axis.set_xlabel("seconds (wall, loaded machine)")
        axis.set_ylabel(
            "cross-validated F0.5 (frames 0-7)" if key == "cv" else "test F0.5 (frames 8-14)"
        )
    axes[0].legend(fontsize=7)
    fig.suptitle(f"{record['scene']}: best-so-far parameters against seconds")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def print_table(records: Sequence[dict]) -> None:
    """Per scene: the paper's, the gradient's and each tuner's best CV / test F0.5, when the
    gradient reaches the tuner's best CV and when the tuner reaches the gradient's."""
    head = f"{'scene':<10} {'tuner':<10} {'CV':>6} {'test':>6}"
    print(f"{head}  {'gradient reaches it':<20} {'reaches gradient':<17}")
    for record in records:
        scene, paper, g = record["scene"], record["paper"], record["gradient"]
        print(f"{scene:<10} {'paper':<10} {paper['cv']:6.3f} {paper['test']:6.3f}")
        took = f"in {g['seconds']:.0f} s, stopped {g['stopped']}"
        print(f"{scene:<10} {'gradient':<10} {g['kept_cv']:6.3f} {g['test']:6.3f}  {took}")
        for tuner, row in record["summary"].items():
            reach, back = (
                "never" if at is None else f"at {at:.0f} s"
                for at in (row["gradient_reaches_at"], row["reaches_gradient_at"])
            )
            print(
                f"{scene:<10} {tuner:<10} {row['cv']:6.3f} {row['test']:6.3f}  {reach:<20} {back}"
            )
        loads = record["load_average"]
        print(f"  load average (1, 5, 15 min): before {loads['before']}, after {loads['after']}")


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenes", default="binB,pencilcup,synthetic")
    parser.add_argument("--factor", type=float, default=5.0, help="the long budget, x the learn's")
    parser.add_argument("--cap", type=float, default=1e9, help="at most this many seconds a tuner")
    parser.add_argument("--trust", action="store_true", help="the trust exponents too (both)")
    parser.add_argument(
        "--seed", type=int, default=0, help="the samplers' (and the synthetic scene's) seed"
    )
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    records = []
    for name in args.scenes.split(","):
        record = compare_scene(name, args.factor, args.cap, args.trust, args.seed)
        record["summary"] = summary(record)
        record["command"] = " ".join(["python experiments/tuners.py", *sys.argv[1:]])
        (args.out / f"{name}.json").write_text(json.dumps(record, indent=1))
        plot(record, args.out / f"{name}.png")
        records.append(record)
        print_table([record])
    if len(records) > 1:
        print_table(records)


if __name__ == "__main__":
    main()
