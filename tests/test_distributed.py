"""Segmenting on a Dask cluster (jaxseg.distributed): one local cluster of two worker processes
for the module. The folders and records equal a local run's; a worker killed mid-run costs no
frame; a worker running other jaxseg code is refused; a bad frame fails alone, by name; an
interrupt cancels the cluster's work, and either kind of run resumes the other."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

import jaxseg
from jaxseg import console, save_model
from jaxseg.cli import main
from jaxseg.io import write_generic_dataset
from jaxseg.runs import FRAME_SETTINGS, records

from .fuzzing import load_scale

distributed = pytest.importorskip("distributed", reason="needs Dask (jaxseg[distributed])")
jaxseg_distributed = pytest.importorskip("jaxseg.distributed")
from jaxseg.distributed import driver, plugin, tasks  # noqa: E402

pytestmark = pytest.mark.slow
REPO = Path(__file__).resolve().parents[1]
THREE_CANDIDATES = (1, 5, 7)  # of the synthetic frames
OPTIONS = ["--extra-candidates", "1"]  # drawn per place in the selection: the task carries it


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """The compilation cache of the module's processes: the local run compiles, the workers
    find its programs (the same XLA settings, the same host)."""
    return tmp_path_factory.mktemp("cache")


@pytest.fixture(scope="module")
def cluster(tmp_path_factory, cache, local_run):
    """Two single-threaded worker processes (started after the local run has filled the
    compilation cache); each finished task notes its frame in ``counts``
    (``tasks.COUNT_ENV``)."""
    counts = tmp_path_factory.mktemp("counts")
    with pytest.MonkeyPatch.context() as patch:  # what the worker processes start with
        patch.setenv(tasks.COUNT_ENV, str(counts))
        patch.setenv(console.CACHE_ENV, str(cache))
        local = jaxseg_distributed.cluster.local_cluster(2)
    with local, distributed.Client(local, set_as_default=False) as client:
        yield local.scheduler_address, client, counts


@pytest.fixture(scope="module")
def files(tmp_path_factory, synthetic_frames, synthetic_model):
    """A generic data set of 9 synthetic frames (those of ``THREE_CANDIDATES``, three times
    under other names: one canvas shape to compile) and a model file."""
    folder = tmp_path_factory.mktemp("files")
    frames = [
        dataclasses.replace(synthetic_frames[index], name=f"copy{copy}-{index}")
        for copy in range(3)
        for index in THREE_CANDIDATES
    ]
    data = write_generic_dataset(frames, folder / "data")
    model = folder / "model.json"
    save_model(synthetic_model, model)
    return data, model


@pytest.fixture(scope="module")
def local_run(files, cache, tmp_path_factory):
    """A local ``jaxseg segment`` and ``jaxseg evaluate --json`` of the data set, in a process
    of its own that then says whether it imported Dask; (the output folder, the scores)."""
    data, model = files
    folder = tmp_path_factory.mktemp("local")
    output, scores = folder / "masks", folder / "scores.json"
    common = f"{str(model)!r}, {str(data)!r}, *{OPTIONS!r}"
    code = (
        "import sys\n"
        "from jaxseg.cli import main\n"
        f"status = main(['-q', 'segment', {common}, '-o', {str(output)!r}])\n"
        f"status += main(['-q', 'evaluate', {common}, '--json', {str(scores)!r}])\n"
        "print(status, sorted({'dask', 'distributed'} & set(sys.modules)))\n"
    )
    environ = {
        **os.environ,
        "PYTHONPATH": str(REPO),
        console.CACHE_ENV: str(plugin.host_cache_dir(cache, socket.gethostname())),
        "XLA_FLAGS": plugin.local_worker_environ()["XLA_FLAGS"],
    }
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=environ, timeout=300
    )
    assert done.stdout.splitlines()[-1:] == ["0 []"], done.stdout + done.stderr  # no Dask
    return output, timeless(json.loads(scores.read_text()))


def timeless(scores: dict) -> dict:
    """An evaluation's JSON without its timings."""
    return {key: value for key, value in scores.items() if "seconds" not in key}


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` by relative path, with its bytes."""
    return {
        path.relative_to(folder).as_posix(): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


def segment(files, output: Path, scheduler: str, *more: str) -> int:
    data, model = files
    arguments = ["-q", "segment", str(model), str(data), "-o", str(output), *OPTIONS]
    return main([*arguments, "--scheduler", scheduler, *more])


def test_a_cluster_writes_what_a_local_run_writes(cluster, files, local_run, tmp_path, capsys):
    scheduler, _, _ = cluster
    output = tmp_path / "masks"
    assert segment(files, output, scheduler) == 0
    assert "segmented 9 frames" in capsys.readouterr().out
    made, expected = tree(output), tree(local_run[0])
    assert len(expected) > 9 * 3 and made == expected  # masks, overlays, records: bytes
    data, model = files
    report = tmp_path / "scores.json"
    arguments = ["-q", "evaluate", str(model), str(data), "--json", str(report), *OPTIONS]
    assert main([*arguments, "--scheduler", scheduler]) == 0
    scores = timeless(json.loads(report.read_text()))
    assert scores == local_run[1] and scores["n_pairs"] > 10


def test_a_worker_killed_mid_run_costs_no_frame(cluster, files, local_run, tmp_path, monkeypatch):
    """SIGKILL of a worker after the driver wrote three frames: every frame is written once,
    as a local run writes it, and no frame written before the kill runs again (its task was
    released). A frame whose result was still on the killed worker runs twice."""
    scheduler, client, counts = cluster
    for marker in counts.iterdir():
        marker.unlink()
    victim = sorted(client.run(os.getpid).values())[0]
    write, writes, before = driver.write_frame, [], []

    def write_then_kill(output, name, files):
        write(output, name, files)
        writes.append(name)
        if len(writes) == 3:
            os.kill(victim, signal.SIGKILL)
            before.extend(writes)

    monkeypatch.setattr(driver, "write_frame", write_then_kill)
    output = tmp_path / "masks"
    assert segment(files, output, scheduler) == 0
    executions = {}
    for marker in counts.iterdir():
        name = marker.name.split(".")[0]
        executions[name] = executions.get(name, 0) + 1
    names = sorted({path.split("/")[0] for path in tree(local_run[0]) if "/" in path})
    print(f"killed a worker after {before}; executions per frame: {executions}")
    assert len(before) == 3 and len(names) == 9  # the kill came mid-run
    assert sorted(writes) == names  # every frame written exactly once
    assert tree(output) == tree(local_run[0])
    assert set(executions) == set(names) and max(executions.values()) <= 2
    assert all(executions[name] == 1 for name in before)  # released: never run again


def test_a_worker_running_other_jaxseg_code_is_refused(files, tmp_path, capsys):
    copy = tmp_path / "other"
    (copy / "jaxseg").mkdir(parents=True)
    for path in (REPO / "jaxseg").rglob("*.py"):
        target = copy / "jaxseg" / path.relative_to(REPO / "jaxseg")
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_bytes(path.read_bytes())
    edited = copy / "jaxseg" / "segments" / "shapes.py"
    edited.write_text(edited.read_text() + "\n# an edit: other masks, maybe\n")
    with distributed.LocalCluster(
        n_workers=0, dashboard_address=":0", silence_logs=50
    ) as scheduler:
        environ = {**os.environ, "PYTHONPATH": str(copy), console.CACHE_ENV: "off"}
        worker = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "distributed.cli.dask_worker",
                scheduler.scheduler_address,
                "--nthreads",
                "1",
                "--no-nanny",
                "--no-dashboard",
            ],
            env=environ,
            cwd=copy,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )  # fmt: skip (its working folder first on sys.path: jaxseg from the copy)
        try:
            output = tmp_path / "masks"
            assert segment(files, output, scheduler.scheduler_address) == 2
        finally:
            worker.terminate()
            worker.wait(30)
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and "runs other jaxseg code than this driver" in error[0], error
    assert error[0].startswith("jaxseg: error: worker tcp://")
    assert not output.exists()  # refused before anything was written


def test_a_bad_frame_fails_alone_by_name(cluster, files, synthetic_frames, tmp_path, capsys):
    scheduler, _, _ = cluster
    data, model = files
    broken = tmp_path / "broken"
    frames = [synthetic_frames[index] for index in THREE_CANDIDATES]
    bad = frames[1].name
    write_generic_dataset(frames, broken)
    folder = broken / "frames" / bad
    colour = folder / json.loads((folder / "frame.json").read_text())["color"]
    colour.write_bytes(b"not a PNG")
    output = tmp_path / "masks"
    assert segment((broken, model), output, scheduler) == 2
    error = capsys.readouterr().err
    assert f"1 frame of 3 failed ({bad}: cannot decode image {colour}" in error, error
    written = sorted(path.parent.name for path in output.glob(f"*/{FRAME_SETTINGS}"))
    assert written == sorted(frame.name for frame in frames if frame.name != bad)
    assert not (output / bad).exists()


def test_an_interrupt_cancels_the_cluster_work_of_the_run(cluster, files, tmp_path):
    scheduler, client, _ = cluster
    data, model = files
    dataset = jaxseg.open_dataset(data)
    segmenter = jaxseg.Segmenter(jaxseg.load_model(model))
    steps = []

    def interrupt_at_the_second_frame(count):
        steps.append(count)
        if len(steps) == 2:
            raise KeyboardInterrupt

    here = jaxseg_distributed.Cluster(client, {}, ())  # a client that stays connected
    files = jaxseg.runs.FileOptions({"made": "here"})
    plan = jaxseg.runs.RunPlan(dataset, tuple(range(9)), segmenter, output=tmp_path, files=files)
    with pytest.raises(KeyboardInterrupt):
        jaxseg_distributed.segment_on_cluster(here, plan, progress=interrupt_at_the_second_frame)

    def jaxseg_tasks(dask_scheduler):
        return [key for key in dask_scheduler.tasks if str(key).startswith("jaxseg-")]

    deadline = time.monotonic() + 20 * load_scale()  # a backstop, longer on a busy machine
    while client.run_on_scheduler(jaxseg_tasks) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert client.run_on_scheduler(jaxseg_tasks) == []  # cancelled, the client still there
    assert len(list(tmp_path.glob(f"*/{FRAME_SETTINGS}"))) == 2


def test_a_stopped_run_resumes_across_modes(
    cluster, files, local_run, tmp_path, monkeypatch, capsys
):
    scheduler, _, _ = cluster
    write, stopped = driver.write_frame, []

    def stop_after_two_frames(output, name, files):
        write(output, name, files)
        stopped.append(name)
        if len(stopped) == 2:
            console.STOP_SIGNALS.append(signal.SIGINT)  # Ctrl-C, as the handler notes it

    monkeypatch.setattr(driver, "write_frame", stop_after_two_frames)
    monkeypatch.setattr(console, "STOP_SIGNALS", [])
    output = tmp_path / "masks"
    assert segment(files, output, scheduler) == console.INTERRUPTED
    assert "note: 2 frames of this run are in" in capsys.readouterr().err
    monkeypatch.setattr(console, "STOP_SIGNALS", [])
    made = sorted(path.parent.name for path in output.glob(f"*/{FRAME_SETTINGS}"))
    assert made == sorted(stopped) and len(list(output.glob("*/"))) == 2  # whole frames only
    data, model = files
    local = ["-q", "segment", str(model), str(data), "-o", str(output), *OPTIONS, "--resume"]
    assert main(local) == 0  # resumed here
    assert tree(output) == tree(local_run[0])

    png_bytes, overlays = records.png_bytes, []

    def stop_at_the_third_overlay(image, name, **options):
        if name == "overlay.png":
            overlays.append(name)
            if len(overlays) == 3:
                raise KeyboardInterrupt
        return png_bytes(image, name, **options)

    again = tmp_path / "again"
    monkeypatch.setattr(records, "png_bytes", stop_at_the_third_overlay)
    local[5] = str(again)
    assert main(local) == console.INTERRUPTED  # stopped here
    monkeypatch.setattr(records, "png_bytes", png_bytes)
    assert segment(files, again, scheduler, "--resume") == 0  # resumed on the cluster
    assert tree(again) == tree(local_run[0])


def test_without_dask_the_options_end_with_the_install_line(files, tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed fails
    for name in [name for name in sys.modules if name.startswith("jaxseg.distributed")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.delattr(jaxseg, "distributed")
    output = tmp_path / "masks"
    assert segment(files, output, "tcp://127.0.0.1:1") == 2
    error = capsys.readouterr().err.strip()
    assert error == (
        "jaxseg: error: running on a Dask cluster needs Dask: pip install 'jaxseg[distributed]'"
    )
    assert not output.exists()


def test_posteriors_and_error_maps_on_a_cluster_equal_a_local_run(cluster, files, tmp_path):
    scheduler, _, _ = cluster
    data, model = files
    more = ["--frames", "0-2", "--posteriors", "--error-map"]
    local = ["-q", "segment", str(model), str(data), *OPTIONS, *more]
    assert main([*local, "-o", str(tmp_path / "local")]) == 0
    assert segment(files, tmp_path / "cluster", scheduler, *more) == 0
    made, expected = tree(tmp_path / "cluster"), tree(tmp_path / "local")
    assert any(name.endswith(records.POSTERIORS) for name in expected)
    assert made == expected


@pytest.mark.parametrize("option", ["--report", "--coco"])
def test_what_needs_every_result_on_one_machine_is_refused_on_a_cluster(
    files, tmp_path, capsys, option
):
    data, model = files
    verb = "evaluate" if option == "--report" else "segment"
    arguments = ["-q", verb, str(model), str(data), option, str(tmp_path / "out.x")]
    arguments += ["-o", str(tmp_path / "masks")] if verb == "segment" else []
    assert main([*arguments, "--workers", "2"]) == 2
    assert f"{option} runs locally only" in capsys.readouterr().err
    assert not (tmp_path / "out.x").exists()
