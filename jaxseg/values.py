"""Numbers from user data, checked in one place: ``finite_float`` (a finite float64 from a JSON
number or a word of a text file) and ``bounded_int`` (a whole number within stated bounds, from
an int or ASCII digits). Pure Python: the command line uses them before importing anything heavy.
(Candidates for ``checks.py``.)"""

from __future__ import annotations

import math
from numbers import Integral, Real

from .errors import DataError, JaxsegError

MAX_NUMBER_TEXT = 64  # characters of one number's text: 1e308 needs 5, 17 digits say any float


def shown(value, most: int = 24) -> str:
    """``value`` as text for a message, cut to ``most`` characters; an int of any size
    (``str`` refuses one of over 4300 digits), text quoted.

    >>> shown(10**5000), shown("abc"), shown(0.5)
    ('a number of about 5000 digits', "'abc'", '0.5')
    """
    if isinstance(value, int) and value.bit_length() > 10_000:  # over str's 4300 digits
        return f"a number of about {int(value.bit_length() * 0.30103)} digits"
    try:
        text = repr(value) if isinstance(value, str) else str(value)
    except (ValueError, RecursionError):  # it holds such a number, or nests very deeply
        return f"a {type(value).__name__} that cannot be shown"
    return text if len(text) <= most else text[: most - 3] + "..."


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
            raise error(f"{what} must be a number, got {shown(value)}")
        try:
            number = float(value)
        except ValueError:
            raise error(f"{what} must be a number, got {shown(value)}") from None
    else:
        if isinstance(value, bool) or not isinstance(value, Real):
            raise error(f"{what} must be a number, got {shown(value)}")
        try:
            number = float(value)
        except (OverflowError, ValueError):
            number = math.inf
    if not math.isfinite(number):
        raise error(f"{what} must be a finite number, got {shown(value)}")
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
            raise error(f"{wanted}, got {shown(value)}")
        if len(digits.lstrip("0")) > max(len(str(abs(least))), len(str(abs(most)))):
            raise error(f"{wanted}, got {shown(value)}")
        number = int(value)
    elif isinstance(value, Integral) and not isinstance(value, bool):
        number = int(value)
    else:
        raise error(f"{wanted}, got {shown(value)}")
    if not least <= number <= most:
        raise error(f"{wanted}, got {shown(number)}")
    return number


def json_kind(value) -> str:
    """What a JSON value is, for a message (never the value itself: it may be nested deeply).

    >>> json_kind(None), json_kind([[1]]), json_kind(2), json_kind("a")
    ('null', 'a list', 'a number', 'text')
    """
    kinds = {type(None): "null", bool: "true/false", dict: "an object", list: "a list"}
    kinds[str] = "text"
    return kinds.get(type(value), "a number" if isinstance(value, Real) else type(value).__name__)
