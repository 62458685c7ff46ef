"""Who writes a folder: one lock discipline for every command that changes a dataset, a
catalog or an export.

    FOLDER/.scenegen-writer.lock   exclusive: the one command writing FOLDER (build, plan,
                                   `models ingest --out`, finalize, submit, `export bop` into
                                   DEST), from before its first write to its end
    FOLDER/.scenegen-shards.lock   shared by every process building shards of FOLDER's plan
                                   (a build's workers, `run-shard` tasks on any node);
                                   exclusive, and only then, while a planner replaces the plan
                                   (--force, another config) or clears shards

A build holds the writer lock for its whole run, planning included, so another build (or
`--force`) cannot land between its plan and its workers' shard locks; its workers, and
cluster tasks of the same plan, share the shards lock and split the work by shard locks
(pipeline/records.py). A second writer is refused at once in one line naming the holder
(host, pid, command, since when), or waits with `--wait`. Readers (`status`, `qa`, the
reader) take no lock: every file is written under a temporary name and renamed into place,
so they never see half a file.

The locks are `flock`s on open files: the kernel drops one the moment its holder exits,
however it exits, so no lock is ever stale. They are re-entrant within a process (a build
that ingests its catalog takes the writer lock once). The lock files are never removed (a
process waiting on a removed file would lock a file nobody else sees); `--force` clears
shards, not locks. The filesystem must support flock across nodes where several nodes
write (the same assumption as the shard locks).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket
import sys
import time
from pathlib import Path

from ..errors import ScenegenError

WRITER = ".scenegen-writer.lock"
SHARDS = ".scenegen-shards.lock"
LOCK_FILES = (WRITER, SHARDS)

# (folder's real path, lock name) -> [fd, shared, depth] for the locks this process holds
_HELD: dict[tuple[str, str], list] = {}


class FolderBusy(ScenegenError):
    """Another process writes the folder (exit 2: this command could not start)."""


def _key(folder: Path, name: str) -> tuple[str, str]:
    return os.path.realpath(folder), name


def holder(folder: str | Path, name: str = WRITER) -> str:
    """Who holds (or last held) FOLDER's lock `name`: "scenegen build (host h, pid 12, since
    2026-12-19T21:00:00+0000)", or "" where the lock file says nothing."""
    try:
        doc = json.loads((Path(folder) / name).read_text() or "{}")
    except (OSError, ValueError):
        return ""
    if not isinstance(doc, dict) or not doc:
        return ""
    return (f"{doc.get('command', 'scenegen')} (host {doc.get('host', '?')}, pid "
            f"{doc.get('pid', '?')}, since {doc.get('since', '?')})")


def is_held(folder: str | Path, name: str = WRITER) -> bool:
    """Whether some other process holds FOLDER's lock `name` now (never true for this one's)."""
    folder = Path(folder)
    if _key(folder, name) in _HELD:
        return False
    try:
        return flocked(folder / name)
    except OSError:
        return False


def flocked(path: Path) -> bool:
    """Whether some process holds an flock on the file at `path` now, tried without waiting
    (False when there is no such file). A lock this process holds counts too: ask only
    about other processes' locks."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def _take(fd: int, folder: Path, name: str, command: str, shared: bool, wait: bool, busy,
          guards) -> None:
    """flock `fd` (hold's arguments): at once, or after one line on stderr with `wait`;
    FolderBusy naming the holder otherwise."""
    mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
    try:
        fcntl.flock(fd, mode | fcntl.LOCK_NB)
        return
    except BlockingIOError:
        if busy is not None and not wait:
            raise FolderBusy(busy(folder)) from None
    reason = (f"{guards or folder}: {command} refused: "
              f"{holder(folder, name) or 'another process'} is writing "
              f"{'it' if guards else 'this folder'} now")
    if not wait:
        raise FolderBusy(f"{reason}; wait for it to finish (--wait) or use another "
                         f"folder")
    print(f"{reason}; waiting for it (--wait)", file=sys.stderr, flush=True)
    fcntl.flock(fd, mode)


@contextlib.contextmanager
def hold(folder: str | Path, command: str, name: str = WRITER, shared: bool = False,
         wait: bool = False, busy=None, guards: str | Path | None = None):
    """Hold FOLDER's lock `name` (exclusive, or `shared`) for the body; FOLDER is created.
    `guards`: what the lock guards when that is not FOLDER itself (an export's DEST, whose
    lock lies beside it): the refusal names it.

    Refused at once with FolderBusy naming the holder when another process has it, unless
    `wait` (then one line on stderr says what it waits for). `busy(folder)`: the one-line
    reason to give instead (the shards lock's holders are many, named by their shard
    locks). Re-entrant: a process holding it exclusively may take it again in either mode."""
    folder = Path(folder)
    key = _key(folder, name)
    held = _HELD.get(key)
    if held is not None and (shared or not held[1]):
        held[2] += 1
        try:
            yield
        finally:
            held[2] -= 1
        return
    if held is not None:
        raise RuntimeError(f"{folder / name}: held shared by this process, asked exclusive")
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / name, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        _take(fd, folder, name, command, shared, wait, busy, guards)
        if not shared:
            doc = {"command": command, "host": socket.gethostname(), "pid": os.getpid(),
                   "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(doc).encode(), 0)
        _HELD[key] = [fd, shared, 1]
        try:
            yield
        finally:
            del _HELD[key]
    finally:
        os.close(fd)  # releases the lock


def holds(folder: str | Path, name: str = WRITER) -> bool:
    """Whether this process holds FOLDER's lock `name`."""
    return _key(Path(folder), name) in _HELD
