"""Cost of one training step of ``jaxseg learn`` (forward + backward of the soft F0.5).

    python experiments/benchmark_learning.py [DATA] [--frames 0-7] [--batch 8] [--repeats 9]

A batch of ``--batch`` frames padded to one canvas (apc2016-mit-binB: 640 x 480, 4 objects +
shelf). Prints, per frame, the step as ``jaxseg learn`` runs it (``jaxseg.learn.gradient``: the
hand-written backward pass), the forward pass alone, and plain autodiff of the loss's definition
(``jax.value_and_grad(jaxseg.learn.soft.soft_loss)``; ``--no-plain`` skips its slow compile); the
median and the fastest of ``--repeats`` runs, after one warm-up run.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time

import harness
import jax
import jax.numpy as jnp

import jaxseg
from jaxseg import learn
from jaxseg.console import whole_number
from jaxseg.constants import MAX_REPEATS
from jaxseg.learn import gradient, soft


def seconds(function, repeats: int) -> tuple[float, float]:
    """(median, fastest) wall time of ``function()`` over ``repeats`` runs."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        jax.block_until_ready(function())
        times.append(time.perf_counter() - start)
    return statistics.median(times), min(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", nargs="?", default="apc2016-mit-binB")
    parser.add_argument("--frames", default="0-7")
    parser.add_argument("--batch", type=whole_number(1), default=8)
    parser.add_argument("--repeats", type=whole_number(1, MAX_REPEATS), default=9)
    parser.add_argument("--no-plain", action="store_true")
    args = parser.parse_args()

    dataset = jaxseg.open_dataset(args.data)
    indices = jaxseg.select_frames(dataset, args.frames)
    prepared = jaxseg.prepare([dataset[i] for i in indices])
    model = jaxseg.fit_model(prepared.frames, prepared.features)
    batch = learn.make_batches(prepared, model, batch_size=args.batch)[0]
    options = dict(
        shelf_row=model.shelf_row,
        feature_weights=jnp.asarray(model.feature_weights),
        temperature=learn.TEMPERATURE,
    )
    frames, (_, height, width) = args.batch, batch.canvas.appearance.shape
    print(
        f"{args.data}: batch of {frames} frames on a {height}x{width} padded canvas "
        f"({height - 2 * jaxseg.blur.RADIUS}x{width - 2 * jaxseg.blur.RADIUS} inside the blur's "
        f"margin), {batch.canvas.candidates.shape[1]} candidate slots; ms per frame"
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
        "step, hand-written backward (learn)",
        lambda: gradient.loss_and_grad(model.params, data, **options),
    )
    device_batch = jax.tree.map(jnp.asarray, batch)
    loss = functools.partial(soft.soft_loss, **options)
    forward = jax.jit(loss)
    report("forward only (soft_loss, jit)", lambda: forward(model.params, device_batch))
    if not args.no_plain:
        plain = jax.jit(jax.value_and_grad(loss))
        report("step, plain autodiff of soft_loss", lambda: plain(model.params, device_batch))


if __name__ == "__main__":
    harness.run(main, cache=False)  # it times the first, compiling run
