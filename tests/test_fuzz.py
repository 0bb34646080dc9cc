"""Hostile input, generated: only jaxseg's errors escape, nothing hangs or eats memory, nothing of
the user's is touched (``tests/fuzzing.py`` runs and judges the cases).

Seeded. Small valid inputs are made here (a generic data set, a model, RBO frames, a copy of one
MIT-Princeton frame) and damaged one way per case. ``pytest tests/test_fuzz.py -s`` prints the
cases per class and the time.
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import random
import shutil
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

import jaxseg
from jaxseg.io import data_root

from .fuzzing import (
    CLI_SECONDS,
    MEMORY_BYTES,
    MIT_SECONDS,
    Case,
    Fuzzer,
    changes,
    judge,
    report,
    snapshot,
    wall_limit,
)

pytestmark = pytest.mark.slow  # every test runs tens to hundreds of cases: seconds each
SEED = 26
RBO = "2015-01-01_00-00-00-000000_bin_A"
RAW = [
    "1" + "0" * 5000,
    "9" * 400,
    "1e400",
    "-1e400",
    "NaN",
    "Infinity",
    "1e-400",
    "-0",
    "[" * 100000 + "]" * 100000,
    '{"a":' * 30000 + "1" + "}" * 30000,
]
VALUES = [
    None,
    True,
    False,
    0,
    -1,
    2**63,
    2**64 + 1,
    0.5,
    -1e308,
    "",
    "x",
    "0.4",
    "\x1b[2J\x1b]0;title\x07",
    "a\nb",
    "name\n",
    "../x",
    "/etc/passwd",
    "x" * 5000,
    [],
    [None],
    [[1, 2], [3]],
    {},
    {"a": [1]},
    [{"x": 1}],
    [[0.0] * 4] * 4,
    [[1e308] * 3] * 3,
    list(range(300)),
    *(f"@RAW{n}@" for n in range(len(RAW))),
]
HOSTILE_NAMES = [
    "name\n",
    "a\nb",
    "a\rb",
    "\x1b[31mred",
    "a\x00b",
    "a\x07",
    "..",
    ".",
    "a/b",
    "/etc",
    "",
    " a",
    "-a",
    ".a",
    "\u202egnp",
    "é",
    "x" * 300,
    "a b",
    "shelf",
    "overlay",
    "a\tb",
    "a\\b",
    "CON",
]
SAFE = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_.+-"


def refused_name(name: str, candidate: bool = False) -> bool:
    """Whether the generic format's name rule refuses ``name`` for certain."""
    bad = not name or not name[0].isascii() or not name[0].isalnum() or set(name) - set(SAFE)
    return bool(bad) or (candidate and name in ("shelf", "overlay"))


# ---- the valid inputs -------------------------------------------------------------------


def png_header(width: int, height: int, rows: int = 2) -> bytes:
    """A PNG (8-bit grey) claiming ``width`` x ``height``, with pixel data for ``rows`` only."""

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    data = zlib.compress(b"\0" * min(width + 1, 1 << 20) * rows)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", data) + chunk(b"IEND", b"")


def png_bomb(side: int = 16000) -> bytes:
    """A complete, valid PNG of side x side grey zeros (a few hundred kB)."""
    packer, row, parts = zlib.compressobj(9), b"\0" * (side + 1), []
    parts = [packer.compress(row) for _ in range(side)] + [packer.flush()]
    head = png_header(side, side)
    ihdr = head[: 8 + 25]

    def chunk(kind, data):
        return (
            struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
        )

    return ihdr + chunk(b"IDAT", b"".join(parts)) + chunk(b"IEND", b"")


def jpeg_header(width: int, height: int) -> bytes:
    sof = b"\xff\xc0" + struct.pack(">HBHHB", 11, 8, height, width, 1) + b"\x01\x11\x00"
    return (
        b"\xff\xd8" + sof + b"\xff\xda\x00\x08\x01\x01\x00\x00\x3f\x00" + b"\0" * 64 + b"\xff\xd9"
    )


def make_rbo(folder: Path) -> dict:
    """One RBO 2015 frame (colour, bin mask, two object masks, the pickle); the pickle's data."""
    folder.mkdir()
    rng = np.random.default_rng(0)
    color = rng.integers(0, 255, (24, 32, 3), np.uint8)
    cv2.imwrite(str(folder / f"{RBO}.jpg"), color)
    mask = np.zeros((24, 32), np.uint8)
    mask[4:20, 4:28] = 255
    cv2.imwrite(str(folder / f"{RBO}.pbm"), mask)
    for obj, rows in (("crayola_64_ct", slice(5, 10)), ("oreo_mega_stuf", slice(12, 18))):
        part = np.zeros_like(mask)
        part[rows, 6:20] = 255
        cv2.imwrite(str(folder / f"{RBO}_{obj}.pbm"), part)
    image = rng.random((24, 32)).astype(np.float32)
    data = {
        "objects": ["crayola_64_ct", "oreo_mega_stuf"],
        "has3D_image": np.ones((24, 32)),
        "depth_image": image + 0.5,
        "dist2shelf_image": image * 50,
        "height3D_image": image * 0.1,
        "height2D_image": image * 0.1,
    }
    (folder / f"{RBO}.pkl").write_bytes(pickle.dumps(data, protocol=2))
    return data


def copy_mit(dest: Path) -> Path | None:
    """Frame 0 of binB with cam.info, the names file, its label image and the bin model."""
    source = data_root() / "apc2016-mit-binB"
    if not (source / "cam.info.txt").is_file():
        return None
    scene = dest / "scene"
    (scene / "segm").mkdir(parents=True)
    for name in ("cam.info.txt", "frame-000000.color.png", "frame-000000.depth.png"):
        shutil.copy(source / name, scene / name)
    shutil.copy(source / "segm" / "frame-000000.segm.png", scene / "segm")
    shutil.copy(data_root() / "apc2016-object-names.txt", scene)
    (dest / "apc2016-mit-bins").mkdir()
    shutil.copy(data_root() / "apc2016-mit-bins" / "binB.ply", dest / "apc2016-mit-bins")
    return dest


@pytest.fixture(scope="module")
def made(tmp_path_factory, compilation_cache):
    """The valid inputs (``made[name]`` a folder or file), where cases go, and the compilation
    cache the CLI cases share (outside every case's tree)."""
    base = tmp_path_factory.mktemp("fuzz")
    frames = jaxseg.generate_frames(2, seed=0, shape=(48, 64))
    names = [frame.name for frame in frames]
    jaxseg.write_generic_dataset(
        frames,
        base / "generic",
        name="fuzz",
        notes=("a note",),
        splits={"train": names[:1], "test": names[1:]},
    )
    model = jaxseg.fit_model(frames, jaxseg.prepare(frames).features)
    jaxseg.save_model(model, base / "model.json")
    out = base / "records" / names[0]
    out.mkdir(parents=True)
    cv2.imwrite(str(out / "a.png"), np.zeros((4, 4), np.uint8))
    record = {"code_sha256": "c", "model_sha256": "m", "frames": None, "files": ["a.png"]}
    (out / "settings.json").write_text(json.dumps(record))
    return {
        "base": base,
        "generic": base / "generic",
        "model": base / "model.json",
        "frame": names[0],
        "rbo": base / "rbo",
        "pickle": make_rbo(base / "rbo"),
        "mit": copy_mit(base / "mit"),
        "records": base / "records",
        "work": base / "cases",
        "bomb": png_bomb(),
        "cache": compilation_cache,
    }


@pytest.fixture(scope="module")
def fuzzer(made):
    (made["base"] / "logs").mkdir()
    runner = Fuzzer(made["base"] / "logs")
    yield runner
    runner.close()
    total = sum(stats[0] for stats in runner.stats.values())
    print(f"\nfuzz: {total} cases in {sum(stats[2] for stats in runner.stats.values()):.1f} s")
    for name, (count, failed, seconds, (most, kind)) in runner.stats.items():
        slowest = f" (slowest {most:.1f} s: {kind[:50]})" if kind else ""
        print(f"  {name:14} {count:4} cases {failed:4} failing {seconds:6.1f} s{slowest}")


class Maker:
    """Makes case folders: ``root/data`` a copy of a valid input, ``root/outside`` beside it."""

    def __init__(self, made: dict, name: str):
        self.made, self.rng, self.count = made, random.Random(f"{SEED}-{name}"), 0
        self.name = name

    def fresh(self, template: str) -> tuple[Path, Path]:
        self.count += 1
        root = self.made["work"] / self.name / str(self.count)
        source = self.made[template]
        if source.is_dir():
            shutil.copytree(source, root / "data", symlinks=True)
        else:
            (root / "data").mkdir(parents=True)
            shutil.copy(source, root / "data" / source.name)
        (root / "outside").mkdir()
        (root / "outside" / "victim.txt").write_text("not jaxseg's")
        shutil.copy(
            self.made["generic"] / "frames" / self.made["frame"] / "color.png",
            root / "outside" / "color.png",
        )
        return root, root / "data"

    def frame_dir(self, data: Path) -> Path:
        return data / "frames" / self.made["frame"]


# ---- damage ------------------------------------------------------------------------------


def json_paths(value, prefix=()):
    yield prefix
    if isinstance(value, dict | list):
        for key, item in value.items() if isinstance(value, dict) else enumerate(value):
            yield from json_paths(item, (*prefix, key))


def damage_json(value, rng: random.Random) -> tuple[str, bytes]:
    """(kind, bytes): ``value`` as JSON with one thing broken."""
    text = json.dumps(value)
    roll = rng.random()
    if roll < 0.1:
        return "truncated", text[: rng.randrange(len(text))].encode()
    if roll < 0.16:
        kind, data = rng.choice(
            [
                ("empty", b""),
                ("binary", b"\xff\xfe\x00\x81"),
                ("bom", b"\xef\xbb\xbf" + text.encode()),
                ("not-utf8", text.encode().replace(b'"', b'"\xff', 1)),
                ("deep", b"[" * 200000),
                ("list", b"[" + text.encode() + b"]"),
            ]
        )
        return kind, data
    value = copy.deepcopy(value)
    by_depth: dict[int, list] = {}
    for path in json_paths(value):
        by_depth.setdefault(len(path), []).append(path)
    path = rng.choice(by_depth[rng.choice(sorted(by_depth))])
    hostile = rng.choice(VALUES)
    if not path:
        value, kind = hostile, "root"
    else:
        parent = value
        for key in path[:-1]:
            parent = parent[key]
        kind = "/".join(str(k) for k in path if isinstance(k, str))[-40:] or "item"
        if rng.random() < 0.12 and isinstance(parent, dict):
            del parent[path[-1]]
            kind = f"no {kind}"
        else:
            parent[path[-1]] = hostile
    text = json.dumps(value)
    for n, raw in enumerate(RAW):
        if f"@RAW{n}@" in text:
            text, kind = text.replace(f'"@RAW{n}@"', raw), f"{kind}={raw[:8]}"
    return kind, text.encode()


SPECIALS = ("fifo", "dev-zero", "dev-urandom", "folder", "dangling", "loop", "dev-null")


def make_special(path: Path, how: str) -> None:
    """Put a FIFO, a device link, a folder or a broken link where a file was."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path)
    else:
        path.unlink(missing_ok=True)
    if how == "fifo":
        os.mkfifo(path)
    elif how == "folder":
        path.mkdir()
    elif how == "loop":
        path.symlink_to(path.name)
    else:
        path.symlink_to(
            {
                "dev-zero": "/dev/zero",
                "dev-urandom": "/dev/urandom",
                "dev-null": "/dev/null",
                "dangling": "no-such-file",
            }[how]
        )


def generic_targets(maker: Maker, data: Path) -> dict[str, Path]:
    frame = maker.frame_dir(data)
    mask = sorted((frame / "masks").iterdir())[0]
    return {
        "dataset.json": data / "dataset.json",
        "frame.json": frame / "frame.json",
        "color.png": frame / "color.png",
        "depth.npy": frame / "depth.npy",
        "mask": mask,
    }


def write_json(path: Path, value) -> None:
    path.write_text(json.dumps(value))


def edit_frame(maker: Maker, data: Path, **changes) -> None:
    path = maker.frame_dir(data) / "frame.json"
    info = json.loads(path.read_text())
    info.update(changes)
    write_json(path, info)


# ---- the classes (each a generator of cases) ---------------------------------------------


def json_files(maker: Maker, count: int):
    for _ in range(count):
        if maker.rng.random() < 0.3:
            root, data = maker.fresh("model")
            path, action = data / "model.json", "load_model"
        else:
            root, data = maker.fresh("generic")
            path = generic_targets(maker, data)[maker.rng.choice(["dataset.json", "frame.json"])]
            action = "read_all"
        kind, text = damage_json(json.loads(path.read_text()), maker.rng)
        path.write_bytes(text)
        yield Case(
            f"{path.name} {kind}", action, (str(path if action == "load_model" else data),), root
        )


def records(maker: Maker, count: int):
    frame = maker.made["frame"]
    for n in range(count):
        root, data = maker.fresh("records")
        path = data / frame / "settings.json"
        if n % 10 == 0:
            how = SPECIALS[n // 10 % len(SPECIALS)]
            make_special(path, how)
            kind = how
        elif n % 10 == 1:
            shutil.rmtree(data / frame)
            (data / frame).symlink_to(root / "outside")
            kind = "frame folder links outside"
        else:
            kind, text = damage_json(json.loads(path.read_text()), maker.rng)
            path.write_bytes(text)
        yield Case(f"settings.json {kind}", "read_records", (str(data), [frame]), root)


def rigid(matrix, how: str, rng: random.Random):
    """A 4x4 (or 3x3) matrix made singular, a reflection, scaled or with a huge entry."""
    m = np.array(matrix, dtype=float)
    if how == "reflection":
        m[:3, 0] *= -1
    elif how == "singular":
        m[:3, :3] = 0
    elif how == "scaled":
        m[:3, :3] *= 3
    return m.tolist()


def geometry(maker: Maker, count: int):
    """Generic poses and intrinsics that are not what they claim (refused: reflections)."""
    for n in range(count):
        root, data = maker.fresh("generic")
        info = json.loads((maker.frame_dir(data) / "frame.json").read_text())
        key = ("world_from_camera", "world_from_bin", "intrinsics")[n % 3]
        how = ("reflection", "singular", "scaled")[n // 3 % 3]
        edit_frame(maker, data, **{key: rigid(info[key], how, maker.rng)})
        expect = "refuse" if key != "intrinsics" and how != "scaled" else "any"
        yield Case(f"{key} {how}", "read_all", (str(data),), root, expect)


def cam_info(maker: Maker, count: int):
    for n in range(count):
        root, data = maker.fresh("mit")
        path = data / "scene" / "cam.info.txt"
        text, rng, expect = path.read_text(), maker.rng, "any"
        blocks = text.split("\n\n")
        roll = n % 5
        if roll == 0:
            objects = rng.choice(
                [
                    "null",
                    "3",
                    "[[1, 2]]",
                    '"x"',
                    "{}",
                    "[1, 2]",
                    "[" * 50000,
                    '["a\\n"]',
                    '["\\u001b[2J"]',
                    RAW[0],
                    "[" + "[]," * 100000 + "[]]",
                ]
            )
            text, kind = (
                text.replace(text.split("# Objects: ")[1].split("\n")[0], objects),
                f"objects {objects[:10]}",
            )
        elif roll == 1:
            index = rng.choice([i for i, b in enumerate(blocks) if "matrix" in b])
            words = blocks[index].split()
            numbers = [i for i, w in enumerate(words) if w[0] in "-0123456789"]
            word = rng.choice(
                [
                    "1" + "0" * 5000,
                    "9" * 400,
                    "1e400",
                    "nan",
                    "inf",
                    "",
                    "abc",
                    "1e-400",
                    "0x10",
                    "1_0",
                    "٣",
                ]
            )
            words[rng.choice(numbers)] = word
            lines = blocks[index].split("\n")
            blocks[index] = lines[0] + "\n" + " ".join(words[len(lines[0].split()) :])
            text, kind = "\n\n".join(blocks), f"matrix number {word[:8]}"
        elif roll in (2, 3):
            how = rng.choice(["reflection", "singular", "scaled"])
            title = rng.choice(["Bin-to-world", "Camera-to-world"])
            index = next(i for i, b in enumerate(blocks) if title in b)
            lines = blocks[index].strip("\n").split("\n")
            matrix = rigid([[float(w) for w in line.split()] for line in lines[1:5]], how, rng)
            blocks[index] = "\n".join([lines[0], *(" ".join(map(repr, r)) for r in matrix)])
            text, kind = "\n\n".join(blocks), f"{title} {how}"
            expect = "refuse" if how != "scaled" else "any"
        else:
            kind, change = rng.choice(
                [
                    ("bin id", lambda t: t.replace("# Bin ID: B", "# Bin ID: ../../B")),
                    ("bin id escape", lambda t: t.replace("# Bin ID: B", "# Bin ID: \x1b[2J")),
                    ("no bin pose", lambda t: t.replace("Bin-to-world", "Bin-to-nowhere")),
                    ("truncated", lambda t: t[: rng.randrange(len(t))]),
                    ("crlf", lambda t: t.replace("\n", "\r\n")),
                    ("environment", lambda t: t.replace("shelf", "\x1b[31mtote")),
                    ("long line", lambda t: t + "\n# " + "x" * 200000),
                ]
            )
            text = change(text)
        path.write_bytes(text.encode("utf-8", "surrogateescape"))
        yield Case(
            f"cam.info {kind}",
            "read_all",
            (str(data / "scene"),),
            root,
            expect,
            seconds=MIT_SECONDS,
        )


def mit_files(maker: Maker, count: int):
    """The names file and the bin model (PLY), damaged."""
    for n in range(count):
        root, data = maker.fresh("mit")
        rng = maker.rng
        if n % 3 == 0:
            path = data / "scene" / "apc2016-object-names.txt"
            kind, text = rng.choice(
                [
                    ("not utf-8", b"\xff\xfe" + path.read_bytes()),
                    ("empty", b""),
                    ("escapes", b"\x1b[2J\n" * 40),
                    ("one name", b"kleenex_tissue_box\n"),
                    ("long", b"x" * 1000000),
                ]
            )
            path.write_bytes(text)
            yield Case(
                f"names file {kind}", "read_all", (str(data / "scene"),), root, seconds=MIT_SECONDS
            )
            continue
        path = data / "apc2016-mit-bins" / "binB.ply"
        raw = path.read_bytes()
        end = raw.index(b"end_header")
        header = raw[:end].decode()
        kind, change = rng.choice(
            [
                ("no end_header", lambda: raw.replace(b"end_header", b"end_headr")),
                ("format", lambda: raw.replace(b"binary_little_endian", b"binary_middle_endian")),
                ("ascii", lambda: raw.replace(b"binary_little_endian", b"ascii")),
                ("big endian", lambda: raw.replace(b"binary_little_endian", b"binary_big_endian")),
                ("count huge", lambda: raw.replace(b"vertex 20566", b"vertex 99999999999")),
                ("count digits", lambda: raw.replace(b"vertex 20566", b"vertex " + b"9" * 5000)),
                ("count negative", lambda: raw.replace(b"vertex 20566", b"vertex -5")),
                ("count word", lambda: raw.replace(b"vertex 20566", b"vertex many")),
                ("no count", lambda: raw.replace(b"vertex 20566", b"vertex")),
                (
                    "list property",
                    lambda: raw.replace(b"property float x", b"property list uchar int x"),
                ),
                ("property type", lambda: raw.replace(b"property float y", b"property quad y")),
                ("no z", lambda: raw.replace(b"property float z\n", b"")),
                ("short property", lambda: raw.replace(b"property float y", b"property")),
                ("non-ascii header", lambda: raw.replace(b"comment", b"comment \xff\xfe")),
                ("body truncated", lambda: raw[: end + 11 + rng.randrange(len(raw) - end - 11)]),
                ("header only", lambda: raw[: end + 11]),
                ("header cut", lambda: raw[: rng.randrange(end)]),
                ("nan points", lambda: raw[: end + 11] + b"\xff\xff\xff\x7f" * (len(raw) - end)),
                ("escape comment", lambda: raw.replace(b"comment", b"comment \x1b[2J")),
                ("body flipped", lambda: raw[: end + 11] + bytes(255 - b for b in raw[end + 11 :])),
            ]
        )
        assert "vertex 20566" in header
        path.write_bytes(change())
        yield Case(f"ply {kind}", "read_all", (str(data / "scene"),), root, seconds=MIT_SECONDS)


def npy_bytes(header: dict | str, body: bytes = b"\0" * 64, version=(1, 0)) -> bytes:
    text = header if isinstance(header, str) else repr(header)
    text += " " * (-(len(text) + 11) % 64) + "\n"
    size = struct.pack("<H" if version[0] == 1 else "<I", len(text))
    return b"\x93NUMPY" + bytes(version) + size + text.encode("latin1") + body


def npy_variant(rng: random.Random, good: bytes) -> tuple[str, bytes]:
    def head(shape, descr="<f4", fortran=False):
        return {"descr": descr, "fortran_order": fortran, "shape": shape}

    choices = [
        ("huge shape", lambda: npy_bytes(head((100000, 100000)))),
        ("huge 1-d", lambda: npy_bytes(head((2**62,)))),
        ("negative shape", lambda: npy_bytes(head((-1, 48)))),
        ("many dims", lambda: npy_bytes(head((1,) * 64))),
        ("object dtype", lambda: npy_bytes(head((2,), "|O"))),
        ("unicode dtype", lambda: npy_bytes(head((48, 64), "<U4"), b"\0" * 48 * 64 * 16)),
        ("structured", lambda: npy_bytes(str(head((48, 64), [("a", "<f4")])))),
        ("complex", lambda: np_save(np.ones((48, 64), np.complex64))),
        ("int", lambda: np_save(np.ones((48, 64), np.int32))),
        ("float16", lambda: np_save(np.ones((48, 64), np.float16))),
        ("3-d", lambda: np_save(np.ones((48, 64, 2), np.float32))),
        ("wrong size", lambda: np_save(np.ones((7, 9), np.float32))),
        ("empty array", lambda: np_save(np.ones((0, 64), np.float32))),
        ("inf values", lambda: np_save(np.full((48, 64), np.inf, np.float32))),
        ("fortran", lambda: npy_bytes(head((48, 64), fortran=True), b"\0" * 48 * 64 * 4)),
        ("header length huge", lambda: good[:8] + b"\x02\x00" + b"\xff\xff\xff\x7f" + good[12:]),
        ("version 9", lambda: good[:6] + b"\x09\x00" + good[8:]),
        ("bad header", lambda: npy_bytes("{'descr': __import__('os')}")),
        ("npz", lambda: npz_bytes()),
        ("pickle", lambda: pickle.dumps(np.ones(3))),
        ("truncated", lambda: good[: rng.randrange(len(good))]),
        ("empty", lambda: b""),
    ]
    kind, make = rng.choice(choices)
    return kind, make()


def np_save(array: np.ndarray) -> bytes:
    import io

    buffer = io.BytesIO()
    np.save(buffer, array)
    return buffer.getvalue()


def npz_bytes() -> bytes:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, depth=np.ones((48, 64), np.float32))
    return buffer.getvalue()


def npy_files(maker: Maker, count: int):
    for n in range(count):
        root, data = maker.fresh("generic")
        frame = maker.frame_dir(data)
        good = (frame / "depth.npy").read_bytes()
        kind, body = npy_variant(maker.rng, good)
        if n % 2:
            (frame / "d2s.npy").write_bytes(body)
            edit_frame(maker, data, precomputed={"dist2shelf": "d2s.npy"})
            kind = f"precomputed {kind}"
        else:
            (frame / "depth.npy").write_bytes(body)
        yield Case(f"npy {kind}", "read_all", (str(data),), root)


def image_variant(rng: random.Random, good: bytes, bomb: bytes) -> tuple[str, bytes]:
    choices = [
        ("png claims 16000x16000", lambda: png_header(16000, 16000)),
        ("png claims 50000x50000", lambda: png_header(50000, 50000)),
        ("png claims 2^31 wide", lambda: png_header(2**31 - 1, 1)),
        ("png bomb 16000x16000", lambda: bomb),
        ("jpeg claims 65500x65500", lambda: jpeg_header(65500, 65500)),
        ("truncated", lambda: good[: rng.randrange(len(good))]),
        ("header flipped", lambda: good[:16] + bytes(255 - b for b in good[16:40]) + good[40:]),
        ("random bytes", lambda: rng.randbytes(300)),
        ("empty", lambda: b""),
        ("other size", lambda: cv2.imencode(".png", np.zeros((5, 7, 3), np.uint8))[1].tobytes()),
        ("16-bit", lambda: cv2.imencode(".png", np.zeros((48, 64), np.uint16))[1].tobytes()),
        ("4 channels", lambda: cv2.imencode(".png", np.zeros((48, 64, 4), np.uint8))[1].tobytes()),
        ("text", lambda: b"this is not an image\n" * 20),
    ]
    kind, make = rng.choice(choices)
    return kind, make()


def images(maker: Maker, count: int):
    have_mit = maker.made["mit"] is not None
    for n in range(count):
        where = (
            "generic color",
            "generic mask",
            "generic depth.png",
            "rbo jpg",
            "rbo pbm",
            "mit color",
            "mit depth",
            "mit segm",
        )[n % (8 if have_mit else 5)]
        root, data = maker.fresh(where.split()[0])
        scene = data / "scene"
        generic = generic_targets(maker, data) if where.startswith("generic") else {}
        path = {
            "generic color": generic.get("color.png"),
            "generic mask": generic.get("mask"),
            "generic depth.png": maker.frame_dir(data) / "depth.png",
            "rbo jpg": data / f"{RBO}.jpg",
            "rbo pbm": data / f"{RBO}_crayola_64_ct.pbm",
            "mit color": scene / "frame-000000.color.png",
            "mit depth": scene / "frame-000000.depth.png",
            "mit segm": scene / "segm" / "frame-000000.segm.png",
        }[where]
        if where == "generic depth.png":
            edit_frame(maker, data, depth="depth.png")
            good = cv2.imencode(".png", np.full((48, 64), 900, np.uint16))[1].tobytes()
        else:
            good = path.read_bytes()
        kind, body = image_variant(maker.rng, good, maker.made["bomb"])
        path.write_bytes(body)
        yield Case(
            f"{where} {kind}",
            "read_all",
            (str(scene if "mit" in where else data),),
            root,
            seconds=MIT_SECONDS if "mit" in where else 0,
        )


def special_files(maker: Maker, count: int):
    targets = [
        ("generic", t) for t in ("dataset.json", "frame.json", "color.png", "depth.npy", "mask")
    ] + [("rbo", f"{RBO}{t}") for t in (".jpg", ".pbm", ".pkl")]
    targets += [("model", "model.json")]
    if maker.made["mit"] is not None:
        targets += [
            ("mit", t)
            for t in (
                "scene/cam.info.txt",
                "scene/apc2016-object-names.txt",
                "apc2016-mit-bins/binB.ply",
                "scene/frame-000000.color.png",
            )
        ]
    for n in range(count):
        template, target = targets[n % len(targets)]
        how = SPECIALS[n // len(targets) % len(SPECIALS)]
        root, data = maker.fresh(template)
        path = generic_targets(maker, data)[target] if template == "generic" else data / target
        make_special(path, how)
        action, arg = ("load_model", path) if template == "model" else ("read_all", data)
        arg = data / "scene" if template == "mit" else arg
        yield Case(
            f"{how} as {Path(target).name}",
            action,
            (str(arg),),
            root,
            seconds=MIT_SECONDS if template == "mit" else 0,
        )


def symlinks(maker: Maker, count: int):
    """Generic files that leave their frame folder (refused), and links that stay inside."""
    for n in range(count):
        root, data = maker.fresh("generic")
        frame = maker.frame_dir(data)
        roll, expect = n % 8, "refuse"
        targets = generic_targets(maker, data)
        if roll < 3:
            name = ("color.png", "depth.npy", "mask")[roll]
            path = targets[name]
            shutil.copy(path, root / "outside" / path.name)
            path.unlink()
            path.symlink_to(root / "outside" / path.name)
            kind = f"{name} links out of its frame"
        elif roll == 3:
            targets["color.png"].rename(data / "color.png")
            targets["color.png"].symlink_to("../../color.png")
            kind = "color.png links to the data set folder (relative)"
        elif roll == 4:
            edit_frame(maker, data, color=str(root / "outside" / "color.png"))
            kind = "absolute color path"
        elif roll == 5:
            edit_frame(maker, data, color="../../../outside/color.png")
            kind = "color path with .."
        elif roll == 6:
            shutil.move(frame, root / "outside" / "frame")
            frame.symlink_to(root / "outside" / "frame")
            kind, expect = "frame folder links outside", "any"
        else:
            targets["mask"].unlink()
            targets["mask"].symlink_to("../color.png")
            kind, expect = "mask links inside its frame", "any"
        yield Case(f"symlink {kind}", "read_all", (str(data),), root, expect)


def names(maker: Maker, count: int):
    for n in range(count):
        name = HOSTILE_NAMES[n % len(HOSTILE_NAMES)]
        root, data = maker.fresh("generic")
        where = ("frame", "candidate", "mask key", "split")[n // len(HOSTILE_NAMES) % 4]
        dataset = json.loads((data / "dataset.json").read_text())
        frame = maker.frame_dir(data)
        info = json.loads((frame / "frame.json").read_text())
        if where == "frame":
            old = dataset["frames"][1]
            dataset["frames"][1] = name
            dataset["splits"]["test"] = [name]
            try:
                (data / "frames" / old).rename(data / "frames" / name)
            except (OSError, ValueError):  # "", "..", "a/b", "a\x00b", 300 characters
                pass
            expect = refused_name(name)
        elif where == "candidate":
            old = info["candidates"][0]
            info["candidates"][0] = name
            info["masks"] = {name if k == old else k: v for k, v in info["masks"].items()}
            expect = refused_name(name, candidate=True)
        elif where == "mask key":
            info["masks"][name] = next(iter(info["masks"].values()))
            expect = False
        else:
            dataset["splits"] = {name: dataset["frames"][:1]}
            expect = False
        write_json(data / "dataset.json", dataset)
        write_json(frame / "frame.json", info)
        yield Case(
            f"{where} name {name[:12]!r}",
            "read_all",
            (str(data),),
            root,
            "refuse" if expect else "any",
        )


def pickle_dag(levels: int, key: str = "objects") -> bytes:
    """A dict whose ``key`` is a list of two references to a list of two references... (tiny
    file, 2**levels leaves)."""
    body = b"]q\x00"
    for level in range(1, levels + 1):
        body += b"](h" + bytes([level - 1]) + b"h" + bytes([level - 1]) + b"eq" + bytes([level])
    name = key.encode()
    return (
        b"\x80\x02"
        + body
        + b"}X"
        + struct.pack("<I", len(name))
        + name
        + b"h"
        + bytes([levels])
        + b"s."
    )


def pickle_variant(rng: random.Random, good: dict, marker: Path) -> tuple[str, bytes, bool]:
    """(kind, bytes, must be refused)."""
    command = f"touch {marker}".encode()
    evil = [
        ("os.system", b"cos\nsystem\n(S'" + command + b"'\ntR."),
        ("posix.system", b"cposix\nsystem\n(S'" + command + b"'\ntR."),
        ("eval", b'c__builtin__\neval\n(S\'__import__("os").system("' + command + b"\")'\ntR."),
        ("subprocess", b"csubprocess\ncall\n((S'touch'\nS'" + str(marker).encode() + b"'\nltR."),
        (
            "getattr",
            b"c__builtin__\ngetattr\n(c__builtin__\n__import__\n(S'os'\ntRS'system'\ntR(S'"
            + command
            + b"'\ntR.",
        ),
        ("INST", b"(S'" + command + b"'\nios\nsystem\n."),
        ("OBJ", b"(cos\nsystem\nS'" + command + b"'\no."),
        (
            "STACK_GLOBAL",
            b"\x80\x04\x8c\x02os\x8c\x06system\x93\x8c"
            + bytes([len(command)])
            + command
            + b"\x85R.",
        ),
        ("numpy.load", b"cnumpy\nload\n(S'/etc/passwd'\ntR."),
        ("codecs reduce", b"c_codecs\nencode\n(cos\nsystem\n(S'" + command + b"'\ntRS'x'\ntR."),
    ]
    harmless = [
        ("PERSID", b"Pabc\n."),
        ("EXT1", b"\x80\x02\x82\x01."),
        ("NEXT_BUFFER", b"\x80\x05\x97."),
        ("dag objects", pickle_dag(60)),
        ("dag depth", pickle_dag(40, "depth_image")),
        ("deep", b"\x80\x02" + b"](" * 200000 + b"e" * 200000 + b"."),
        ("bytes8 huge", b"\x80\x04\x8e" + struct.pack("<Q", 2**40) + b"abc."),
        ("long digits", b"L" + b"9" * 100000 + b"L\n."),
        ("truncated", None),
        ("flipped", None),
        ("empty", b""),
    ]
    for key, value in [
        ("objects", None),
        ("objects", 3),
        ("objects", "abc"),
        ("objects", {"a": 1}),
        ("objects", [[1, 2]]),
        ("objects", [{"a": 1}]),
        ("objects", ["a\n", "\x1b[2J"]),
        ("objects", ["x"] * 100000),
        ("objects", [""]),
        ("depth_image", "x"),
        ("depth_image", np.ones((2, 2))),
        ("depth_image", np.array([None] * 4)),
        ("height2D_image", None),
        ("has3D_image", [[1] * 32] * 24),
        (None, [1, 2]),
        (None, None),
        (None, 7),
    ]:
        data = value if key is None else {**good, key: value}
        harmless.append((f"{key} {str(value)[:10]}", pickle.dumps(data, protocol=2)))
    kind, body = rng.choice(evil + harmless)
    whole = pickle.dumps(good, protocol=2)
    if kind == "truncated":
        body = whole[: rng.randrange(len(whole))]
    elif kind == "flipped":
        at = rng.randrange(len(whole))
        body = whole[:at] + bytes([whole[at] ^ 0xFF]) + whole[at + 1 :]
    return kind, body, (kind, body) in evil


def pickles(maker: Maker, count: int):
    for _ in range(count):
        root, data = maker.fresh("rbo")
        kind, body, evil = pickle_variant(maker.rng, maker.made["pickle"], root / "MARKER")
        (data / f"{RBO}.pkl").write_bytes(body)
        yield Case(f"pickle {kind}", "read_all", (str(data),), root, "refuse" if evil else "any")


def values(maker: Maker, count: int):
    """``make_params`` and ``parse_frame_selection`` with wrong values."""
    rng = maker.rng
    numbers = [
        float("nan"),
        float("inf"),
        -1.0,
        0.0,
        10**400,
        "2",
        None,
        [1.0],
        {"a": 1},
        True,
        1e308,
        np.float32(2),
        np.array([1.0, 2.0]),
        2.0,
    ]
    texts = [
        None,
        "",
        ",",
        "0-",
        "-1",
        "1-0",
        "0-" + "9" * 5000,
        "9" * 5000,
        "1e9",
        "٣",
        "0x1",
        "0-99999999999999999999",
        "0,,1",
        " 0 ",
        "0-1\n",
        3,
        b"0",
        ["0"],
        1.5,
        "a",
        "0:1",
    ]
    for n in range(count):
        root = maker.made["work"] / maker.name / f"v{n}"
        root.mkdir(parents=True)
        if n % 2:
            key = rng.choice(["table_sigma", "p_uni", "trust", "posterior_sigma", "shelf_prior"])
            value = rng.choice(numbers)
            if key in ("table_sigma", "p_uni", "trust") and rng.random() < 0.7:
                value = {rng.choice(["color", "edge", "nope", 3, None]): rng.choice(numbers)}
            yield Case(f"make_params {key}={str(value)[:12]}", "make_params", ({key: value},), root)
        else:
            text = rng.choice(texts)
            total = rng.choice([0, 1, 8, -1, 10**30, 2.5, None, "8"])
            yield Case(
                f"parse_frame_selection {str(text)[:12]!r} of {str(total)[:8]}",
                "selection",
                (text, total),
                root,
            )


NOT_FLOATS = [  # JSON numbers that are no finite float64 (Python parses each)
    "1" + "0" * 4299,  # 4300 digits: Python's most
    "-" + "9" * 4300,
    "9" * 400,
    "1e400",
    "-1e400",
    "NaN",
    "Infinity",
    "-Infinity",
]


def number_paths(value, prefix=()):
    """The paths of a JSON value's numbers (not true/false)."""
    if isinstance(value, dict | list):
        for key, item in value.items() if isinstance(value, dict) else enumerate(value):
            yield from number_paths(item, (*prefix, key))
    elif isinstance(value, int | float) and not isinstance(value, bool):
        yield prefix


def with_raw_number(value, path, raw: str) -> str:
    """``value`` as JSON with the number at ``path`` written as ``raw``."""
    value = copy.deepcopy(value)
    parent = value
    for key in path[:-1]:
        parent = parent[key]
    parent[path[-1]] = "@NUMBER@"
    return json.dumps(value).replace('"@NUMBER@"', raw)


def not_floats(maker: Maker, count: int):
    """Numbers that are not finite floats, in every file that holds numbers: a model file
    (counts, sizes, params, params_natural, info), a generic frame.json (intrinsics, poses, the
    bin box) and the camera files ``import`` reads (intrinsics, poses)."""
    rng = maker.rng
    for n in range(count):
        target = ("model", "frame", "camera", "poses")[n % 4]
        if target == "model":
            root, data = maker.fresh("model")
            path, action = data / "model.json", "load_model"
        elif target == "frame":
            root, data = maker.fresh("generic")
            path, action = maker.frame_dir(data) / "frame.json", "read_all"
        else:
            root, data = maker.fresh("generic")
            path, action = root / "outside" / f"{target}.json", "read_camera"
            value = {"K": [600, 0, 320, 0, 600, 240, 0, 0, 1], "width": 64, "height": 48}
            pose = np.eye(4).tolist()
            write_json(path, value if target == "camera" else {"frame-1": pose, "frame-2": pose})
        value = json.loads(path.read_text())
        paths = list(number_paths(value))
        field = rng.choice(sorted({str(path[0]) for path in paths}))  # each field as often
        where = rng.choice([path for path in paths if str(path[0]) == field])
        raw = rng.choice(NOT_FLOATS)
        path.write_text(with_raw_number(value, where, raw))
        place = "/".join(str(key) for key in where)[-40:]
        argument = str(path if action != "read_all" else data)
        free = where[0] in ("info", "width", "height")  # not read as numbers: any outcome
        expect = "any" if free else "refuse"
        yield Case(f"{path.name} {place}={raw[:6]}", action, (argument,), root, expect)


def device_at(path: Path) -> str:
    """A character device node (null's numbers) at ``path`` where we may make one, else a FIFO:
    either is not a regular file, and no system file is ever given as an output."""
    try:
        os.mknod(path, 0o666 | 0o020000, os.makedev(1, 3))
        return "device"
    except (PermissionError, AttributeError):
        os.mkfifo(path)
        return "fifo"


def cli_cases(maker: Maker):
    """(kind, template, make) where make(root, data) -> (argv, outputs, expect)."""
    cases = []

    def case(kind, template, make):
        cases.append((kind, template, make))

    def info_model(change):
        def make(root, data):
            path = data / "model.json"
            change(path)
            return ["info", str(path)], (), "any"

        return make

    def rewrite(path, key, value):
        info = json.loads(path.read_text())
        info[key] = value
        write_json(path, info)

    case("info FIFO model", "model", info_model(lambda p: make_special(p, "fifo")))
    case("info /dev/zero model", "model", info_model(lambda p: make_special(p, "dev-zero")))
    case("info deep JSON", "model", info_model(lambda p: p.write_bytes(b"[" * 100000)))
    case(
        "info 5000-digit number",
        "model",
        info_model(
            lambda p: p.write_text(p.read_text().replace('"version":1', '"version":1' + "0" * 5000))
        ),
    )
    case(
        "info escapes in info",
        "model",
        info_model(
            lambda p: rewrite(p, "info", {"data": "\x1b]0;x\x07\x1b[2J", "frames": "\x1b[31m"})
        ),
    )
    for kind, argv_of in [
        ("fit -o device --force", lambda r, d: ["fit", str(d), "-o", str(r / "dev"), "--force"]),
        (
            "info --tables device --force",
            lambda r, d: ["info", str(d / "model.json"), "--tables", str(r / "dev"), "--force"],
        ),
    ]:

        def make(root, data, argv_of=argv_of):
            device_at(root / "dev")
            return argv_of(root, data), (), "refuse"

        case(kind, "generic" if kind.startswith("fit") else "model", make)
    long_name = "a" * 300 + ".json"
    for kind, tail in [
        ("fit -o /proc", ["-o", "/proc/jaxseg-fuzz.json"]),
        ("fit -o name too long", ["-o", long_name]),
        ("fit --frames huge range", ["--frames", "0-99999999999999999999", "-o", "m.json"]),
        ("fit --frames 5000 digits", ["--frames", "9" * 5000, "-o", "m.json"]),
        ("fit --frames 1e9", ["--frames", "0-1e9", "-o", "m.json"]),
    ]:
        case(kind, "generic", lambda r, d, tail=tail: (["fit", str(d), *tail], (), "refuse"))
    for kind, argv in [
        ("demo --frames 1e9", ["demo", "--frames", "1000000000", "-o", "out"]),
        ("demo --frames -5", ["demo", "--frames", "-5", "-o", "out"]),
        ("demo --frames 5000 digits", ["demo", "--frames", "9" * 5000, "-o", "out"]),
        ("benchmark 1e9 frames", ["benchmark", "-o", "out", "--frames-per-split", "1000000000"]),
        ("benchmark huge size", ["benchmark", "-o", "out", "--size", "100000x100000"]),
    ]:
        case(kind, "generic", lambda r, d, argv=argv: (argv, (r / "cwd" / "out",), "refuse"))
    for kind, tail in [
        ("learn --steps 1e12", ["--steps", "1000000000000"]),
        ("learn --learning-rate nan", ["--learning-rate", "nan"]),
        ("learn --temperature inf", ["--temperature", "inf"]),
    ]:
        case(
            kind,
            "generic",
            lambda r, d, tail=tail: (["learn", str(d), "-o", "m.json", *tail], (), "refuse"),
        )
    for kind, tail in [
        ("evaluate --extra-candidates 1e9", ["--extra-candidates", "1000000000"]),
        ("evaluate --forest-trees 1e9", ["--posterior", "forest", "--forest-trees", "1000000000"]),
        ("evaluate --json /proc", ["--json", "/proc/jaxseg-fuzz.json"]),
    ]:
        case(
            kind,
            "generic",
            lambda r, d, tail=tail: (
                ["evaluate", str(r / "model.json"), str(d), *tail],
                (),
                "refuse",
            ),
        )

    def convert(change, expect="any"):
        def make(root, data):
            change(root, data)
            return ["convert", str(data), str(root / "dest")], (root / "dest",), expect

        return make

    frame = lambda d: maker.frame_dir(d)  # noqa: E731
    case(
        "convert escapes in notes",
        "generic",
        convert(lambda r, d: rewrite(d / "dataset.json", "notes", ["\x1b[2J\x1b]0;x\x07note"])),
    )
    case(
        "convert FIFO dataset.json",
        "generic",
        convert(lambda r, d: make_special(d / "dataset.json", "fifo")),
    )
    case(
        "convert FIFO color.png",
        "generic",
        convert(lambda r, d: make_special(frame(d) / "color.png", "fifo")),
    )
    case(
        "convert png bomb",
        "generic",
        convert(lambda r, d: (frame(d) / "color.png").write_bytes(maker.made["bomb"])),
    )
    case(
        "convert npy huge shape",
        "generic",
        convert(
            lambda r, d: (frame(d) / "depth.npy").write_bytes(
                npy_bytes({"descr": "<f4", "fortran_order": False, "shape": (100000, 100000)})
            )
        ),
    )
    case(
        "convert frame name with newline",
        "generic",
        convert(
            lambda r, d: rewrite(d / "dataset.json", "frames", [maker.made["frame"] + "\n"]),
            "refuse",
        ),
    )
    case(
        "convert color links outside",
        "generic",
        convert(
            lambda r, d: (
                shutil.copy(frame(d) / "color.png", r / "outside" / "c.png"),
                (frame(d) / "color.png").unlink(),
                (frame(d) / "color.png").symlink_to(r / "outside" / "c.png"),
            ),
            "refuse",
        ),
    )
    case(
        "convert rbo dag pickle",
        "rbo",
        convert(lambda r, d: (d / f"{RBO}.pkl").write_bytes(pickle_dag(60))),
    )
    case(
        "convert rbo os.system pickle",
        "rbo",
        convert(
            lambda r, d: (d / f"{RBO}.pkl").write_bytes(
                b"cos\nsystem\n(S'touch " + str(r / "MARKER").encode() + b"'\ntR."
            ),
            "refuse",
        ),
    )
    if maker.made["mit"] is not None:

        def cam(old, new):
            def change(r, d):
                path = d / "scene" / "cam.info.txt"
                path.write_text(path.read_text().replace(old, new, 1))

            return change

        pose = " 9.99874572e-01\t -1.58379443e-02\t  0.00000000e+00\t  1.47328990e+00\t"
        case(
            "convert mit objects null",
            "mit",
            lambda r, d: (
                (
                    cam('["creativity', 'null, ["x')(r, d),
                    ["convert", str(d / "scene"), str(r / "dest")],
                )[1:]
                + ((r / "dest",), "any")
            ),
        )
        case(
            "convert mit singular bin pose",
            "mit",
            lambda r, d: (
                (cam(pose, " 0 0 0 1.47")(r, d), ["convert", str(d / "scene"), str(r / "dest")])[1:]
                + ((r / "dest",), "refuse")
            ),
        )

    def resume(change, flag="--force"):
        def make(root, data):
            out = root / "cwd" / "segments"
            victim = root / "outside" / "victim"
            victim.mkdir()
            record = {"code_sha256": "c", "model_sha256": "m", "files": ["keep.png"]}
            write_json(victim / "settings.json", record)
            shutil.copy(root / "outside" / "color.png", victim / "keep.png")
            out.mkdir()
            change(out / maker.made["frame"], victim)
            shutil.copy(maker.made["model"], root / "model.json")
            argv = ["segment", str(root / "model.json"), str(data), "-o", str(out), flag]
            return argv, (out,), "any"

        return make

    case(
        "segment --force frame folder links outside",
        "generic",
        resume(lambda f, v: f.symlink_to(v)),
    )
    case(
        "segment --force settings.json deep",
        "generic",
        resume(lambda f, v: (f.mkdir(), (f / "settings.json").write_bytes(b'{"a":' * 100000))),
    )
    case(
        "segment --resume frame folder links outside",
        "generic",
        resume(lambda f, v: f.symlink_to(v), "--resume"),
    )
    return cases


REFUSED_NAMES = {  # names no file system takes: over NAME_MAX (255 bytes) or PATH_MAX (4096)
    "256 bytes": "n" * 256,
    "300 bytes": "n" * 300 + ".json",
    "130 two-byte letters": "\u00e9" * 130,
    "a path of 4250 bytes": "/".join(["b" * 249] * 17),
}


def refused_names(maker: Maker):
    """Every writing command (and a reading one) with a name the file system refuses where a
    file or folder goes: one line, exit 2, nothing written."""
    writers = [
        ("fit -o", lambda r, d, n: ["fit", str(d), "-o", n]),
        ("segment -o", lambda r, d, n: ["segment", str(r / "model.json"), str(d), "-o", n]),
        (
            "segment --coco",
            lambda r, d, n: ["segment", str(r / "model.json"), str(d), "-o", "o", "--coco", n],
        ),
        (
            "evaluate --json",
            lambda r, d, n: ["evaluate", str(r / "model.json"), str(d), "--json", n],
        ),
        (
            "evaluate --report",
            lambda r, d, n: ["evaluate", str(r / "model.json"), str(d), "--report", n],
        ),
        ("convert DEST", lambda r, d, n: ["convert", str(d), n]),
        ("import DEST", lambda r, d, n: ["import", n, "--color", str(d), "--objects", "a"]),
        ("show -o", lambda r, d, n: ["show", str(d), "-o", n]),
        ("info --tables", lambda r, d, n: ["info", str(r / "model.json"), "--tables", n]),
        ("benchmark -o", lambda r, d, n: ["benchmark", "-o", n]),
        ("learn -o", lambda r, d, n: ["learn", str(d), "-o", n]),
        ("demo -o", lambda r, d, n: ["demo", "-o", n]),
        ("fit DATA", lambda r, d, n: ["fit", n, "-o", "m.json"]),
        ("segment MODEL", lambda r, d, n: ["segment", n, str(d), "-o", "o"]),
    ]
    cases = []
    for command, argv_of in writers:
        for kind, name in REFUSED_NAMES.items():

            def make(root, data, argv_of=argv_of, name=name):
                return argv_of(root, data, name), (), "refuse"

            cases.append((f"{command} {kind}", "generic", make))
    return cases


def cli(maker: Maker, cases=None):
    for kind, template, make in cases or cli_cases(maker):
        root, data = maker.fresh(template)
        for folder in ("cwd", "home", "tmp", "nodata"):
            (root / folder).mkdir()
        if not (root / "model.json").exists():
            shutil.copy(maker.made["model"], root / "model.json")
        argv, outputs, expect = make(root, data)
        env = {
            "PATH": os.environ.get("PATH", "/usr/bin:/bin"),
            "HOME": str(root / "home"),
            "TMPDIR": str(root / "tmp"),
            "JAXSEG_CACHE": str(maker.made["cache"]),  # a case compiles once a session
            "JAX_PLATFORMS": "cpu",
            "JAXSEG_DATA": str(root / "nodata"),
        }
        yield Case(kind, "cli", (["-q", *argv], str(root / "cwd"), env), root, expect, outputs)


# ---- the tests ---------------------------------------------------------------------------

CLASSES = {  # name -> (generator, cases, least cases asserted)
    "json-files": (json_files, 300, 300),
    "records": (records, 200, 200),
    "geometry": (geometry, 90, 90),
    "cam-info": (cam_info, 120, 120),
    "mit-files": (mit_files, 90, 90),
    "npy": (npy_files, 200, 200),
    "images": (images, 240, 240),
    "special-files": (special_files, 196, 150),
    "symlinks": (symlinks, 96, 96),
    "names": (names, 184, 184),
    "pickles": (pickles, 300, 300),
    "values": (values, 300, 300),
    "not-floats": (not_floats, 160, 160),
}
MIT_CLASSES = {"cam-info", "mit-files"}


@pytest.mark.parametrize("name", CLASSES)
def test_hostile_input_through_the_api(name, made, fuzzer):
    generate, count, least = CLASSES[name]
    if name in MIT_CLASSES and made["mit"] is None:
        pytest.skip(f"real data {data_root() / 'apc2016-mit-binB'} is absent")
    failures = fuzzer.check(name, generate(Maker(made, name), count))
    assert fuzzer.stats[name][0] >= least
    assert not failures, report(failures)


def test_hostile_input_through_the_command_line(made, fuzzer):
    failures = fuzzer.check("cli", cli(Maker(made, "cli")))
    assert fuzzer.stats["cli"][0] >= 30
    assert not failures, report(failures)


def test_names_the_file_system_refuses_are_one_line(made, fuzzer):
    maker = Maker(made, "refused-names")
    failures = fuzzer.check("refused-names", cli(maker, refused_names(maker)))
    assert fuzzer.stats["refused-names"][0] == 14 * len(REFUSED_NAMES)
    assert not failures, report(failures)


def test_the_real_command_as_well(made, fuzzer, tmp_path):
    """A few cases through ``python -m jaxseg`` itself (JAX's start-up each), all at once."""
    start, runs = time.monotonic(), []
    for n, (kind, template, make) in enumerate(cli_cases(Maker(made, "command"))):
        if kind in ("info FIFO model", "info deep JSON", "demo --frames 1e9"):
            case = next(cli(Maker(made, f"command-{n}"), [(kind, template, make)]))
            argv, cwd, env = case.args
            env = {**env, "PYTHONPATH": str(Path(__file__).resolve().parents[1])}
            before = snapshot(case.root)
            limits = f"ulimit -v {MEMORY_BYTES >> 10} && ulimit -t {int(CLI_SECONDS)}"
            limited = ["sh", "-c", f'{limits} && exec "$@"', "jaxseg"]
            command = [*limited, sys.executable, "-m", "jaxseg", *argv]
            pipe = subprocess.PIPE
            process = subprocess.Popen(command, cwd=cwd, env=env, stdout=pipe, stderr=pipe)
            runs.append((case, before, process))
    failures, deadline = [], time.monotonic() + wall_limit(CLI_SECONDS)  # a backstop: CPU first
    for case, before, process in runs:
        try:
            out, err = process.communicate(timeout=max(0.1, deadline - time.monotonic()))
            status, detail = "exit", str(process.returncode)
        except subprocess.TimeoutExpired:
            process.kill()
            out, err = process.communicate()
            status, detail = "hang", f"blocked: still running after {wall_limit(CLI_SECONDS):.0f} s"
        problems = judge(
            case, status, detail, out.decode(errors="replace"), err.decode(errors="replace")
        )
        problems += [
            f"changed {p}" for p in changes(before, snapshot(case.root), case.root, case.outputs)
        ]
        failures += [f"{case.kind}: {'; '.join(problems)}"] if problems else []
    fuzzer.stats["command"] = (len(runs), len(failures), time.monotonic() - start, (0, ""))
    assert len(runs) == 3
    assert not failures, report(failures)
