"""Wall time of the default ``jaxseg learn`` (cross-validation included), and the cost of one
training step (forward + backward of the soft F0.5).

    python experiments/benchmark_learning.py [DATA] [--frames 0-7] [--runs 2] [--steps-only]
        [--batch 8] [--repeats 9] [--no-plain] [--no-cli] [--no-steps] [--baseline]

First (unless ``--steps-only``) the default learn: ``python -m jaxseg learn DATA --frames F``
timed as a user runs it, ``--runs`` times (the first run fills the compilation cache where it
was empty; the later ones are the figure to quote), and in this process
``jaxseg.learn_parameters(prepared, LearnConfig())`` with its parts: reading and features,
cross-validation (folds learned and scored), the final descent, with the CPU seconds of all
threads (``--baseline``: the same for the learn before cross-validation). Then, per frame
of a batch of ``--batch`` frames padded to one canvas, the step as ``jaxseg learn`` runs it
(``jaxseg.learn.gradient.loss_and_grad``), the forward pass alone, and plain autodiff of the
loss's definition (``--no-plain`` skips its slow compile): the median and the fastest of
``--repeats`` runs after one warm-up. The load average is printed beside the figures: on a
loaded machine they are upper bounds.
"""

from __future__ import annotations

import argparse
import functools
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import harness
import jax
import jax.numpy as jnp

import jaxseg
from jaxseg import learn
from jaxseg.console import whole_number
from jaxseg.constants import MAX_REPEATS
from jaxseg.learn import gradient, soft


def load() -> str:
    """The 1, 5 and 15 minute load averages, as ``uptime`` gives them."""
    return "load average " + ", ".join(f"{value:.2f}" for value in os.getloadavg())


def seconds(function, repeats: int) -> tuple[float, float]:
    """(median, fastest) wall time of ``function()`` over ``repeats`` runs."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(function())
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def time_cli(data: str, frames: str, runs: int) -> None:
    """``python -m jaxseg learn DATA --frames F -o MODEL`` timed ``runs`` times (wall)."""
    with tempfile.TemporaryDirectory() as folder:
        for run in range(1, runs + 1):
            model = Path(folder) / f"learned-{run}.json"
            command = [sys.executable, "-m", "jaxseg", "-q", "learn", data, "--frames", frames]
            start = time.perf_counter()
            done = subprocess.run([*command, "-o", str(model)], capture_output=True, text=True)
            wall = time.perf_counter() - start
            if done.returncode != 0:
                raise SystemExit(f"jaxseg learn failed: {done.stderr.strip()}")
            summary = done.stdout.strip().splitlines()[-2]
            print(f"jaxseg learn, run {run}: {wall:.1f} s wall ({load()}); {summary}", flush=True)


def time_baseline(prepared) -> None:
    """The learn before cross-validation (``select="early-stop"``, Adam's rate 0.05), twice:
    its CPU seconds beside the default's put the default's wall time on an idle machine in
    proportion to the baseline's measured there."""
    config = learn.LearnConfig(select="early-stop", learning_rate=0.05)
    for run in (1, 2):
        start, cpu = time.perf_counter(), time.process_time()
        learned = learn.learn_parameters(prepared, config)
        total, cpu = time.perf_counter() - start, time.process_time() - cpu
        print(
            f"baseline (early-stop, rate 0.05), run {run} in one process: {total:.1f} s wall, "
            f"{cpu:.1f} s CPU, {len(learned.history) - 1} steps, kept step {learned.best_step} "
            f"({load()})",
            flush=True,
        )


def time_learn(data: str, frames: str, baseline: bool) -> None:
    """``learn_parameters`` with the defaults in this process, by part (and the baseline's)."""
    start = time.perf_counter()
    dataset = jaxseg.open_dataset(data)
    prepared = jaxseg.prepare([dataset[i] for i in jaxseg.select_frames(dataset, frames)])
    read = time.perf_counter() - start
    if baseline:
        time_baseline(prepared)
    for run in (1, 2):
        start, cpu = time.perf_counter(), time.process_time()
        learned = learn.learn_parameters(prepared, learn.LearnConfig())
        total, info = time.perf_counter() - start, learned.model.info
        cpu = time.process_time() - cpu
        print(
            f"learn_parameters, run {run} in one process: {total:.1f} s wall, {cpu:.1f} s CPU "
            f"(all threads; reading and features "
            f"{read:.1f} s before it; cross-validation {info['cv_seconds']:.1f} s, final descent "
            f"{info['final_seconds']:.1f} s, {learned.seconds_per_step:.3f} s per final step); "
            f"chose {info['chosen']!r}, CV gain {info['cv_gain']:+.3f} {info['cv_ci95']} "
            f"({load()})",
            flush=True,
        )


def first_batch(data: str, frames: str | None, batch_size: int):
    """The first learning batch of ``data``'s frames ``frames`` under a model fitted on them,
    the loss's keyword arguments for that model, and its (the paper's) parameters."""
    dataset = jaxseg.open_dataset(data)
    indices = jaxseg.select_frames(dataset, frames)
    prepared = jaxseg.prepare([dataset[i] for i in indices])
    model = jaxseg.fit_model(prepared.frames, prepared.features)
    batch = learn.make_batches(prepared, model, batch_size=batch_size)[0]
    options = dict(
        shelf_row=model.shelf_row,
        feature_weights=jnp.asarray(model.feature_weights),
        temperature=learn.TEMPERATURE,
    )
    return batch, options, model.params


def time_steps(args) -> None:
    from jaxseg.core.blur import RADIUS

    batch, options, params = first_batch(args.data, args.frames, args.batch)
    frames, (_, height, width) = args.batch, batch.canvas.appearance.shape
    print(
        f"{args.data}: batch of {frames} frames on a {height}x{width} padded canvas "
        f"({height - 2 * RADIUS}x{width - 2 * RADIUS} inside the blur's "
        f"margin), {batch.canvas.candidates.shape[1]} candidate slots; ms per frame ({load()})"
    )

    def report(name, function):
        start = time.perf_counter()
        jax.block_until_ready(function())
        compiled = time.perf_counter() - start
        median, fastest = (1000 * s / frames for s in seconds(function, args.repeats))
        print(
            f"{name:<40} median {median:6.1f}, fastest {fastest:6.1f}"
            f"  (first run, with compiling: {compiled:.1f} s)"
        )

    data = gradient.step_data(batch)
    report(
        "step, learn's loss_and_grad",
        lambda: gradient.loss_and_grad(params, data, **options),
    )
    device_batch = jax.tree.map(jnp.asarray, batch)
    loss = functools.partial(soft.soft_loss, **options)
    forward = jax.jit(loss)
    report("forward only (soft_loss, jit)", lambda: forward(params, device_batch))
    if not args.no_plain:
        plain = jax.jit(jax.value_and_grad(loss))
        report("step, plain autodiff of soft_loss", lambda: plain(params, device_batch))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", default="apc2016-mit-binB")
    parser.add_argument("--frames", default="0-7")
    parser.add_argument("--runs", type=whole_number(1, MAX_REPEATS), default=2)
    parser.add_argument("--steps-only", action="store_true", help="only the per-step costs")
    parser.add_argument("--no-cli", action="store_true", help="skip timing the command")
    parser.add_argument("--no-steps", action="store_true", help="skip the per-step costs")
    parser.add_argument(
        "--baseline", action="store_true", help="also time the learn before cross-validation"
    )
    parser.add_argument("--batch", type=whole_number(1), default=8)
    parser.add_argument("--repeats", type=whole_number(1, MAX_REPEATS), default=9)
    parser.add_argument("--no-plain", action="store_true")
    args = parser.parse_args()
    if not args.steps_only:
        if not args.no_cli:
            time_cli(args.data, args.frames, args.runs)
        time_learn(args.data, args.frames, args.baseline)
    if not args.no_steps:
        time_steps(args)


if __name__ == "__main__":
    harness.run(main, cache=False)  # it times the first, compiling run
