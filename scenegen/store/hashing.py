"""Content hashes of files (catalog cache keys, shard checksums)."""

from __future__ import annotations

import errno
import hashlib
import os
import stat
from pathlib import Path


class NotRegularFile(OSError):
    """A path that is a FIFO, socket, device or folder: never read (reading a FIFO blocks
    until some process writes to it)."""


def sha256_file(path: str | Path) -> str:
    """The sha256 of a regular file's bytes. The file is opened without blocking and checked
    to be a regular file before a byte is read: anything else raises NotRegularFile (an
    OSError) at once instead of blocking on a FIFO with no writer."""
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise NotRegularFile(errno.EINVAL, "not a regular file", str(path))
        os.set_blocking(fd, True)
        h = hashlib.sha256()
        with os.fdopen(fd, "rb", closefd=False) as f:
            for chunk in iter(lambda: f.read(1 << 20), b""):
                h.update(chunk)
        return h.hexdigest()
    finally:
        os.close(fd)
