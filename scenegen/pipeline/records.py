"""Per-shard status records and locks: what every worker writes, whatever ran it.

    OUT/status/shard-NNNNN.json   the shard's record (running, complete or failed), atomic
    OUT/status/shard-NNNNN.lock   held (flock) by the one process building the shard

A worker takes the shard's lock before it touches anything of the shard, and holds it to the
end. The lock is an `flock` on an open file: the kernel drops it the moment its holder exits,
however it exits (SIGKILL, the OOM killer, a node reboot on NFS once the server notices), so
a lock is never stale. A second worker given the same shard finds it held and leaves it alone.
`status` tells a running shard (lock held) from a partial one (record says running, lock
free: its worker died) by trying the lock without waiting. The filesystem OUT lives on must
support flock across nodes (local disks, NFS v3 with lockd and v4, Lustre mounted with
`flock`, GPFS, CephFS do).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import time
from pathlib import Path

from ..store import paths

# the completeness rule lives in store/complete.py; its names are used from here too
from ..store.complete import (  # noqa: F401
    STATES,
    TO_DO,
    Expected,
    Verdict,
    catalog_state,
    converting_why,
    is_locked,
    judge,
    read_record,
    shard_state,
    shard_state_why,
)
from ..store.manifest import atomic_write_text

# set by `submit` in every task: the config hash of the plan the job was submitted for
PLAN_CONFIG_ENV = "SCENEGEN_PLAN_CONFIG"


def write_record(out: str | Path, index: int, record: dict) -> None:
    p = paths.record_path(out, index)
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(p, json.dumps(record, indent=1, sort_keys=True))


def write_failed(out: str | Path, index: int, scenes, error: str, **fields) -> dict:
    """Shard `index` recorded failed with `error` (and `fields`) over what its record held,
    where its worker died or was stopped before it could say so; returns the record."""
    rec = {**(read_record(out, index) or {}), "index": index, "scenes": list(scenes),
           "status": "failed", "ended": now(), "error": error, **fields}
    write_record(out, index, rec)
    return rec


def fail_if_running(out: str | Path, index: int, error: str) -> None:
    """A shard whose record still says running while no process holds its lock (its worker
    was stopped or killed before it could say so) recorded failed with `error`."""
    rec = read_record(out, index)
    if rec is not None and rec.get("status") == "running" and not is_locked(out, index):
        write_record(out, index, {**rec, "status": "failed", "ended": now(), "error": error})


def who() -> dict:
    """Where this process runs: host, pid and the scheduler's job ids if any (each backend
    names its own variables, backends/)."""
    from .backends import job_ids

    return {"host": socket.gethostname(), "pid": os.getpid(), **job_ids()}


class ShardBusy(Exception):
    """Another process holds the shard's lock."""


@contextlib.contextmanager
def shard_lock(out: str | Path, index: int):
    """Hold the shard's lock for the body; raises ShardBusy at once if another process has it."""
    p = paths.lock_path(out, index)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(p, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = ""
            with contextlib.suppress(OSError):
                holder = os.pread(fd, 512, 0).decode(errors="replace").strip()
            raise ShardBusy(f"shard {index} is being built by another process ({holder or '?'})") \
                from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(who()).encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def shards_to_do(out: str | Path, plan: dict) -> list[int]:
    """The shards a build, a resume or `submit --retry-failed` runs: every one that is not
    complete and not running (missing, partial, failed, corrupt, stale)."""
    return [v.index for v in judge(out, plan) if v.state in TO_DO]


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")
