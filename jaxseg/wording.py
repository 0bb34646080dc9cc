"""How messages say things: counts of things, values cut to a readable length."""


def counted(count: int, noun: str) -> str:
    """``count`` and ``noun``, plural unless it is one.

    >>> counted(1, "frame"), counted(3, "frame")
    ('1 frame', '3 frames')
    """
    return f"{count} {noun}{'s' * (count != 1)}"


def shown(value, most: int = 24) -> str:
    """``value`` as text for a message, cut to ``most`` characters (a 400-digit number).

    >>> shown(0.5), shown(10**30, 12)
    ('0.5', '100000000...')
    """
    text = str(value)
    return text if len(text) <= most else text[: most - 3] + "..."
