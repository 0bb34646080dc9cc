"""Names that become file names: frames name folders, objects name mask files."""

import re

from .errors import DataError

SAFE_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.+-]*$")
OVERLAY = "overlay"  # segment writes <frame>/overlay.png beside each <frame>/<object>.png
MAX_NAME = 200  # characters: with ".png", or a ".partial-" prefix, within 255-byte file names


def check_name(name: str, what: str) -> str:
    """``name`` if it is safe as a file name (letters, digits, ``_.+-``; at most ``MAX_NAME``),
    else DataError; an object may not be called ``overlay`` in any case (its mask would be the
    overlay's file).

    >>> check_name("frame-000001", "frame")
    'frame-000001'
    """
    if not isinstance(name, str) or not SAFE_NAME.match(name):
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
