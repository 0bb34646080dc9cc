"""Every input check and message helper, one convention: ``check_*`` returns the value it
checked (cleaned) or raises a ``JaxsegError`` subclass whose one line names where and what;
``is_*`` answers yes or no. Messages show values through ``shown`` and count through ``counted``."""

from __future__ import annotations

import math
import re
from numbers import Integral, Real
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import DataError, JaxsegError

if TYPE_CHECKING:  # numpy and the box type load only when a check needs them
    import numpy as np

    from .geometry import BinBox

SAFE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.+-]*")  # the whole name: fullmatch
OVERLAY = "overlay"  # segment writes <frame>/overlay.png beside each <frame>/<object>.png
MAX_NAME = 200  # characters: with ".png", or a ".partial-" prefix, within 255-byte file names


def check_name(name: str, what: str) -> str:
    """``name`` if it is safe as a file name (letters, digits, ``_.+-``; at most ``MAX_NAME``),
    else DataError; an object may not be called ``overlay`` in any case (its mask would be the
    overlay's file).

    >>> check_name("frame-000001", "frame")
    'frame-000001'
    """
    if not isinstance(name, str) or not SAFE_NAME.fullmatch(name):
        raise DataError(f"{what} name {name!r} is not usable as a file name (use [A-Za-z0-9_.+-])")
    if len(name) > MAX_NAME:
        raise DataError(
            f"{what} name {name[:20]}... has {len(name)} characters; file names allow "
            f"{MAX_NAME} here"
        )
    if what == "object" and name.lower() == OVERLAY:  # Overlay.png is overlay.png on macOS
        raise DataError(
            f"object name {name!r} is taken: segment writes {OVERLAY}.png beside the masks"
        )
    return name


def clash(names) -> tuple[str, str] | None:
    """The first two of ``names`` that are one file name on a disk that ignores case (macOS,
    Windows: ``Book.png`` is ``book.png``), equal names included; None if there are none.

    >>> clash(["book", "cup", "Book"])
    ('book', 'Book')
    """
    seen = {}
    for name in names:
        if name.lower() in seen:
            return seen[name.lower()], name
        seen[name.lower()] = name
    return None


def counted(count: int, noun: str) -> str:
    """``count`` and ``noun``, plural unless it is one.

    >>> counted(1, "frame"), counted(3, "frame")
    ('1 frame', '3 frames')
    """
    return f"{count} {noun}{'s' * (count != 1)}"


def shown(value, most: int = 24, *, quote: bool = False) -> str:
    r"""``value`` as text for a message: control characters escaped (``printable``: text from a
    file cannot drive the terminal), cut to ``most`` characters; an int of any size (``str``
    refuses one of over 4300 digits); text in quotes with ``quote``.

    >>> shown(0.5), shown(10**30, 12), shown("a\x1b[2J"), shown("abc", quote=True)
    ('0.5', '100000000...', 'a\\x1b[2J', "'abc'")
    >>> shown(10**5000)
    'a number of about 5000 digits'
    """
    if isinstance(value, int) and value.bit_length() > 10_000:  # over str's 4300 digits
        return f"a number of about {int(value.bit_length() * 0.30103)} digits"
    try:
        text = repr(value) if quote and isinstance(value, str) else str(value)
    except (ValueError, RecursionError):  # it holds such a number, or nests very deeply
        return f"a {type(value).__name__} that cannot be shown"
    text = printable(text)
    return text if len(text) <= most else text[: most - 3] + "..."


MAX_NUMBER_TEXT = 64  # characters of one number's text: 1e308 needs 5, 17 digits say any float


def finite_float(value, what: str, *, text: bool = False, error: type = DataError) -> float:
    """``value`` as a finite float, else ``error`` naming ``what``: a real number (not a
    bool) or, with ``text``, the text of one (a word of a text file); never inf, NaN, or an
    integer too large for float64.

    >>> finite_float(0.5, "x"), finite_float("-2e3", "x", text=True)
    (0.5, -2000.0)
    >>> finite_float(10**400, "f.json: fx")
    Traceback (most recent call last):
    ...
    jaxseg.errors.DataError: f.json: fx must be a finite number, got 100000000000000000000...
    """
    if text:
        if not isinstance(value, str) or len(value.strip()) > MAX_NUMBER_TEXT:
            raise error(f"{what} must be a number, got {shown(value, quote=True)}")
        try:
            number = float(value)
        except ValueError:
            raise error(f"{what} must be a number, got {shown(value, quote=True)}") from None
    else:
        if isinstance(value, bool) or not isinstance(value, Real):
            raise error(f"{what} must be a number, got {shown(value, quote=True)}")
        try:
            number = float(value)
        except (OverflowError, ValueError):
            number = math.inf
    if not math.isfinite(number):
        raise error(f"{what} must be a finite number, got {shown(value, quote=True)}")
    return number


def bounded_int(value, what: str, least: int, most: int, *, error: type = JaxsegError) -> int:
    """``value`` as an int from ``least`` to ``most``, else ``error`` naming ``what``: an
    integer (not a bool) or its ASCII digits (a sign allowed); a number of thousands of
    digits is out of range, not Python's 4300-digit ``ValueError``.

    >>> bounded_int("12", "--frames", 0, 100)
    12
    >>> bounded_int("9" * 5000, "--frames", 0, 100)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    jaxseg.errors.JaxsegError: --frames must be a whole number from 0 to 100, got '99999...
    """
    wanted = f"{what} must be a whole number from {least} to {most}"
    if isinstance(value, str):
        digits = value.strip().removeprefix("-").removeprefix("+")
        if not (digits.isascii() and digits.isdigit()):
            raise error(f"{wanted}, got {shown(value, quote=True)}")
        if len(digits.lstrip("0")) > max(len(str(abs(least))), len(str(abs(most)))):
            raise error(f"{wanted}, got {shown(value, quote=True)}")
        number = int(value)
    elif isinstance(value, Integral) and not isinstance(value, bool):
        number = int(value)
    else:
        raise error(f"{wanted}, got {shown(value, quote=True)}")
    if not least <= number <= most:
        raise error(f"{wanted}, got {shown(number, quote=True)}")
    return number


def json_kind(value) -> str:
    """What a JSON value is, for a message (never the value itself: it may be nested deeply).

    >>> json_kind(None), json_kind([[1]]), json_kind(2), json_kind("a")
    ('null', 'a list', 'a number', 'text')
    """
    kinds = {type(None): "null", bool: "true/false", dict: "an object", list: "a list"}
    kinds[str] = "text"
    return kinds.get(type(value), "a number" if isinstance(value, Real) else type(value).__name__)


CONTROLS = re.compile("[\x00-\x1f\x7f-\x9f\u200b-\u200f\u202a-\u202e\u2066-\u2069]")


def printable(text: str) -> str:
    r"""``text`` with control characters (C0, DEL, C1, and the invisible and bidirectional
    marks) escaped as Python escapes them, so that text from a file cannot drive the terminal.

    >>> printable("red\x1b[31m line\n")
    'red\\x1b[31m line\\n'
    """
    return CONTROLS.sub(lambda match: match[0].encode("unicode_escape").decode("ascii"), text)


def is_number(value) -> bool:
    """Whether ``value`` is one real number (Python, NumPy or JAX; not text, not a bool).

    >>> import numpy as np
    >>> is_number(0.5), is_number(np.float32(2)), is_number(10**30), is_number("3"), is_number(True)
    (True, True, True, False, False)
    """
    import numpy as np

    if isinstance(value, bool):
        return False
    if isinstance(value, Real):  # Python numbers of any size, NumPy scalars
        return True
    return np.ndim(value) == 0 and np.asarray(value).dtype.kind in "iuf"  # 0-d arrays


def is_finite_number(value) -> bool:
    """``is_number`` and finite as a float64.

    >>> is_finite_number(1e300), is_finite_number(10**400), is_finite_number(float("nan"))
    (True, False, False)
    """
    try:
        return is_number(value) and math.isfinite(float(value))
    except OverflowError:
        return False


def check_pose(pose: np.ndarray, name: str) -> np.ndarray:
    """Return ``pose`` as float64 after checking it is a finite rigid 4x4 transform."""
    import numpy as np

    pose = np.asarray(pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise DataError(f"{name} must be a finite 4x4 matrix, got shape {pose.shape}")
    rotation = pose[:3, :3]
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-3) or not np.allclose(
        pose[3], [0, 0, 0, 1]
    ):
        raise DataError(f"{name} is not a rigid transform (rotation not orthonormal)")
    if np.linalg.det(rotation) < 0:
        raise DataError(f"{name} is not a rigid transform (a reflection: its determinant is -1)")
    return pose


def check_bin_box(box: BinBox, where: str) -> BinBox:
    """``box`` if it is a box: finite numbers, the back wall behind the open front (depth >
    0), right < left and floor < ceiling; else DataError, ``where`` first."""
    import numpy as np

    from .geometry import BinBox

    if not isinstance(box, BinBox):
        raise DataError(f"{where}: bin_box must be a BinBox, not {type(box).__name__}")
    for field, number in box._asdict().items():
        if not np.isfinite(number):
            raise DataError(f"{where}: bin_box {field} is {number}, not a finite number")
    if box.depth <= 0:
        raise DataError(
            f"{where}: bin_box depth is {box.depth}: the back wall's x must be > 0 (the open "
            "front is x = 0)"
        )
    for low, high, axis in (
        ("right", "left", "y points to the left"),
        ("floor", "ceiling", "z points up"),
    ):
        if not getattr(box, low) < getattr(box, high):
            raise DataError(
                f"{where}: bin_box {low} ({getattr(box, low)}) must be less than {high} "
                f"({getattr(box, high)}): in the bin frame {axis}"
            )
    return box


NAME_MAX = 255  # bytes of one file name (Linux, macOS and Windows file systems)
PATH_MAX = 4096  # bytes of a whole path (Linux)


def check_path_name(text, what: str) -> str:
    """``text`` if a file system could take it as a path: no part over ``NAME_MAX`` bytes, the
    whole within ``PATH_MAX``, no NUL; else DataError naming ``what`` (never the OSError that
    ``Path.exists`` raises for such a name).

    >>> check_path_name("out/a.json", "--output")
    'out/a.json'
    >>> check_path_name("a" * 300, "--output")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    jaxseg.errors.DataError: --output: 'aaa... has a part of 300 bytes; file names allow at most 255
    """
    import os

    encoded = os.fsencode(text)
    if b"\0" in encoded:
        raise DataError(f"{what}: {shown(text, quote=True)} holds a NUL character")
    longest = max((len(part) for part in encoded.split(b"/")), default=0)
    if longest > NAME_MAX:
        raise DataError(
            f"{what}: {shown(text, quote=True)} has a part of {longest} bytes; file names "
            f"allow at most {NAME_MAX}"
        )
    if len(encoded) > PATH_MAX:
        raise DataError(f"{what}: a path of {len(encoded)} bytes; paths allow at most {PATH_MAX}")
    return text


def check_png_name(path: str | Path) -> None:
    """Refuse a name for a PNG file that does not end in .png (callers check before work)."""
    if Path(path).suffix.lower() != ".png":
        raise JaxsegError(f"{path} would hold a PNG: give a name ending in .png")


DEPTH_WINDOW_M = (0.1, 10.0)  # median depth of RGB-D cameras' working range, metres
BOX_MARGIN_M = 0.1  # a depth point within this of the bin box counts as in it
LEAST_IN_BOX = 0.5  # share of depth points in the box below which the depth or pose is wrong
DEPTH_DISTANCE_RATIO = 3.0  # median depth over the camera's distance to the box's centre
ACCEPT_FLAG = "--accept-implausible-depth"


def depth_in_box(depth, intrinsics, bin_from_camera, box, step: int = 4) -> tuple[float, float]:
    """(share of the valid depth points within ``BOX_MARGIN_M`` of ``box``, the camera's
    distance to the box's centre), on every ``step``-th pixel; ``box`` in the bin frame."""
    import numpy as np

    from .geometry import sampled_points

    intrinsics = np.asarray(intrinsics, np.float64)
    points = sampled_points(depth, intrinsics, bin_from_camera, step).T
    low = np.array([0.0, box.right, box.floor]) - BOX_MARGIN_M
    high = np.array([box.depth, box.left, box.ceiling]) + BOX_MARGIN_M
    inside = np.all((points > low[:, None]) & (points < high[:, None]), axis=0)
    centre = (low + high) / 2
    share = float(inside.mean()) if inside.size else 1.0
    return share, float(np.linalg.norm(bin_from_camera[:3, 3] - centre))


def check_depth_plausible(
    depth,
    where: str,
    *,
    scale=None,
    intrinsics=None,
    bin_from_camera=None,
    box=None,
    fix="",
    alternatives=None,
) -> None:
    """Refuse depth (metres, NaN = none) that a wrong depth scale or pose makes: a median
    outside ``DEPTH_WINDOW_M``; with the bin's geometry, a median more than
    ``DEPTH_DISTANCE_RATIO`` times off the camera's distance to the box, or fewer than
    ``LEAST_IN_BOX`` of the points in the box. One line: ``where``, the figure, the likely
    fix (``fix``: how to keep the depth anyway); where most points miss the box, the pose's
    inverse and ``alternatives`` (what was likely mistaken -> the pose it gives, e.g. a world
    pose given the other way round) are tried, and the first that fits is named."""
    import numpy as np

    sampled = depth[::4, ::4]  # every 16th pixel: the figures of a whole frame, 16x faster
    valid = sampled[np.isfinite(sampled) & (sampled > 0)]
    if not valid.size:
        return
    median = float(np.median(valid))
    keep = f"; {fix}" if fix else ""

    def rescaled(ratio: float) -> str:
        better = 10 ** round(math.log10(scale / ratio)) if scale else None
        wrong = better not in (None, scale)
        return f" ({better:g} metres per unit, not {scale:g}?)" if wrong else ""

    low, high = DEPTH_WINDOW_M
    if not low <= median <= high:
        ratio = median / math.sqrt(low * high)  # to put the median near 1 m
        raise DataError(
            f"{where}: median depth {median:.3g} m is outside {low:g}-{high:g} m, RGB-D "
            f"cameras' range: the depth scale is likely wrong{rescaled(ratio)}{keep}"
        )
    if bin_from_camera is None or box is None or intrinsics is None:
        return
    share, distance = depth_in_box(depth, intrinsics, bin_from_camera, box)
    ratio = median / max(distance, 1e-6)
    fits = share >= LEAST_IN_BOX and 1 / DEPTH_DISTANCE_RATIO <= ratio <= DEPTH_DISTANCE_RATIO
    if fits:
        return
    mended = _mended_pose(depth, median, intrinsics, bin_from_camera, box, alternatives)
    if not 1 / DEPTH_DISTANCE_RATIO <= ratio <= DEPTH_DISTANCE_RATIO:
        likely = mended or f"the depth scale is likely wrong{rescaled(ratio)}, or the pose"
        raise DataError(
            f"{where}: median depth {median:.3g} m, but the pose puts the camera {distance:.2f} m "
            f"from the bin's centre ({ratio:.1f} x): {likely}{keep}"
        )
    likely = mended or "check the pose (the camera in the bin frame, metres) and the box"
    raise DataError(
        f"{where}: only {share:.0%} of the depth points lie within {BOX_MARGIN_M:g} m of "
        f"the bin box (at least {LEAST_IN_BOX:.0%} should): {likely}{keep}"
    )


def _mended_pose(depth, median, intrinsics, bin_from_camera, box, alternatives) -> str:
    """What the first pose that fits the depth says was mistaken ("" where none fits): the
    pose's inverse, then ``alternatives`` (what was mistaken -> the pose it gives)."""
    import numpy as np

    tried = {"the pose is given the other way round (its inverse": np.linalg.inv(bin_from_camera)}
    for what, pose in {**tried, **(alternatives or {})}.items():
        share, distance = depth_in_box(depth, intrinsics, pose, box)
        ratio = median / max(distance, 1e-6)
        if share >= LEAST_IN_BOX and 1 / DEPTH_DISTANCE_RATIO <= ratio <= DEPTH_DISTANCE_RATIO:
            return f"{what} puts {share:.0%} of the points in the box)"
    return ""
