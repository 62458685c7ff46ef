"""Logging set-up and silencing of C libraries that print to stdout.

Every module logs through `logging.getLogger(__name__)`. The CLI calls `configure` once
(`--log-level`); each shard runs inside `log_to_file` so that what it logged is kept under
OUT/logs/ after a cluster run. tqdm stays for progress bars.
"""

from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path

FORMAT = "%(asctime)s %(levelname)s %(name)s: %(message)s"


def configure(level: str = "WARNING") -> None:
    """Log to stderr at `level` (DEBUG, INFO, WARNING, ERROR)."""
    lvl = getattr(logging, level.upper())
    logging.basicConfig(level=lvl, format=FORMAT, force=True)
    for h in logging.getLogger().handlers:  # a shard log may lower the root level; stderr keeps it
        h.setLevel(lvl)


@contextlib.contextmanager
def log_to_file(path: str | Path, level: str = "INFO"):
    """While the body runs, this process's log records (at `level` and above) also go to
    `path` (appended); the root level is restored after."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    root = logging.getLogger()
    handler = logging.FileHandler(path)
    handler.setFormatter(logging.Formatter(FORMAT))
    handler.setLevel(getattr(logging, level.upper()))
    old_level = root.level
    root.addHandler(handler)
    if root.level > handler.level or root.level == logging.NOTSET:
        root.setLevel(handler.level)
    try:
        yield path
    finally:
        root.removeHandler(handler)
        root.setLevel(old_level)
        handler.close()


@contextlib.contextmanager
def quiet_c_output(stderr: bool = False):
    """Silence the C-level stdout (and stderr if asked) while the body runs.

    OpenCASCADE, PyBullet and Blender print banners and warnings straight to the file
    descriptors, past Python's sys.stdout, which would scramble progress bars and summaries.
    """
    fds = [1, 2] if stderr else [1]
    saved = []
    try:
        for fd in fds:
            saved.append((fd, os.dup(fd)))
    except OSError:
        for _, dup in saved:
            os.close(dup)
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            for fd, _ in saved:
                os.dup2(null.fileno(), fd)
            yield
    finally:
        _flush_c_stdio()  # C stdio buffers would otherwise print after the restore
        for fd, dup in saved:
            os.dup2(dup, fd)
            os.close(dup)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
