"""Camera files as users have them, read without guesswork: the MIT-Princeton ``cam.info.txt``
(its colour intrinsics, bin-to-world and camera-to-world blocks), a ROS ``camera_info`` YAML
(the few keys needed, read here: jaxseg has no YAML dependency) and a 3x3 matrix (.npy)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..checks import check_pose, finite_float
from ..errors import DataError
from ..files import CAM_INFO, JSON, read_npy, read_text
from ..frame import check_intrinsics

COLOR_INTRINSICS = "Color camera intrinsic"
BIN_TO_WORLD = "Bin-to-world"
CAMERA_TO_WORLD = "Camera-to-world"


def is_cam_info(path: Path) -> bool:
    """Whether ``path`` is named as, or begins as, an MIT-Princeton cam.info.txt."""
    if path.name.endswith("cam.info.txt"):
        return True
    if path.suffix.lower() != ".txt":
        return False
    return read_text(path, CAM_INFO).lstrip().startswith("#")


def cam_info_blocks(path: Path) -> dict[str, list[str]]:
    """A cam.info.txt's blocks: title (less its ``#``) -> the lines below it."""
    blocks = {}
    for block in re.split(r"\n(?=#)", read_text(path, CAM_INFO).strip()):
        lines = block.strip().splitlines()
        if lines:
            blocks[lines[0].lstrip("#").strip()] = lines[1:]
    return blocks


def block_matrix(lines: list[str], shape: tuple[int, int], where: str) -> np.ndarray:
    """A block's matrix of finite numbers, exactly as many as ``shape`` holds."""
    words = [word for line in lines for word in line.split()]
    if len(words) != shape[0] * shape[1]:
        raise DataError(
            f"{where}: expected a {shape[0]}x{shape[1]} matrix, got {len(words)} numbers"
        )
    return np.array(text_numbers(words, where)).reshape(shape)


def text_numbers(words: list[str], where: str) -> list[float]:
    """Finite numbers from their words (``finite_float``), each named by its place."""
    return [finite_float(word, f"{where} entry {i + 1}", text=True) for i, word in enumerate(words)]


def _block(path: Path, title: str) -> list[str]:
    blocks = cam_info_blocks(path)
    found = [lines for name, lines in blocks.items() if name.startswith(title)]
    if not found:
        raise DataError(f"{path}: no '# {title}...' block (an MIT-Princeton cam.info.txt has one)")
    return found[0]


def cam_info_intrinsics(path: Path) -> np.ndarray:
    """The colour camera's matrix of a cam.info.txt."""
    where = f"{path}: {COLOR_INTRINSICS} matrix"
    return check_intrinsics(block_matrix(_block(path, COLOR_INTRINSICS), (3, 3), where), where)


def cam_info_poses(path: Path, title: str) -> tuple[np.ndarray | None, dict[str, np.ndarray]]:
    """A cam.info.txt's bin-to-world pose (one 4x4: ``title`` ``BIN_TO_WORLD``) or its
    camera-to-world poses (frame name -> 4x4: ``CAMERA_TO_WORLD``), checked rigid."""
    if title == BIN_TO_WORLD:
        where = f"{path}: {BIN_TO_WORLD}"
        return check_pose(block_matrix(_block(path, title), (4, 4), where), where), {}
    poses = {}
    for name, lines in cam_info_blocks(path).items():
        frame = re.search(r"(frame-[0-9]+)", name) if name.startswith(title) else None
        if frame:
            where = f"{path}: {CAMERA_TO_WORLD} of {frame[1]}"
            poses[frame[1]] = check_pose(block_matrix(lines, (4, 4), where), where)
    if not poses:
        raise DataError(f"{path}: no '# {title} ... for frame-N' blocks")
    return None, poses


def yaml_numbers(text: str, key: str) -> list[str] | None:
    """The words of a YAML key's list of numbers (``key: [1, 2, ...]``, over lines too, or a
    block list of ``- 1`` lines), or of its scalar; None where the key is absent."""
    match = re.search(rf"^[ \t]*{re.escape(key)}[ \t]*:[ \t]*(.*)$", text, re.MULTILINE)
    if match is None:
        return None
    rest = text[match.start(1) :]
    if rest.startswith("["):
        end = rest.find("]")
        if end < 0:
            raise DataError(f"{key}: a list opened with [ is never closed")
        return [word for word in re.split(r"[\s,]+", rest[1:end]) if word]
    if match[1].strip():
        return [match[1].strip().split("#")[0].strip()]
    items = re.match(r"(?:\n[ \t]*-[ \t]*[^\n]*)+", rest[len(match[1]) :])
    lines = items[0].strip().splitlines() if items else []
    return [line.split("-", 1)[1].strip() for line in lines]


def read_ros_yaml(path: Path) -> tuple[np.ndarray, tuple[int, int] | None]:
    """A ROS ``camera_info`` YAML (camera_calibration's ``camera_matrix: data: [...]`` with
    ``image_width``/``image_height``, or a message's ``K``/``k`` with ``width``/``height``):
    the 3x3 matrix and the (width, height) where given."""
    text = read_text(path, JSON)
    data = None
    block = re.search(r"^camera_matrix[ \t]*:[^\n]*\n((?:[ \t]+[^\n]*\n?)+)", text, re.MULTILINE)
    if block:
        data = yaml_numbers(block[1], "data")
    for key in ("K", "k"):
        data = data if data is not None else yaml_numbers(text, key)
    if data is None:
        raise DataError(f"{path}: no camera_matrix data, K or k (a ROS camera_info YAML has one)")
    if len(data) != 9:
        raise DataError(f"{path}: the camera matrix must be 9 numbers, got {len(data)}")
    where = f"{path}: camera matrix"
    matrix = check_intrinsics(np.array(text_numbers(data, where)).reshape(3, 3), where)
    size = [yaml_numbers(text, key) for key in ("image_width", "image_height")]
    if None in size:
        size = [yaml_numbers(text, key) for key in ("width", "height")]
    if None in size or not all(len(words) == 1 for words in size):
        return matrix, None
    width, height = (finite_float(words[0], f"{path}: image size", text=True) for words in size)
    return matrix, (int(width), int(height))


def read_matrix_npy(path: Path) -> np.ndarray:
    """A 3x3 camera matrix saved with numpy.save."""
    array = read_npy(path)
    if array.shape != (3, 3) or array.dtype.kind not in "iuf":
        raise DataError(f"{path}: a camera matrix .npy must hold 3x3 numbers, not {array.shape}")
    return check_intrinsics(array.astype(np.float64), str(path))
