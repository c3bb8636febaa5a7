"""Reading a file a user names (a URDF, a parameter file, a study file): a regular file of bounded size.

A name given by mistake must not hang or exhaust the process: /dev/zero (or any device) would be read
until the memory runs out, a FIFO would block until a writer came, a log would be read whole.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path


def read_regular_file(path, what: str, error: type, limit: int) -> bytes:
    """The bytes of the file ``path`` (``what``: "URDF file", "parameter file", ..., for the messages).

    What is not a regular file is refused before it is opened (a folder, a device, a FIFO, a socket),
    and so is a file over ``limit`` bytes (no more than ``limit + 1`` bytes are read, should it grow
    meanwhile). :raises error: one line naming the file.
    """
    path = Path(path)
    try:
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise error(f"{what} '{path}' is {_file_kind(mode)}, not a regular file")
        with open(path, "rb") as stream:
            data = stream.read(limit + 1)
    except OSError as exc:
        raise error(f"cannot read {what} '{path}': {exc.strerror or exc}") from exc
    if len(data) > limit:
        raise error(f"{what} '{path}' is over {limit / 2**20:g} MiB: larger than any {what} needs")
    return data


def _file_kind(mode: int) -> str:
    kinds = ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
             (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"))
    return next((kind for test, kind in kinds if test(mode)), "a special file")


__all__ = ["read_regular_file"]
