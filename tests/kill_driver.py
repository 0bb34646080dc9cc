"""Run the ``jaxseg`` command (its arguments: this script's) with a fault planted in the one place
every written file passes through (``jaxseg.files.fill_temporary``): ``JAXSEG_KILL_AT="N:before"``
kills the process with SIGKILL as it starts its N-th file, ``"N:half"`` once half of it is in the
temporary file; ``JAXSEG_COUNT_WRITES=FILE`` appends one byte to FILE per file written."""

import os
import signal
import sys

from jaxseg import files


def planted(real, kill: str, counter: str):
    point, how = (int(kill.split(":")[0]), kill.split(":")[1]) if kill else (0, "")
    calls = []

    def fill(handle: int, data: bytes, durable: bool) -> None:
        calls.append(1)
        if counter:
            with open(counter, "ab") as stream:
                stream.write(b".")
        if len(calls) == point:
            if how == "half":
                os.write(handle, data[: len(data) // 2])
            os.kill(os.getpid(), signal.SIGKILL)
        real(handle, data, durable)

    return fill


if __name__ == "__main__":
    environ = os.environ
    kill, counter = environ.get("JAXSEG_KILL_AT", ""), environ.get("JAXSEG_COUNT_WRITES", "")
    files.fill_temporary = planted(files.fill_temporary, kill, counter)
    sys.argv = ["jaxseg", *sys.argv[1:]]
    from jaxseg.cli import run

    run()
