"""Faults a long run meets: a full disk mid-run, a corrupt frame in the middle of a data set, and
SIGKILL at chosen points of every writing command (no torn file; resume or rerun gives the clean
run's files, byte for byte)."""

import errno
import json
import os
import re
import zlib
from pathlib import Path

import numpy as np
import pytest

from jaxseg import files
from jaxseg.cli import main
from jaxseg.runs import FRAME_SETTINGS, plan

from .conftest import FEW_CANDIDATES
from .kill_driver import Runner


def _files(folder: Path) -> list[str]:
    return sorted(str(path.relative_to(folder)) for path in folder.rglob("*"))


def _same_tree(got: Path, want: Path) -> None:
    assert _files(got) == _files(want)
    for name in _files(want):
        if (want / name).is_file():
            assert (got / name).read_bytes() == (want / name).read_bytes(), name


@pytest.fixture
def five(tmp_path, synthetic_frames, synthetic_model, monkeypatch):
    """Five frames as a generic data set, a model, and a clean segment run of them."""
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    data = write_generic_dataset([synthetic_frames[i] for i in FEW_CANDIDATES], tmp_path / "five")
    model = tmp_path / "model.json"
    save_model(synthetic_model, model)
    monkeypatch.setattr(plan, "SEGMENT_CHUNK", 2)
    clean = tmp_path / "clean"
    assert main(["-q", "segment", str(model), str(data), "-o", str(clean)]) == 0
    return data, model, clean


def _written_paths(monkeypatch, run) -> list[Path]:
    """The files ``run()`` writes, in order (each through files.write_bytes once)."""
    paths, real = [], files.write_bytes

    def recorder(path, data, **options):
        paths.append(Path(path))
        real(path, data, **options)

    from jaxseg.runs import records

    monkeypatch.setattr(files, "write_bytes", recorder)
    monkeypatch.setattr(records, "write_bytes", recorder)  # a frame's files: runs.write_frame
    run()
    monkeypatch.setattr(files, "write_bytes", real)
    monkeypatch.setattr(records, "write_bytes", real)
    return paths


@pytest.mark.slow
def test_a_full_disk_mid_run_stops_in_one_line_and_resume_completes_it(
    tmp_path, capsys, monkeypatch, five
):
    data, model, clean = five
    out = tmp_path / "out"
    segment = ["-q", "segment", str(model), str(data), "-o", str(out)]
    trial = tmp_path / "trial"
    order = _written_paths(
        monkeypatch, lambda: main(["-q", "segment", str(model), str(data), "-o", str(trial)])
    )
    records = [place for place, path in enumerate(order) if path.name == FRAME_SETTINGS]
    real = files.fill_temporary
    for fail_at in (records[1], records[2] + 2):  # a frame's record; a mask of the next frame
        calls = []

        def full_disk(handle, payload, durable, fail_at=fail_at):
            calls.append(1)
            if len(calls) > fail_at:
                with os.fdopen(handle, "wb") as stream:
                    stream.write(payload[: len(payload) // 2])  # half written, then full
                raise OSError(errno.ENOSPC, "No space left on device")
            real(handle, payload, durable)

        monkeypatch.setattr(files, "fill_temporary", full_disk)
        capsys.readouterr()
        assert main([*segment, "--resume"]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        err = [line for line in err if not line.startswith("resuming: ")]
        assert len(err) == 1 and "No space left on device: free some space" in err[0], err
        assert err[0].startswith("jaxseg: error: cannot write ")
        monkeypatch.setattr(files, "fill_temporary", real)
        assert not [name for name in _files(out) if name.endswith(".tmp")]
        assert not list(tmp_path.glob(".out*"))  # no lock left behind
        done = [path.parent.name for path in out.glob(f"*/{FRAME_SETTINGS}")]
        assert 0 < len(done) < 5
        for name in done:  # a frame that looks done is done: the clean run's files
            _same_tree(out / name, clean / name)
    assert main([*segment, "--resume"]) == 0
    _same_tree(out, clean)


@pytest.mark.slow
def test_a_corrupt_frame_in_the_middle_fails_alone(tmp_path, capsys, five):
    data, model, clean = five
    names = sorted(path.name for path in (data / "frames").iterdir())
    broken = names[2]
    info = json.loads((data / "frames" / broken / "frame.json").read_text())
    colour = data / "frames" / broken / info["color"]
    whole = colour.read_bytes()
    colour.write_bytes(whole[: len(whole) // 2])  # truncated
    out = tmp_path / "out"
    segment = ["-q", "segment", str(model), str(data), "-o", str(out)]
    assert main(segment) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"jaxseg: warning: frame {broken} not segmented: {colour}: truncated PNG (no IEND chunk "
        "at its end)",
        f"jaxseg: error: 1 of 5 frames could not be read and were not segmented ({broken}); "
        "the others were written",
    ], err
    assert sorted(path.parent.name for path in out.glob(f"*/{FRAME_SETTINGS}")) == [
        name for name in names if name != broken
    ]
    for name in names:
        if name != broken:
            _same_tree(out / name, clean / name)
    colour.write_bytes(whole)
    assert main([*segment, "--resume"]) == 0
    assert "resuming: 4 of 5 frames" in capsys.readouterr().err
    _same_tree(out, clean)


def test_a_corrupt_image_is_refused_before_decoding(tmp_path):
    import cv2

    ok, encoded = cv2.imencode(".png", np.zeros((8, 8, 3), np.uint8))
    png = tmp_path / "a.png"
    for damaged in (encoded.tobytes()[:-12], encoded.tobytes()[:30]):
        png.write_bytes(damaged)
        with pytest.raises(Exception, match="truncated PNG|cannot decode"):
            files.read_rgb(png)


# SIGKILL at chosen points: tests/kill_driver.py runs the command in a process of its own (a child
# forked from a server that has imported JAX) and kills it at its N-th file write (before writing
# it, or half way through its temporary file). The clean run and the reruns after a kill run here
# (``main``): what is tested of them is their files and their words, not the process.


@pytest.fixture(scope="module")
def runner(tmp_path_factory):
    runner = Runner(tmp_path_factory.mktemp("kill-logs"))
    yield runner
    runner.close()


def _counted_run(arguments, monkeypatch) -> int:
    """Run ``jaxseg ARGUMENTS`` here; the number of files it wrote."""
    real, calls = files.fill_temporary, []

    def counted(handle, data, durable):
        calls.append(1)
        real(handle, data, durable)

    monkeypatch.setattr(files, "fill_temporary", counted)
    assert main(arguments) == 0
    monkeypatch.setattr(files, "fill_temporary", real)
    return len(calls)


def _no_torn_files(dest: Path, clean: Path) -> None:
    """Every file of ``dest`` under its final name is the clean run's, byte for byte (a JSON
    record of a time aside); the others are jaxseg's temporary names only."""
    for name in _files(dest):
        path = dest / name
        if path.is_dir() or path.name.endswith(".tmp"):
            continue
        assert (clean / name).is_file(), name
        assert _comparable(path) == _comparable(clean / name), name


def _comparable(path: Path):
    if path.suffix == ".json":
        return _without_times(json.loads(path.read_text()))
    return path.read_bytes()


def _without_times(value):
    """A JSON value less the keys that record times or durations (they differ run to run)."""
    if isinstance(value, dict):
        return {
            key: _without_times(item)
            for key, item in value.items()
            if not any(word in key for word in ("seconds", "time", "date", "wall"))
        }
    if isinstance(value, list):
        return [_without_times(item) for item in value]
    return value


@pytest.fixture(scope="module")
def kill_inputs(tmp_path_factory, synthetic_frames, synthetic_model):
    """Three frames as a generic data set, a model, and two frames as a user's own PNGs."""
    from jaxseg import save_model
    from jaxseg.io import write_generic_dataset

    root = tmp_path_factory.mktemp("kill-inputs")
    data = write_generic_dataset([synthetic_frames[i] for i in (0, 2, 3)], root / "data")
    model = root / "model.json"
    save_model(synthetic_model, model)
    _own_frames(root / "own", synthetic_frames[:2])
    return data, model, root / "own"


def _commands(colours: Path, data: Path, model: Path, dest: Path) -> dict[str, list[str]]:
    return {
        "segment": ["segment", str(model), str(data), "-o", str(dest)],
        "fit": ["fit", str(data), "-o", str(dest)],
        "learn": [  # early stopping: its files are those of cross-validation, its compile less
            "learn",
            str(data),
            "--steps",
            "2",
            "--select",
            "early-stop",
            "--val-frames",
            "2",
            "--frames",
            "0-1",
            "-o",
            str(dest),
        ],
        "convert": ["convert", str(data), str(dest)],
        "benchmark": [
            "benchmark",
            "-o",
            str(dest),
            "--frames-per-split",
            "25,1,1",
            "--size",
            "96x72",
        ],
        "import": [
            "import",
            str(dest),
            "--color",
            str(colours / "*.color.png"),
            "--depth",
            str(colours / "*.depth.png"),
            "--depth-scale",
            "0.001",
            "--objects",
            "duck,cube",
            "--intrinsics",
            "300,300,48,36",
        ],
    }


@pytest.mark.slow
@pytest.mark.parametrize("command", ["segment", "fit", "learn", "convert", "benchmark", "import"])
def test_sigkill_leaves_no_torn_file_and_a_rerun_gives_the_clean_output(
    command, tmp_path, cli_env, runner, kill_inputs, monkeypatch, capsys
):
    """Kills at a random write (half of it written) and before the last write; ``learn``, whose
    run costs most, is killed once, half way through its last write (its two files: the first
    whole, the second torn), which covers both."""
    data, model, own = kill_inputs
    name = "dest.json" if command in ("fit", "learn") else "dest"
    (tmp_path / "clean").mkdir()
    clean, dest = tmp_path / "clean" / name, tmp_path / name  # the same name: the same files
    arguments = ["-q", *_commands(own, data, model, clean)[command]]
    writes = _counted_run(arguments, monkeypatch)
    rng = np.random.default_rng(zlib.crc32(command.encode()))  # reproducible
    kills = [(int(rng.integers(1, writes + 1)), "half"), (writes, "before")]  # random; last
    if command == "learn":
        kills = [(writes, "half")]
    for point, how in kills:
        _remove(dest)
        _remove(dest.with_suffix(".curve.png"))  # learn's
        again = ["-q", *_commands(own, data, model, dest)[command]]
        killed = runner(again, cli_env, kill=f"{point}:{how}")
        assert killed.returncode == -9, (point, how, killed.stderr)
        if dest.is_dir():
            _no_torn_files(dest, clean)
        elif dest.exists():
            assert _comparable(dest) == _comparable(clean)
        rerun = again + (["--resume"] if command == "segment" else [])
        capsys.readouterr()
        status, err = main(rerun), capsys.readouterr().err
        assert "took over the lock of" in err  # the killed run's
        if status == 2 and "--force" in err:  # killed after its last write
            status, err = main([*again, "--force"]), capsys.readouterr().err
        assert status == 0, err
        if dest.is_dir():
            assert _files(dest) == _files(clean)
            _no_torn_files(dest, clean)
        else:
            assert _comparable(dest) == _comparable(clean)
        leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(f".{name}")]
        assert leftovers == [], leftovers


def _remove(path: Path) -> None:
    import shutil

    if path.is_dir():
        shutil.rmtree(path)
    elif path.exists():
        path.unlink()


def _own_frames(folder: Path, frames) -> None:
    """Colour and 16-bit depth PNGs, as a user's own frames (for ``import``)."""
    import cv2

    folder.mkdir()
    for frame in frames:
        small = cv2.resize(frame.color, (96, 72))
        cv2.imwrite(str(folder / f"{frame.name}.color.png"), small[..., ::-1])
        depth = np.nan_to_num(cv2.resize(frame.depth, (96, 72)), nan=0.0)
        cv2.imwrite(str(folder / f"{frame.name}.depth.png"), (depth * 1000).astype(np.uint16))


WRITES = re.compile(
    r"""open\([^)]*["'][wax]b?["']|\.write_(text|bytes)\(|np\.save|imwrite|json\.dump\(|os\.open\("""
)
WRITERS_ALLOWED = {  # (module, what it calls): why it is not a file written past write_bytes
    ("files.py", 'open(handle, "wb"'): "the atomic writer itself",
    ("files.py", "os.open("): "the reader (O_RDONLY)",
    ("files.py", "np.save"): "into a BytesIO, then write_bytes",
    ("runs/records.py", "np.save"): "into a BytesIO, then write_bytes",
    ("console.py", "os.open("): "/dev/null over a closed stdout",
    ("cli/destination.py", "os.open("): "a lock file, made with O_EXCL, never replaced",
    ("cli/destination.py", 'open(handle, "w"'): "the same lock file",
    ("cli/destination.py", ".write_text("): "a lock taken over: then os.replace",
    ("distributed/tasks.py", ".write_bytes("): "a test-only count of executions (COUNT_ENV)",
}


def test_every_file_jaxseg_writes_goes_through_the_atomic_writer():
    package = Path(__file__).parents[1] / "jaxseg"
    found = {
        (path.relative_to(package).as_posix(), match.group(0))
        for path in package.rglob("*.py")
        for match in WRITES.finditer(path.read_text())
    }
    assert found <= set(WRITERS_ALLOWED), found - set(WRITERS_ALLOWED)
