"""Is `jaxseg segment`'s memory flat over a long run? Writes N tiny synthetic frames as a generic
data set, fits a model on a few, runs `python -m jaxseg segment` on all of them and samples the
process's resident memory (VmRSS) against the frames written so far; prints RSS after the first
chunk and at the end, and writes the samples as JSON.

    python experiments/memory_long_run.py --frames 2000 --size 96x72
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BATCH = 100  # frames generated at a time (each batch its own seed: unique names)


def frames_stream(count: int, shape: tuple[int, int]):
    """``count`` synthetic frames of ``shape``, generated a batch at a time."""
    from jaxseg import generate_frames

    made, seed = 0, 1000
    while made < count:
        batch = generate_frames(min(BATCH, count - made), seed=seed, shape=shape)
        yield from batch
        made, seed = made + len(batch), seed + 1


def rss_mib(pid: int) -> float | None:
    """The resident memory of process ``pid`` in MiB (None once it has ended)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    lines = [line for line in status.splitlines() if line.startswith("VmRSS:")]
    return int(lines[0].split()[1]) / 1024 if lines else None  # none: ended, not yet reaped


def frames_done(output: Path) -> int:
    """How many frame folders of ``output`` hold their record (written last)."""
    try:
        return sum(
            1 for entry in os.scandir(output) if os.path.exists(Path(entry) / "settings.json")
        )
    except OSError:
        return 0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=2000)
    parser.add_argument("--size", default="96x72", help="WIDTHxHEIGHT")
    parser.add_argument("--every", type=float, default=0.5, help="seconds between samples")
    parser.add_argument("--out", default="experiments/results/memory_long_run.json")
    args = parser.parse_args()
    width, height = (int(side) for side in args.size.split("x"))
    import jaxseg
    from jaxseg.io import write_generic_dataset

    with tempfile.TemporaryDirectory(prefix="jaxseg-memory-") as scratch:
        scratch = Path(scratch)
        start = time.perf_counter()
        data = write_generic_dataset(frames_stream(args.frames, (height, width)), scratch / "data")
        seconds = time.perf_counter() - start
        print(f"wrote {args.frames} frames of {width}x{height} in {seconds:.0f} s")
        training = jaxseg.generate_frames(12, seed=1, shape=(height, width))
        prepared = jaxseg.prepare(training)
        model = jaxseg.fit_model(training, prepared.features)
        jaxseg.save_model(model, scratch / "model.json")
        output = scratch / "masks"
        command = [sys.executable, "-m", "jaxseg", "-q", "segment", str(scratch / "model.json")]
        command += [str(data), "-o", str(output)]
        process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        samples, started = [], time.perf_counter()
        while process.poll() is None:
            rss = rss_mib(process.pid)
            if rss is not None:
                samples.append((time.perf_counter() - started, frames_done(output), rss))
            time.sleep(args.every)
        out, err = process.communicate()
        if process.returncode != 0:
            sys.exit(f"segment failed ({process.returncode}): {err.decode()[-2000:]}")
    running = [sample for sample in samples if sample[1] > 0]
    first = next((s for s in running if s[1] >= 32), running[0])  # after the first chunk
    last = running[-1]
    peak = max(sample[2] for sample in running)
    print(out.decode().strip().splitlines()[-1])
    for share in (0.25, 0.5, 0.75):
        at = next(s for s in running if s[1] >= share * last[1])
        print(f"  RSS after {at[1]} frames: {at[2]:.0f} MiB")
    print(
        f"RSS after {first[1]} frames: {first[2]:.0f} MiB; after {last[1]} frames: {last[2]:.0f} "
        f"MiB ({last[2] - first[2]:+.0f} MiB); peak {peak:.0f} MiB; "
        f"{len(samples)} samples, every {args.every} s"
    )
    result = {
        "frames": args.frames,
        "size": args.size,
        "rss_first_mib": first[2],
        "frames_at_first": first[1],
        "rss_last_mib": last[2],
        "frames_at_last": last[1],
        "rss_peak_mib": peak,
        "load_average": os.getloadavg(),
        "samples": [list(sample) for sample in samples],
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1))
    print(f"samples -> {args.out}")


if __name__ == "__main__":
    main()
