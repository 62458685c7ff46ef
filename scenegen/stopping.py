"""Ending a run cleanly: SIGTERM and SIGINT become an exception, workers never outlive their
parent, and a run's temporary files live in one folder that goes with it.

A scheduler, systemd or a container stop sends SIGTERM first; a terminal sends SIGINT to the
whole process group. `stop_on_signals()` turns either into `Stopped` in the main thread, so
the run unwinds through its `finally` blocks: the pool stops its workers, the manifest is
written as it stands, the temporary folder is removed, and the CLI prints one line and exits
128 + the signal (143, 130). Workers ignore SIGINT (their parent decides), stop on SIGTERM
the same way, and ask the kernel to kill them when their parent dies (`die_with_parent`), so
even a SIGKILLed parent leaves no renderer running unsupervised.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import tempfile
from pathlib import Path

SIGNALS = (signal.SIGTERM, signal.SIGINT)


class Stopped(BaseException):
    """The run was stopped by a signal (a BaseException, like KeyboardInterrupt, so that no
    `except Exception` on the way swallows it). `detail` is filled in by whoever knows how far
    the run got ("1 of 2 shards complete")."""

    def __init__(self, signum: int, detail: str = ""):
        super().__init__(signum)
        self.signum = int(signum)
        self.name = signal.Signals(self.signum).name
        self.detail = detail

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    def __str__(self) -> str:
        return f"stopped by {self.name}" + (f": {self.detail}" if self.detail else "")


# "deferred": inside `deferred()`; "blender": Blender is loaded in this process, so Python
# may be running under its C code anywhere (add-on registration, render and property
# callbacks), which prints and swallows what is raised there: a signal is only noted then,
# and raised at the next `check()` (each scene, each render call).
_state = {"deferred": 0, "blender": False, "pending": None}


def _raise_stopped(signum, frame):
    for s in SIGNALS:  # the first signal stops the run; more while it unwinds change nothing
        signal.signal(s, signal.SIG_IGN)
    if _state["deferred"] or _state["blender"]:
        _state["pending"] = signum
        return
    raise Stopped(signum)


def blender_loading() -> None:
    """Called just before `import bpy`: from now on signals are raised at `check()` only."""
    _state["blender"] = True


def check() -> None:
    """Raise Stopped if a signal arrived while it could not be raised."""
    if _state["pending"] is not None and not _state["deferred"]:
        signum, _state["pending"] = _state["pending"], None
        raise Stopped(signum)


@contextlib.contextmanager
def deferred():
    """Around a call into code that catches every exception itself (Blender runs Cycles'
    Python render callback and prints, then swallows, whatever it raises): a signal that
    arrives during the call is raised as Stopped when the call returns."""
    _state["deferred"] += 1
    try:
        yield
    finally:
        _state["deferred"] -= 1
    check()


@contextlib.contextmanager
def stop_on_signals():
    """SIGTERM and SIGINT raise Stopped in the main thread while the body runs."""
    old = {s: signal.signal(s, _raise_stopped) for s in SIGNALS}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)


def worker_signals(parent_pid: int) -> None:
    """In a worker process: die with the parent, leave SIGINT to it, stop on SIGTERM."""
    die_with_parent(parent_pid)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _raise_stopped)


def die_with_parent(parent_pid: int) -> None:
    """Linux: SIGKILL this process when its parent exits (prctl PR_SET_PDEATHSIG); exit at
    once if the parent is already gone. Elsewhere nothing (the pool still stops its workers
    on a signal; only a SIGKILLed parent would leave them)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL), 0, 0, 0)  # 1 = PDEATHSIG
    except (OSError, AttributeError):
        return
    if os.getppid() != parent_pid:
        os._exit(1)


def reclaim_temp_dirs(base: Path) -> list[Path]:
    """Remove the run folders (scenegen-run-PID-*) of runs on this machine whose process is
    gone (SIGKILL, the OOM killer: nothing of theirs could clean up); returns them."""
    gone = []
    for d in base.glob("scenegen-run-*-*"):
        pid = d.name.split("-")[2]
        if not pid.isdigit() or int(pid) == os.getpid() or not d.is_dir():
            continue
        try:
            os.kill(int(pid), 0)
            continue  # still running (or a pid of another user: not ours to judge)
        except ProcessLookupError:
            pass
        except PermissionError:
            continue
        shutil.rmtree(d, ignore_errors=True)
        gone.append(d)
    return gone


@contextlib.contextmanager
def run_temp_dir():
    """A temporary folder for this run, its workers and Blender (TMPDIR points into it for
    the body, and spawned workers inherit it), removed when the run ends, stopped or not."""
    base = tempfile.gettempdir()
    reclaim_temp_dirs(Path(base))
    d = tempfile.mkdtemp(prefix=f"scenegen-run-{os.getpid()}-", dir=base)
    old = os.environ.get("TMPDIR")
    os.environ["TMPDIR"] = d
    tempfile.tempdir = None  # gettempdir() reads TMPDIR again
    try:
        yield Path(d)
    finally:
        if old is None:
            os.environ.pop("TMPDIR", None)
        else:
            os.environ["TMPDIR"] = old
        tempfile.tempdir = None
        shutil.rmtree(d, ignore_errors=True)


PAUSE_ENV = "SCENEGEN_PAUSE_AT"  # "NAME=SECONDS[,NAME=SECONDS]": tests of concurrent commands
PAUSE_DIR_ENV = "SCENEGEN_PAUSE_DIR"  # where a paused process says so: a file NAME.PID


def pause_point(name: str) -> None:
    """A named moment of a command where a test of concurrent commands may hold it
    (SCENEGEN_PAUSE_AT=planned=5 pauses 5 s at "planned"; SCENEGEN_PAUSE_DIR gets a file
    planned.PID when it gets there). Nothing happens without the variable; a signal during
    the pause stops the command as anywhere else."""
    spec = os.environ.get(PAUSE_ENV)
    if not spec:
        return
    import time

    for item in spec.split(","):
        key, _, seconds = item.partition("=")
        if key.strip() != name:
            continue
        where = os.environ.get(PAUSE_DIR_ENV)
        if where:
            Path(where, f"{name}.{os.getpid()}").touch()
        time.sleep(float(seconds or 0))
        check()
