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

from ..store import built_from, paths
from ..store.manifest import atomic_write_text, shard_files_problem

STATES = ("complete", "running", "partial", "failed", "corrupt", "stale", "missing")
# "stale": complete, but built from another config or catalog than the plan's (built_from)
TO_DO = ("missing", "partial", "failed", "corrupt", "stale")


class Expected:
    """What a complete shard of a plan must have been built from: the plan's config hash and
    OUT's catalog as it is now (models.parquet, read once per change of the file)."""

    def __init__(self, out: str | Path, plan: dict, catalog_dir: str | Path | None = None):
        self.config_hash = plan["config_hash"]
        self.catalog = catalog_state(Path(catalog_dir or out))

    def stale_why(self, rec: dict) -> str | None:
        return built_from.stale_why(rec, self.config_hash, self.catalog)


_CATALOGS: dict[str, tuple[tuple, built_from.CatalogState | None]] = {}


def catalog_state(out: Path) -> built_from.CatalogState | None:
    """OUT's catalog (None before one is ingested), cached while models.parquet's stat holds."""
    p = out / paths.MODELS
    try:
        st = p.stat()
    except OSError:
        return None
    key = (st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino)
    hit = _CATALOGS.get(str(p))
    if hit is None or hit[0] != key:
        from ..store import parquet

        hit = (key, built_from.CatalogState(parquet.read(p)))
        _CATALOGS[str(p)] = hit
    return hit[1]


def read_record(out: str | Path, index: int) -> dict | None:
    damaged = {"index": index, "status": "partial", "error": "unreadable status record"}
    try:
        rec = json.loads(paths.record_path(out, index).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError):  # a record is written atomically; unreadable means damaged
        return damaged
    if not isinstance(rec, dict) or not isinstance(rec.get("status", ""), str) \
            or not isinstance(rec.get("scenes", []), list) \
            or not isinstance(rec.get("files", {}), dict):
        return {**damaged, "error": "damaged status record (not a record's shape)"}
    return rec


def write_record(out: str | Path, index: int, record: dict) -> None:
    p = paths.record_path(out, index)
    p.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(p, json.dumps(record, indent=1, sort_keys=True))


def who() -> dict:
    """Where this process runs: host, pid and the scheduler's job ids if any."""
    env = os.environ
    d = {"host": socket.gethostname(), "pid": os.getpid()}
    for key, name in (("SLURM_JOB_ID", "slurm_job_id"), ("SLURM_ARRAY_JOB_ID", "slurm_array_job_id"),
                      ("SLURM_ARRAY_TASK_ID", "slurm_array_task_id"),
                      ("JOB_COMPLETION_INDEX", "k8s_completion_index"), ("HOSTNAME", "pod")):
        if key in env and (name != "pod" or "KUBERNETES_SERVICE_HOST" in env):
            d[name] = env[key]
    return d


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


def is_locked(out: str | Path, index: int) -> bool:
    """Whether some process holds the shard's lock now (never call it while holding it)."""
    p = paths.lock_path(out, index)
    try:
        fd = os.open(p, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def shard_state(out: str | Path, index: int, scene_range: tuple[int, int],
                expected: Expected, record: dict | None = None) -> str:
    """One of STATES, from the record, the lock and the files."""
    return shard_state_why(out, index, scene_range, expected, record)[0]


def shard_state_why(out: str | Path, index: int, scene_range: tuple[int, int],
                    expected: Expected, record: dict | None = None,
                    locked: bool | None = None) -> tuple[str, str]:
    """(state, why): "complete" when the record says so for the planned scenes, it was
    built from what the plan makes now (`expected`: config hash, catalog entries) and the
    files' bytes match its checksums; "stale" when it was built from another config or
    catalog, "corrupt" when its bytes differ (why says which file and how); "running" while
    a process holds the lock; "failed" (why: the recorded error), "partial" (a running
    record whose worker stopped) or "missing". `locked`: whether the lock is held, when the
    caller knows (a caller holding the lock itself would see it held)."""
    rec = read_record(out, index) if record is None else record
    problem = stale = None
    if (rec is not None and rec.get("status") == "complete"
            and list(rec.get("scenes", [])) == list(scene_range)):
        stale = expected.stale_why(rec)
        problem = shard_files_problem(out, rec) if stale is None else None
        if problem is None and stale is None:
            return "complete", ""
    if is_locked(out, index) if locked is None else locked:
        return "running", ""
    if rec is None:
        return "missing", ""
    if stale is not None:
        return "stale", stale
    if problem is not None:
        return "corrupt", problem
    if rec.get("status") == "failed":
        return "failed", rec.get("error") or "failed"
    if rec.get("status") == "complete":  # built for another scene range (a re-plan)
        return "partial", f"built for scenes {rec.get('scenes')}, planned {list(scene_range)}"
    return "partial", rec.get("error") or (f"its worker stopped (killed or lost) during attempt "
                                           f"{rec.get('attempt', 1)}")


def shards_to_do(out: str | Path, plan: dict) -> list[int]:
    """The shards a build, a resume or `submit --retry-failed` runs: every one that is not
    complete and not running (missing, partial, failed, corrupt, stale)."""
    expected = Expected(out, plan)
    return [s["index"] for s in plan["shards"]
            if shard_state(out, s["index"], tuple(s["scenes"]), expected) in TO_DO]


def now() -> str:
    return time.strftime("%Y-%m-%dT%H:%M:%S%z")
