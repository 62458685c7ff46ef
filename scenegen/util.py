"""Small helpers shared by the stages."""

from __future__ import annotations

import contextlib
import os


@contextlib.contextmanager
def quiet_stdout():
    """Silence the C-level stdout (OpenCASCADE, PyBullet and Blender print there), so that
    progress bars and summaries stay readable. Python-level prints are unaffected on stderr."""
    try:
        fd = os.dup(1)
    except OSError:
        yield
        return
    try:
        with open(os.devnull, "wb") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        _flush_c_stdout()  # C stdio buffers would otherwise print after the restore
        os.dup2(fd, 1)
        os.close(fd)


def _flush_c_stdout() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass
