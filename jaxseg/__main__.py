"""``python -m jaxseg`` is the ``jaxseg`` command."""

from .cli import run

run()
