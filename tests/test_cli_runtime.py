"""How the command runs (jaxseg.cli.runtime, jaxseg.console): stop signals, exit statuses, and
the best parameters kept when learning is interrupted."""

import signal
import sys

import cv2
import pytest

from jaxseg import console
from jaxseg.cli import main, runtime
from jaxseg.errors import JaxsegError

from .conftest import TRAIN, VALIDATION


@pytest.mark.parametrize("status, hard_exit", [(130, True), (2, False), (0, False)])
def test_the_command_ends_at_once_after_an_interrupt(monkeypatch, status, hard_exit):
    ended = []
    before = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)  # run() installs its own
    monkeypatch.setattr(runtime, "main", lambda cache=None: status)
    monkeypatch.setattr(console.os, "_exit", ended.append)
    try:
        with pytest.raises(SystemExit) as exit_:
            runtime.run()
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)
    assert exit_.value.code == status and ended == ([status] if hard_exit else [])


def test_stop_signals_stop_at_the_next_step_and_ignored_ones_stay_ignored(monkeypatch):
    monkeypatch.setattr(sys, "unraisablehook", sys.unraisablehook)
    before = {signum: signal.getsignal(signum) for signum in (signal.SIGINT, signal.SIGTERM)}
    try:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # as a shell starts a background job
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        console.handle_stop_signals()
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGTERM) is console.stop_on_signal
    finally:
        for signum, handler in before.items():
            signal.signal(signum, handler)
    monkeypatch.setattr(console, "STOP_SIGNALS", [])
    with pytest.raises(KeyboardInterrupt):
        console.stop_on_signal(signal.SIGTERM, None)
    with runtime.progress_bar(3, "test", quiet=True) as step:  # the interrupt was swallowed: again
        with pytest.raises(KeyboardInterrupt):
            step(1)


def test_a_stop_signal_in_a_deferred_block_stops_at_its_end(monkeypatch):
    monkeypatch.setattr(console, "STOP_SIGNALS", [])
    done = []
    with pytest.raises(KeyboardInterrupt), console.deferred_stop():
        console.stop_on_signal(signal.SIGINT, None)  # as when importing JAX
        done.append("the block went on")
    assert done == ["the block went on"]


def test_errors_and_interrupts_end_with_one_line(monkeypatch, capsys):
    def refuse():
        raise JaxsegError("no such thing")

    def stop():
        raise KeyboardInterrupt

    assert console.reported("tool", refuse) == 2
    assert capsys.readouterr().err == "tool: error: no such thing\n"
    monkeypatch.setattr(console, "STOP_SIGNALS", [])
    assert console.reported("tool", stop) == console.INTERRUPTED
    monkeypatch.setattr(console, "STOP_SIGNALS", [signal.SIGTERM])
    assert console.reported("tool", stop) == console.TERMINATED
    assert console.reported("tool", lambda: None) == console.TERMINATED  # swallowed, still asked
    assert capsys.readouterr().err == "tool: interrupted\ntool: terminated\ntool: terminated\n"


@pytest.mark.slow
def test_ctrl_c_during_learning_saves_the_best_parameters_so_far(
    tmp_path, monkeypatch, capsys, synthetic_frames
):
    from contextlib import contextmanager

    from jaxseg import load_model
    from jaxseg.cli import learning
    from jaxseg.io import write_generic_dataset

    @contextmanager
    def interrupting_bar(total, description, quiet, unit="frame"):
        done = []

        def step(count):
            done.append(count)
            if unit == "step" and len(done) == 3:  # Ctrl-C at the 3rd of 10 steps
                raise KeyboardInterrupt

        yield step

    monkeypatch.setattr(learning, "progress_bar", interrupting_bar)
    frames = [synthetic_frames[index] for index in (*TRAIN, *VALIDATION)]
    data = write_generic_dataset(frames, tmp_path / "four")
    model = tmp_path / "learned.json"
    frames = ["--frames", "0-1", "--val-frames", "2-3", "--batch-size", "2"]
    learn = ["learn", str(data), *frames, "--steps", "10", "-o", str(model)]
    assert main(["-q", *learn]) == console.INTERRUPTED
    printed = capsys.readouterr()
    assert "stopped at step 3: interrupted (Ctrl-C), the best parameters so far kept" in printed.out
    assert "jaxseg: interrupted" in printed.err
    assert "interrupted (Ctrl-C)" in load_model(model).info["stopped"]
    assert cv2.imread(str(tmp_path / "learned.curve.png")) is not None
