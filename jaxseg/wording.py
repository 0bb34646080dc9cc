"""How messages say things: counts of things."""


def counted(count: int, noun: str) -> str:
    """``count`` and ``noun``, plural unless it is one.

    >>> counted(1, "frame"), counted(3, "frame")
    ('1 frame', '3 frames')
    """
    return f"{count} {noun}{'s' * (count != 1)}"
