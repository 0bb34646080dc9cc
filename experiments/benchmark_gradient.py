"""Cost of one training step's loss and gradient: JAX autodiff of the soft loss, with and without
the custom transposes, against the hand-written backward pass it replaced.

    python experiments/benchmark_gradient.py [DATA] [--frames 0-7] [--batch 8] [--repeats 9]
        [--hand-written COMMIT] [--no-plain] [--one-jit]

One batch of ``--batch`` real frames on one canvas (apc2016-mit-binB: 640 x 480, 4 objects +
shelf), the model's own parameters. Variants, each compiled first, then timed in turns (one step
of each per round, so that a loaded machine slows them alike); prints each one's median and
fastest ms per frame and the ratio of the medians to the hand-written pass's:

- hand-written: ``jaxseg/learn/gradient.py`` as it was at ``--hand-written`` (default 11aeece,
  its last commit), loaded from git;
- autodiff + custom_vjp: ``jaxseg.learn.soft.loss_and_grad`` as ``jaxseg learn`` runs it
  (``jax.value_and_grad(soft_loss)``, its stages jit-compiled one by one);
- plain autodiff: the same stages with the lookup and the blur's two passes left to JAX's own
  transposes (``--no-plain`` skips it);
- with ``--one-jit`` (minutes of compiling): autodiff + custom_vjp, and plain autodiff, each
  under one ``jax.jit``.
"""

from __future__ import annotations

import argparse
import functools
import importlib.util
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import harness
import jax
import numpy as np
from benchmark_learning import first_batch

from jaxseg.console import whole_number
from jaxseg.constants import MAX_REPEATS
from jaxseg.core.blur import RADIUS, correlate, gaussian_kernel
from jaxseg.learn import soft, vjp

ROOT = Path(__file__).resolve().parent.parent
HAND_WRITTEN_COMMIT = "11aeece"
MOVED = {"blur": "core.blur", "params": "core.params", "posterior": "core.posterior"}


def hand_written(commit: str):
    """The hand-written gradient module as it was at ``commit`` (imported inside jaxseg.learn,
    so that its relative imports resolve)."""
    source = subprocess.run(
        ["git", "show", f"{commit}:jaxseg/learn/gradient.py"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for old, new in MOVED.items():  # the modules that have since moved into subpackages
        source = source.replace(f"from ..{old} import", f"from ..{new} import")
    name = "jaxseg.learn._hand_written_benchmark"
    spec = importlib.util.spec_from_loader(name, loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "jaxseg.learn"
    sys.modules[name] = module
    exec(compile(source, f"{commit}:jaxseg/learn/gradient.py", "exec"), module.__dict__)
    return module


def plain_linear_maps():
    """The lookup and the blur as jit-compiled stages of plain JAX (the blur's passes apart, as
    ``vjp.blur``'s), for JAX to transpose."""

    def one_pass(axis):
        def passes(planes, sigma):
            taps = gaussian_kernel(sigma, RADIUS)
            return tuple(tuple(correlate(x, taps, axis) for x in p) for p in planes)

        return vjp.shift_add_jit(passes)

    horizontal, vertical = one_pass(-1), one_pass(-2)
    return vjp.shift_add_jit(vjp.joint_planes), lambda x, s: vertical(horizontal(x, s), s)


def largest_difference(a, b) -> float:
    """The largest entry of |a - b| over two (loss, gradient) results."""
    pairs = zip(jax.tree.leaves(a), jax.tree.leaves(b), strict=True)
    return max(float(np.abs(np.asarray(x) - np.asarray(y)).max()) for x, y in pairs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", default="apc2016-mit-binB")
    parser.add_argument("--frames", default="0-7")
    parser.add_argument("--batch", type=whole_number(1), default=8)
    parser.add_argument("--repeats", type=whole_number(1, MAX_REPEATS), default=9)
    parser.add_argument("--hand-written", default=HAND_WRITTEN_COMMIT, metavar="COMMIT")
    parser.add_argument("--no-plain", action="store_true")
    parser.add_argument("--one-jit", action="store_true")
    args = parser.parse_args()

    batch, options, params = first_batch(args.data, args.frames, args.batch)
    frames, (_, height, width) = len(batch.targets), batch.canvas.appearance.shape
    print(
        f"{args.data}: batch of {frames} frames on a {height}x{width} padded canvas, "
        f"{batch.canvas.candidates.shape[1]} candidate slots; load average "
        f"{' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )

    old = hand_written(args.hand_written)
    old_data, data = old.step_data(batch), soft.step_data(batch)
    variants = {
        f"hand-written ({args.hand_written})": lambda: old.loss_and_grad(
            params, old_data, **options
        ),
        "autodiff + custom_vjp (learn)": lambda: soft.loss_and_grad(params, data, **options),
    }
    if not args.no_plain:
        plain_staged = functools.partial(soft.soft_loss, linear=plain_linear_maps(), **options)
        variants["plain autodiff"] = lambda: jax.value_and_grad(plain_staged)(params, data)
    if args.one_jit:
        one_jit = jax.jit(functools.partial(soft.loss_and_grad, **options))
        variants["autodiff + custom_vjp, one jit"] = lambda: one_jit(params, data)
        plain_loss = functools.partial(
            soft.soft_loss, linear=(vjp.joint_planes, vjp.blur_planes), **options
        )
        plain = jax.jit(jax.value_and_grad(plain_loss))
        variants["plain autodiff, one jit"] = lambda: plain(params, data)

    reference = None
    for name, step in variants.items():
        start = time.perf_counter()
        result = jax.block_until_ready(step())
        compiling = time.perf_counter() - start
        reference = reference or result
        print(
            f"{name:<36} first run {compiling:5.1f} s; largest difference from the "
            f"hand-written result {largest_difference(result, reference):.2e}"
        )
    times = {name: [] for name in variants}
    for _ in range(args.repeats):
        for name, step in variants.items():
            start = time.perf_counter()
            jax.block_until_ready(step())
            times[name].append(1000 * (time.perf_counter() - start) / frames)
    base = statistics.median(next(iter(times.values())))
    print(f"ms per frame over {args.repeats} rounds (median, fastest; median / hand-written):")
    for name, values in times.items():
        median = statistics.median(values)
        print(f"  {name:<36} {median:7.1f} {min(values):7.1f}   x{median / base:.2f}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    harness.run(main, cache=False)  # it times the first, compiling run
