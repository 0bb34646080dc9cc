"""Where results go (jaxseg.cli.destination): one overwrite rule for every writing command, a lock
that refuses a second writer, a stale lock taken over, the summary line, --resume refusing
another run's frames."""

import dataclasses
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from jaxseg.cli import main
from jaxseg.cli.destination import (
    LOCK_SUFFIX,
    lock_path,
    locked,
    take_lock,
)
from jaxseg.errors import JaxsegError


def _gone_pid() -> int:
    """The pid of a process that has ended."""
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def _write_lock(path: Path, pid: int, host: str | None = None) -> Path:
    lock = lock_path(path)
    owner = {"pid": pid, "host": host or socket.gethostname(), "command": "segment"}
    lock.write_text(json.dumps(owner))
    return lock


@pytest.fixture
def sleeper():
    process = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    yield process.pid
    process.kill()
    process.wait()


def test_a_second_writer_is_refused_naming_the_folder_and_the_process(tmp_path, capsys, sleeper):
    out = tmp_path / "masks"
    lock = _write_lock(out, sleeper)
    for command in (
        ["segment", "model.json", "data", "-o", str(out)],
        ["benchmark", "-o", str(out)],
        ["fit", "data", "-o", str(out)],
    ):
        assert main(["-q", *command]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and f"{out} is being written by process {sleeper}" in err[0], err
    assert lock.is_file() and json.loads(lock.read_text())["pid"] == sleeper  # not ours to take
    assert not out.exists()


def test_a_lock_of_another_host_is_never_taken(tmp_path):
    out = tmp_path / "masks"
    _write_lock(out, 1, host="elsewhere.example")
    with pytest.raises(JaxsegError, match=f"{out} is being written by process 1 on elsewhere"):
        take_lock(out, "segment")


def test_a_stale_lock_is_taken_over_and_the_killed_runs_partial_files_go(tmp_path, capsys):
    out = tmp_path / "masks"
    frame = out / "frame-3"
    frame.mkdir(parents=True)
    (frame / "shelf.png").write_bytes(b"kept")
    partial = frame / ".overlay.png.k2x9q0ab.tmp"  # files.write_bytes' temporary name
    partial.write_bytes(b"half")
    user_file = frame / ".notes.tmp"  # not a name jaxseg makes: stays
    user_file.write_text("mine")
    building = tmp_path / ".masks.partial-ab12cd34"  # io.generic's unfinished data set
    building.mkdir()
    other = tmp_path / ".others.partial-ab12cd34"  # another destination's: stays
    other.mkdir()
    _write_lock(out, _gone_pid())
    with locked(out, "segment"):
        note = capsys.readouterr().err
        assert f"note: took over the lock of {out} from process" in note
        assert "which is gone (stopped or killed); removed 2 partial file(s)" in note
        assert json.loads(lock_path(out).read_text())["pid"] == os.getpid()
    assert not lock_path(out).exists()  # removed at the end
    assert not partial.exists() and not building.exists()
    assert (frame / "shelf.png").read_bytes() == b"kept" and user_file.exists() and other.exists()


def test_a_damaged_lock_counts_as_stale(tmp_path, capsys):
    out = tmp_path / "model.json"
    lock_path(out).write_text("")  # a run killed while making its lock
    with locked(out, "fit"):
        assert "took over the lock of" in capsys.readouterr().err
    assert sorted(path.name for path in tmp_path.iterdir()) == []


def test_no_lock_where_none_can_be_made(tmp_path):
    assert take_lock(tmp_path / "missing" / "out", "segment") is None  # the command says why
    assert lock_path(Path("x" * 250)).name.endswith(LOCK_SUFFIX)
    assert len(lock_path(Path("x" * 250)).name) < 140


def test_a_lock_is_removed_when_the_command_fails(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["-q", "fit", str(tmp_path / "no-data"), "-o", str(out)]) == 2
    assert list(tmp_path.iterdir()) == []


@pytest.fixture
def small_data(tmp_path_factory, synthetic_frames, synthetic_model):
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    folder = tmp_path_factory.mktemp("small")
    data = write_generic_dataset([synthetic_frames[1], synthetic_frames[3]], folder / "two")
    model = folder / "model.json"
    save_model(synthetic_model, model)
    other = folder / "other.json"
    save_model(dataclasses.replace(synthetic_model, info={"note": "another model"}), other)
    return data, model, other


@pytest.mark.slow
def test_every_writing_command_refuses_an_existing_destination_without_force(
    tmp_path, capsys, small_data
):
    data, model, _ = small_data
    file, folder = tmp_path / "there.json", tmp_path / "there"
    file.write_text("mine")
    folder.mkdir()
    (folder / "mine.txt").write_text("mine")
    cases = [
        ["fit", str(data), "-o", str(file)],
        ["learn", str(data), "-o", str(file)],
        ["segment", str(model), str(data), "-o", str(folder)],
        ["segment", str(model), str(data), "-o", str(tmp_path / "new"), "--coco", str(file)],
        ["evaluate", str(model), str(data), "--json", str(file)],
        ["evaluate", str(model), str(data), "--report", str(file)],
        ["demo", "-o", str(folder)],
        ["show", str(data), "-o", str(folder)],
        ["convert", str(data), str(folder)],
        ["convert", str(data), str(file), "--to", "coco"],
        ["import", str(folder), "--color", "*.png", "--intrinsics", "1,1,1,1"],
        ["benchmark", "-o", str(folder)],
        ["info", str(model), "--tables", str(tmp_path / "tables.png")],
    ]
    (tmp_path / "tables.png").write_bytes(b"mine")
    for arguments in cases:
        assert main(["-q", *arguments]) == 2, arguments
        err = capsys.readouterr().err
        assert "--force" in err and len(err.strip().splitlines()) == 1, (arguments, err)
    assert file.read_text() == "mine" and (tmp_path / "tables.png").read_bytes() == b"mine"
    assert sorted(path.name for path in folder.iterdir()) == ["mine.txt"]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["tables.png", "there", "there.json"]


@pytest.mark.slow
def test_resume_refuses_another_model_and_says_which_setting_differs(tmp_path, capsys, small_data):
    data, model, other = small_data
    out = tmp_path / "masks"
    assert main(["-q", "segment", str(model), str(data), "-o", str(out), "--frames", "0"]) == 0
    capsys.readouterr()
    assert main(["-q", "segment", str(other), str(data), "-o", str(out), "--resume"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "was made by another run (different model)" in err[0], err
    assert main(["-q", "segment", str(model), str(data), "-o", str(out), "--seed", "1"]) == 2
    assert "holds an earlier segment run: --resume finishes it" in capsys.readouterr().err
    assert main(["-q", "segment", str(model), str(data), "-o", str(out), "--resume"]) == 0
    printed = capsys.readouterr()
    assert "resuming: 1 of 2 frames are in" in printed.err
    lines = printed.out.strip().splitlines()
    assert lines[-1].startswith("jaxseg segment: done in ") and lines[-1].endswith(
        f" s; results in {out}"
    ), lines


@pytest.mark.slow
def test_the_summary_line_ends_each_writing_command_only(tmp_path, capsys, small_data):
    data, model, _ = small_data
    report = tmp_path / "report.html"
    assert main(["-q", "evaluate", str(model), str(data)]) == 0
    assert "jaxseg evaluate: done" not in capsys.readouterr().out  # it wrote nothing
    assert main(["-q", "evaluate", str(model), str(data), "--report", str(report)]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("jaxseg evaluate: done in ") and last.endswith(f"results in {report}")
    dest = tmp_path / "copy"
    assert main(["-q", "convert", str(data), str(dest)]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert last.startswith("jaxseg convert: done in ") and last.endswith(f"results in {dest}")
    assert not lock_path(dest).exists() and not lock_path(report).exists()
