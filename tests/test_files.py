"""Hostile files (jaxseg.files, the output rules of jaxseg.console and jaxseg.runs): only regular
files are read, within their limits; images and .npy arrays are checked from their headers;
data-set files stay in their folder; outputs never go through links or over devices; text from
files is printed with its control characters escaped."""

import dataclasses
import json
import os
import stat
import struct
import threading
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from jaxseg import load_model, open_dataset, save_model
from jaxseg.checks import printable
from jaxseg.cli import main
from jaxseg.console import check_new_file, reported
from jaxseg.errors import DataError, JaxsegError, ModelFileError
from jaxseg.files import (
    MAX_JSON_DEPTH,
    PNG_START,
    image_size,
    parse_json,
    read_image,
    read_npy,
)
from jaxseg.io import write_generic_dataset
from jaxseg.runs import recorded_settings

from .fuzzing import wall_limit


def ends_in_time(call, seconds: float = 1.0) -> BaseException | None:
    """Run ``call`` in a thread; fail unless it ends within ``seconds`` (times the fuzz tests'
    wall factor and the machine's load); return what it raised (None if nothing)."""
    raised = []

    def run():
        try:
            call()
        except BaseException as error:  # noqa: BLE001 - handed back to the test
            raised.append(error)
        else:
            raised.append(None)

    limit = wall_limit(seconds)  # scaled by the machine's load: a busy machine fails nothing
    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(limit)
    assert not thread.is_alive(), f"still running after {limit:.1f} s"
    return raised[0]


def one_line(error: BaseException | None, kind=JaxsegError) -> str:
    assert isinstance(error, kind), repr(error)
    assert "\n" not in str(error)
    return str(error)


@pytest.fixture
def one_frame(tmp_path, synthetic_frames):
    """A generic data set of one frame, and that frame's folder."""
    data = write_generic_dataset(synthetic_frames[:1], tmp_path / "one")
    return data, data / "frames" / synthetic_frames[0].name


def png_claiming(width: int, height: int) -> bytes:
    """A few hundred bytes of PNG whose header claims ``width`` x ``height`` RGB pixels."""

    def chunk(kind: bytes, body: bytes) -> bytes:
        crc = struct.pack(">I", zlib.crc32(kind + body))
        return struct.pack(">I", len(body)) + kind + body + crc

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    pixels = zlib.compress(b"\0" * 4000)
    return PNG_START + chunk(b"IHDR", header) + chunk(b"IDAT", pixels) + chunk(b"IEND", b"")


# --- only regular files are read ------------------------------------------------------------


def test_a_named_pipe_as_model_frame_or_record_ends_at_once_in_one_line(tmp_path, one_frame):
    data, frame = one_frame
    os.mkfifo(tmp_path / "model.json")
    error = ends_in_time(lambda: load_model(tmp_path / "model.json"))
    assert "is a named pipe, not a regular file" in one_line(error, ModelFileError)
    (frame / "frame.json").unlink()
    os.mkfifo(frame / "frame.json")
    assert "named pipe" in one_line(ends_in_time(lambda: open_dataset(data)[0]), DataError)
    record = tmp_path / "out" / "frame-1"
    record.mkdir(parents=True)
    os.mkfifo(record / "settings.json")
    assert ends_in_time(lambda: print(recorded_settings(record))) is None  # no record


def test_a_device_is_not_read(tmp_path):
    assert "character device" in one_line(ends_in_time(lambda: load_model("/dev/zero")))
    with pytest.raises(ModelFileError, match="cannot read model .*missing"):
        load_model(tmp_path / "missing")


def test_json_nested_deeper_than_the_limit_is_one_line(tmp_path, one_frame):
    deep = "[" * 10000 + "]" * 10000
    (tmp_path / "model.json").write_text(deep)
    with pytest.raises(ModelFileError, match="nested 10000 levels deep"):
        load_model(tmp_path / "model.json")
    data, frame = one_frame
    (frame / "frame.json").write_text('{"candidates": ' + deep + "}")
    with pytest.raises(DataError, match=f"frame.json: JSON nested 10001 levels deep; .* {64}"):
        open_dataset(data)[0]
    with pytest.raises(DataError, match="cam.info"):
        parse_json('{"a": "[[[[", "b": ' + "{" * 100, "cam.info")
    assert parse_json("[" * MAX_JSON_DEPTH + "]" * MAX_JSON_DEPTH, "x") is not None
    with pytest.raises(DataError, match="thousands of digits"):
        parse_json("1" * 5000, "x")


# --- images and arrays: headers first -------------------------------------------------------


@pytest.mark.parametrize(
    "content, size",
    [
        (png_claiming(16000, 16000), "16000 x 16000"),  # OpenCV would decode: 46 s, 14 GB
        (png_claiming(40000, 40000), "40000 x 40000"),  # over OpenCV's own limit: cv2.error
        (bytes.fromhex("ffd8 ffc0 0011 08 ea60 ea60 03 011100 021101 031101 ffd9"), "60000"),
        (b"P5 20000 20000 255\n" + bytes(100), "20000 x 20000"),
        (b"BM" + bytes(12) + struct.pack("<Iii", 40, 50000, -50000) + bytes(30), "50000"),
    ],
    ids=["png", "png-over-opencv-limit", "jpeg", "pnm", "bmp"],
)
def test_an_image_header_claiming_too_many_pixels_is_refused_before_decoding(
    tmp_path, content, size
):
    path = tmp_path / "color.png"
    path.write_bytes(content)
    message = one_line(ends_in_time(lambda: read_image(path, cv2.IMREAD_COLOR), 0.5))
    assert size in message and "at most 67 million pixels" in message


def test_image_sizes_come_from_the_header(tmp_path):
    image = np.zeros((30, 40, 3), np.uint8)
    for suffix in (".png", ".jpg", ".pbm", ".ppm", ".bmp"):
        data = cv2.imencode(suffix, image[..., 0] if suffix == ".pbm" else image)[1].tobytes()
        assert image_size(data) == (40, 30), suffix
    (tmp_path / "x.tif").write_bytes(cv2.imencode(".tif", image)[1].tobytes())
    with pytest.raises(DataError, match="cannot decode image .*not PNG, JPEG, PNM or BMP"):
        read_image(tmp_path / "x.tif", cv2.IMREAD_COLOR)


def test_a_npy_header_claiming_a_huge_shape_and_a_npz_are_refused(one_frame):
    data, frame = one_frame
    info = json.loads((frame / "frame.json").read_text())
    with (frame / "depth.npy").open("wb") as stream:
        header = {"descr": "<f8", "fortran_order": False, "shape": (100000, 100000)}
        np.lib.format.write_array_header_1_0(stream, header)
    with pytest.raises(DataError, match=r"claims shape \(100000, 100000\) of float64"):
        open_dataset(data)[0]
    np.savez(frame / "depth.npz", depth=np.zeros((2, 2), np.float32))
    (frame / "frame.json").write_text(json.dumps({**info, "depth": "depth.npz"}))
    with pytest.raises(DataError, match="depth.npz: a .npz archive"):
        open_dataset(data)[0]
    np.save(frame / "fortran.npy", np.asfortranarray(np.arange(6.0).reshape(2, 3)))
    assert read_npy(frame / "fortran.npy").tolist() == [[0, 1, 2], [3, 4, 5]]


# --- data-set files stay in their folder ----------------------------------------------------


def test_data_set_files_that_lead_out_of_their_folder_are_refused(tmp_path, one_frame):
    data, frame = one_frame
    outside = tmp_path / "outside.png"
    (frame / "color.png").rename(outside)
    (frame / "color.png").symlink_to(outside)
    with pytest.raises(DataError, match="color.png leads out of .* must stay inside its folder"):
        open_dataset(data)[0]
    (frame / "color.png").unlink()
    (frame / "masks" / "color.png").write_bytes(outside.read_bytes())
    (frame / "color.png").symlink_to(Path("masks") / "color.png")  # inside: fine
    assert open_dataset(data)[0].color.shape[2] == 3
    (frame / "color.png").unlink()
    outside.rename(frame / "color.png")
    moved = tmp_path / "moved"
    frame.rename(moved)
    frame.symlink_to(moved, target_is_directory=True)  # the frame's folder leads out
    with pytest.raises(DataError, match="leads out of"):
        open_dataset(data)[0]


# --- outputs --------------------------------------------------------------------------------


def test_outputs_never_replace_a_device_a_pipe_or_a_link(tmp_path, capsys, synthetic_model):
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    for path in (Path("/dev/null"), Path("/dev/zero")):
        with pytest.raises(JaxsegError, match="is a character device: jaxseg writes only"):
            check_new_file(path, force=True)
        with pytest.raises(JaxsegError, match="character device"):
            save_model(synthetic_model, path)
    assert main(["-q", "fit", str(tmp_path), "-o", "/dev/null", "--force"]) == 2
    assert "/dev/null is a character device" in capsys.readouterr().err
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)
    os.mkfifo(tmp_path / "pipe.json")
    with pytest.raises(JaxsegError, match="pipe.json is a named pipe"):
        save_model(synthetic_model, tmp_path / "pipe.json")
    assert stat.S_ISFIFO(os.stat(tmp_path / "pipe.json").st_mode)
    (tmp_path / "theirs.json").write_text("theirs")
    (tmp_path / "link.json").symlink_to(tmp_path / "theirs.json")
    with pytest.raises(JaxsegError, match="link.json is a symbolic link"):
        save_model(synthetic_model, tmp_path / "link.json")
    assert (tmp_path / "theirs.json").read_text() == "theirs"


def test_output_names_the_file_system_cannot_take_end_in_one_line(tmp_path, synthetic_model):
    long = tmp_path / ("m" * 300 + ".json")
    for path in (long, Path("/proc/jaxseg-model.json"), tmp_path / "file" / "model.json"):
        (tmp_path / "file").write_text("")
        with pytest.raises(JaxsegError, match="cannot write"):
            save_model(synthetic_model, path)
    with pytest.raises(JaxsegError, match="cannot write .*too long"):
        check_new_file(long, force=False)
    assert sorted(entry.name for entry in tmp_path.iterdir()) == ["file"]  # no temporary left


@pytest.mark.slow
def test_segment_never_writes_through_a_link_in_its_output_folder(
    tmp_path, capsys, synthetic_frames, synthetic_model
):
    data = write_generic_dataset(synthetic_frames[:1], tmp_path / "one")
    save_model(synthetic_model, tmp_path / "model.json")
    name = synthetic_frames[0].name
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "precious.png").write_text("precious")
    forged = {"code_sha256": "c", "model_sha256": "m", "files": ["precious.png"], "data": "x"}
    (victim / "settings.json").write_text(json.dumps(forged))
    before = {path.name: path.read_bytes() for path in victim.iterdir()}
    out = tmp_path / "out"
    out.mkdir()
    (out / name).symlink_to(victim, target_is_directory=True)
    run = ["-q", "segment", str(tmp_path / "model.json"), str(data), "-o", str(out), "--force"]
    assert main(run) == 2
    assert f"{out / name} is a symbolic link, where the masks of frame {name} go" in (
        capsys.readouterr().err
    )
    assert {path.name: path.read_bytes() for path in victim.iterdir()} == before
    (out / name).unlink()
    (out / name).mkdir()
    (out / name / "overlay.png").symlink_to(victim / "precious.png")
    assert main(run) == 2
    assert "overlay.png is a symbolic link" in capsys.readouterr().err
    assert {path.name: path.read_bytes() for path in victim.iterdir()} == before


# --- terminal escapes -----------------------------------------------------------------------


@pytest.mark.slow
def test_control_characters_from_files_are_shown_escaped(tmp_path, capsys, synthetic_model):
    assert printable("a\x1b[2Jb\x07\u202e\x9b\n") == "a\\x1b[2Jb\\x07\\u202e\\x9b\\n"
    assert printable("façade ✓") == "façade ✓"
    model = dataclasses.replace(synthetic_model, info={"data\x1b]0;owned\x07": "\x1b[2Jgone"})
    save_model(model, tmp_path / "model.json")
    assert main(["info", str(tmp_path / "model.json")]) == 0
    printed = capsys.readouterr().out
    assert "\x1b" not in printed and "data\\x1b]0;owned\\x07: \\x1b[2Jgone" in printed

    def fail():
        raise DataError("frame \x1b[31mred")

    assert reported("jaxseg", fail) == 2
    assert capsys.readouterr().err == "jaxseg: error: frame \\x1b[31mred\n"
    from jaxseg.cli.runtime import warn

    warn("note \x1b[5mblink")
    assert capsys.readouterr().err == "jaxseg: warning: note \\x1b[5mblink\n"
