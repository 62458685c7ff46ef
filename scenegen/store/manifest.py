"""OUT/manifest.json, the build record: read, written atomically; and shard integrity.

A shard is complete when its record says so, covers the planned scene range, and the bytes of
both of its files hash to the sha256 recorded when they were written. Hashing every file on
every `status` would cost minutes on a large dataset, so each successful hash leaves the
files' stat (size, mtime, ctime, inode, device) in OUT/status/shard-NNNNN.hashed; a file
whose stat is unchanged since is trusted without hashing it again. Any write to a file
changes its ctime (which no user call can set back), so an edited, truncated or replaced
file is hashed again and found out; what the stat cannot see (a disk returning other bytes
than were written) the page checksums of every Parquet page catch when the reader reads it,
and `finalize` and `dataset.open(verify=True)` hash every byte whatever the stat says.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from ..errors import DamagedFileError
from . import paths
from .hashing import sha256_file


def read_json(path: Path, what: str, fix: str) -> dict:
    """A JSON file scenegen wrote, or DamagedFileError naming it, what it is and the fix."""
    try:
        doc = json.loads(path.read_text())
    except (UnicodeDecodeError, ValueError) as exc:
        raise DamagedFileError(f"{path}: {what} is damaged ({type(exc).__name__}: "
                               f"{str(exc)[:80]}); {fix}") from None
    if not isinstance(doc, dict):
        raise DamagedFileError(f"{path}: {what} is damaged (not a JSON object); {fix}")
    return doc


def read_manifest(out: str | Path) -> dict | None:
    p = Path(out) / paths.MANIFEST
    if not p.exists():
        return None
    fix = (f"re-running the build command (or `scenegen finalize {out}` on a cluster build) "
           f"writes it again from the shards' records")
    doc = read_json(p, "the dataset manifest", fix)
    shards = doc.get("shards")
    if not (isinstance(shards, list) and all(isinstance(e, dict) and isinstance(e.get("index"), int)
                                             for e in shards)):
        raise DamagedFileError(f"{p}: the dataset manifest is damaged (no list of shards); {fix}")
    return doc


def write_manifest(out: str | Path, manifest: dict) -> None:
    atomic_write_text(Path(out) / paths.MANIFEST, json.dumps(manifest, indent=1, sort_keys=True))


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write to a temporary name beside `path`, then rename it into place; nothing is left
    behind when the write fails, and the error names `path` (a full disk reports no file)."""
    tmp = paths.temp_beside(path, os.getpid())
    try:
        tmp.write_bytes(data)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _stat_key(st: os.stat_result, sha: str | None) -> list:
    return [st.st_size, st.st_mtime_ns, st.st_ctime_ns, st.st_ino, st.st_dev, sha]


def _read_hashed(out: Path, index: int) -> dict:
    try:
        doc = json.loads(paths.hashed_path(out, index).read_text())
        return doc if isinstance(doc, dict) else {}
    except (OSError, ValueError):
        return {}


def _write_hashed(out: Path, index: int, doc: dict) -> None:
    try:
        atomic_write_text(paths.hashed_path(out, index), json.dumps(doc, sort_keys=True))
    except OSError:  # a read-only dataset: the next check hashes again
        pass


def remember_hashes(out: str | Path, index: int, files: dict) -> None:
    """Called by the writer once the shard's files are in place with the sha256 it computed."""
    out = Path(out)
    doc = {}
    for kind in files:
        try:
            doc[kind] = _stat_key(paths.shard_path(out, kind, index).stat(),
                                  files.get(kind, {}).get("sha256"))
        except OSError:
            pass
    _write_hashed(out, index, doc)


def file_problem(path: Path, want: dict, cached: list | None = None
                 ) -> tuple[str | None, list | None]:
    """(what is wrong with one shard file against its record's {"bytes", "sha256"}, or None;
    the stat key to remember when it is right). A file whose stat key equals `cached` is
    trusted without hashing; without `cached` every byte is hashed."""
    rel = f"{path.parent.name}/{path.name}"
    try:
        st = path.stat()
    except OSError:
        return f"{rel} is missing (deleted after it was built)", None
    if st.st_size != want.get("bytes"):
        return (f"{rel} has {st.st_size} bytes, its record {want.get('bytes')} (truncated or "
                f"replaced after it was built)"), None
    key = _stat_key(st, want.get("sha256"))
    if cached != key and sha256_file(path) != want.get("sha256"):
        return f"{rel} checksum differs from its record (damaged after it was built)", None
    return None, key


def shard_files_problem(out: str | Path, entry: dict) -> str | None:
    """None when every file of the shard (crops, scenes, and frames where its record lists
    them) hashes to its recorded sha256, else what is wrong with the first that does not
    ("crops/shard-00001.parquet checksum differs from its record"); files unchanged since
    their last successful hash are trusted (the stat cache)."""
    out = Path(out)
    index = entry["index"]
    files = entry.get("files", {})
    cache = _read_hashed(out, index)
    fresh = dict(cache)
    problem = None
    for kind in paths.shard_kinds(files):
        bad, key = file_problem(paths.shard_path(out, kind, index), files.get(kind, {}),
                                cache.get(kind))
        problem = problem or bad
        if key is not None:
            fresh[kind] = key
    if fresh != cache and problem is None:
        _write_hashed(out, index, fresh)
    return problem
