"""Running third-party code where a crash cannot reach the run: supervised worker processes.

`run_isolated(fn, jobs, ...)` runs `fn(job)` for every job in long-lived spawned worker
processes, `workers` at a time. The parent watches each worker: a worker that dies (a
segfault in OpenCASCADE or Cycles, the OOM killer), runs past its time limit, or exceeds its
memory limit costs only the job it was running, which comes back as a `Failure` with a one-line
reason ("crashed (signal 11, SIGSEGV)", "timed out after 60 s", "ran out of memory (limit
8192 MB)"); the worker is replaced and the other jobs go on. Used by catalog ingest (one job
per file) and by the build's local pool (one job per shard). Workers may be given lanes, one
environment each (a GPU node's build: one GPU per worker, SCENEGEN_GPUS): a worker that is
replaced is replaced on its lane.
"""

from __future__ import annotations

import errno
import logging
import multiprocessing as mp
import os
import signal
import time
import traceback
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

from .errors import one_line

log = logging.getLogger(__name__)

# a disk that is full or read-only fails every job alike: it stops the run (re-raised in the
# parent as OSError), it is not blamed on the job (an ingested file would be rejected)
DISK_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EROFS)


TIMED_OUT = "timed out"


@dataclass
class Failure:
    """A job that did not return: why, and how many times it was tried."""

    reason: str
    attempts: int = 1
    crashed: bool = False  # the worker died or was killed (not a Python exception)
    timed_out: bool = False  # it ran past the time limit (a state of the machine as much as
    # of the job: a caller never caches it as the job's result)


def _worker(conn, memory_mb: int | None, parent_pid: int, env: dict[str, str]) -> None:
    from .stopping import Stopped, worker_signals

    os.environ.update(env)  # its lane's (one GPU of a GPU node: SCENEGEN_GPUS)
    worker_signals(parent_pid)
    try:
        _serve(conn, memory_mb)
    except Stopped:  # SIGTERM: the job has recorded what it could; exit without a traceback
        return


_CONN = None  # in a worker: the pipe to its parent (report_progress writes to it)


def report_progress(message) -> None:
    """From inside a job: send `message` to the parent's `on_progress` (nothing elsewhere)."""
    if _CONN is not None:
        _CONN.send(("progress", message))


def _serve(conn, memory_mb: int | None) -> None:
    global _CONN
    _CONN = conn
    if memory_mb:
        import resource

        limit = int(memory_mb) * 1024 * 1024
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg is None:
            return
        fn, job = msg
        try:
            conn.send(("ok", fn(job)))
        except MemoryError:
            conn.send(("error", f"ran out of memory (limit {memory_mb} MB)"))
        except OSError as exc:
            if exc.errno not in DISK_ERRNOS:
                conn.send(("error", one_line(f"{type(exc).__name__}: {exc}")))
            else:  # not this job's fault: the whole run stops (the parent raises it)
                conn.send(("disk", (exc.errno, exc.strerror, str(exc.filename or ""))))
        except Exception as exc:  # noqa: BLE001 (any failure of a job is that job's: reported
            # to the parent with its type and line, which records it; the worker goes on)
            tb = traceback.format_exc(limit=4).strip().splitlines()
            where = tb[-3].strip() if len(tb) >= 3 else ""
            conn.send(("error", one_line(f"{type(exc).__name__}: {exc}")
                       + (f" ({where})" if where else "")))


def _death_reason(exitcode: int | None) -> str:
    if exitcode is None:
        return "the worker stopped answering"
    if exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = "unknown"
        return f"crashed (signal {-exitcode}, {name})"
    return f"the worker exited with status {exitcode}"


class _Slot:
    def __init__(self, ctx, memory_mb, lane: int = 0, env: dict[str, str] | None = None):
        self.conn, child = ctx.Pipe()
        self.lane = lane
        self.proc = ctx.Process(target=_worker, args=(child, memory_mb, os.getpid(), env or {}),
                                daemon=True)
        self.proc.start()
        child.close()
        self.job: int | None = None
        self.started = 0.0
        self.done = 0

    def stop(self, kill: bool = False) -> None:
        if self.proc.is_alive():
            if kill:
                self.proc.kill()
            else:
                try:
                    self.conn.send(None)
                except (BrokenPipeError, OSError):
                    pass
        self.proc.join(timeout=5)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(timeout=5)
        self.conn.close()


def run_isolated(fn: Callable[[Any], Any], jobs: list, workers: int = 1,
                 timeout_s: float | None = None, memory_mb: int | None = None,
                 retries: int = 0,
                 describe: Callable[[int], str] | None = None, max_tasks: int | None = None,
                 on_progress: Callable[[int, Any], None] | None = None,
                 worker_env: list[dict[str, str]] | None = None
                 ) -> Iterator[tuple[int, Any]]:
    """Yield (job index, fn(job) or Failure) as jobs finish, in completion order.

    `fn` must be importable by name (spawned processes); `timeout_s` and `memory_mb` limit
    each job; a job whose worker crashed or timed out is tried again up to `retries` times
    (a Python exception is not retried: it would raise again). `describe(i)` adds context to
    a crash reason (e.g. the last stage a shard logged); `max_tasks` replaces a worker after
    that many jobs (a renderer's memory stays flat); `on_progress(i, message)` receives what
    job i sends with `report_progress` while it runs. `worker_env`: one environment per
    worker (a lane, e.g. its GPU), which replaces `workers`: a worker replaced after a crash
    or `max_tasks` gets the lane it replaces."""
    pool = _Pool(fn, jobs, workers, memory_mb, worker_env)
    try:
        while pool.pending or pool.busy():
            pool.fill()
            busy = pool.busy()
            ready = wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=0.5)
            for slot in busy:
                i = slot.job
                status, value = pool.receive(slot, ready)
                if status == "progress":
                    if on_progress is not None:
                        on_progress(i, value)
                    continue
                if status in ("ok", "error"):
                    pool.finished(slot, max_tasks)
                    yield i, value if status == "ok" else Failure(value, pool.attempts[i])
                    continue
                reason = pool.lost(slot, status == "dead" or slot.proc.sentinel in ready,
                                   timeout_s)
                failed = None if reason is None else pool.retried(i, reason, describe, retries)
                if failed is not None:
                    yield i, failed
    finally:  # done, or stopped (a signal, an exception in the caller): no worker outlives it
        _stop_all(pool.slots)


class _Pool:
    """run_isolated's bookkeeping: the jobs still to send, the attempts, the worker slots."""

    def __init__(self, fn, jobs: list, workers: int, memory_mb: int | None,
                 worker_env: list[dict[str, str]] | None = None):
        self.ctx = mp.get_context("spawn")
        self.fn, self.jobs, self.memory_mb = fn, jobs, memory_mb
        self.pending = deque(range(len(jobs)))
        self.attempts = [0] * len(jobs)
        self.slots: list[_Slot] = []
        self.envs = worker_env or [{}] * max(1, workers)
        self.n = max(1, min(len(self.envs), len(jobs)))

    def retried(self, i: int, reason: str, describe, retries: int):
        """Job i's worker was lost for `reason`: the job sent again while it has retries
        left (None), else its Failure."""
        extra = describe(i) if describe is not None else ""
        reason = f"{reason}; {extra}" if extra else reason
        log.warning("job %d: %s (attempt %d)", i, reason, self.attempts[i])
        if self.attempts[i] <= retries:
            self.pending.append(i)
            return None
        return Failure(reason, self.attempts[i], crashed=True,
                       timed_out=reason.startswith(TIMED_OUT))

    def busy(self) -> list[_Slot]:
        return [s for s in self.slots if s.job is not None]

    def fill(self) -> None:
        """Send pending jobs to idle workers (starting workers as needed) up to n at once."""
        while len(self.busy()) < self.n and self.pending:
            slot = next((s for s in self.slots if s.job is None), None)
            if slot is None:  # a new worker on a lane no live worker holds
                held = {s.lane for s in self.slots}
                lane = next(k for k in range(len(self.envs)) if k not in held)
                slot = _Slot(self.ctx, self.memory_mb, lane, self.envs[lane])
                self.slots.append(slot)
            i = self.pending.popleft()
            self.attempts[i] += 1
            try:
                slot.conn.send((self.fn, self.jobs[i]))
            except (BrokenPipeError, OSError):  # died while idle: replace it
                self.slots.remove(slot)
                slot.stop(kill=True)
                self.pending.appendleft(i)
                self.attempts[i] -= 1
                continue
            slot.job, slot.started = i, time.monotonic()

    @staticmethod
    def receive(slot: _Slot, ready: list) -> tuple[str | None, Any]:
        """(status, value) of what the worker sent: "ok", "error", "progress", "dead" (it
        died while answering), or (None, None) when it sent nothing. A full or read-only
        disk in a worker is raised here (OSError): it stops the run."""
        if slot.conn not in ready:
            return None, None
        try:
            status, value = slot.conn.recv()
        except (EOFError, OSError):
            return "dead", None
        if status == "disk":
            raise OSError(*value)
        return status, value

    def finished(self, slot: _Slot, max_tasks: int | None) -> None:
        slot.job = None
        slot.done += 1
        if max_tasks is not None and slot.done >= max_tasks:
            self.slots.remove(slot)
            slot.stop()

    def lost(self, slot: _Slot, died: bool, timeout_s: float | None) -> str | None:
        """Why a busy worker is lost (it died, or ran past the time limit), after removing
        it; None while it is fine."""
        reason = None
        if died or not slot.proc.is_alive():
            slot.proc.join(timeout=5)
            reason = _death_reason(slot.proc.exitcode)
        elif timeout_s is not None and time.monotonic() - slot.started > timeout_s:
            reason = f"{TIMED_OUT} after {timeout_s:.0f} s"
        if reason is not None:
            self.slots.remove(slot)
            slot.stop(kill=True)
        return reason


def _stop_all(slots: list[_Slot], grace_s: float = 5.0) -> None:
    """Idle workers are asked to exit; busy ones get SIGTERM (a shard records that it was
    stopped) and `grace_s` to go, then SIGKILL."""
    busy = [s for s in slots if s.job is not None and s.proc.is_alive()]
    for slot in busy:
        slot.proc.terminate()
    deadline = time.monotonic() + grace_s
    for slot in busy:
        slot.proc.join(timeout=max(0.0, deadline - time.monotonic()))
    for slot in slots:
        slot.stop(kill=slot.job is not None)
