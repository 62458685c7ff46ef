"""Every file a dataset's data depends on, under the digest its writer recorded, and the one
way each is checked.

What is recorded, and by whom:

    plan.json "assets" (copied into     models.parquet, models_info.json, views.parquet and
    manifest.json)                      each depth_views/<model_id>.parquet: {"bytes",
                                        "sha256"}, recorded (`record`) by the command that
                                        wrote them: `plan` / `build` once the catalog and
                                        depth views are written, `convert`, and `models
                                        ingest` into a dataset. Every other manifest write
                                        copies the plan's record; none hashes the disk anew
    models.parquet rows                 mesh_sha256 and collision_sha256 of models/<id>.ply
                                        and collision/<id>.obj, recorded by the ingest as
                                        it writes them (its cache records hold them too);
                                        models.parquet's own digest covers them

What checks them, all through `file_problem` (manifest.py) and the stat cache below:
`problems` (the completeness rule, store/complete.py: status, finalize, qa, every export,
a build's resume, run-shard), `read` (bytes checked as they are read: the exports, QA's
meshes), the reader (dataset/reader.py `read_checked`, through `verify`) and `matches` (the
writers: an ingest cache record whose mesh is not the one it wrote is ingested again, a
depth views file that is not the recorded one is written again).

The stat cache (OUT/status/assets.hashed: size, mtime, ctime, inode and device of each file
when its bytes last hashed to the sha256 beside them) spares hashing a file whose stat is
unchanged; any write changes a file's ctime, which no user call can set back. `strict`
hashes every byte whatever the stat says (finalize). The same rule spares an unchanged
re-plan of a catalog from hashing its source files again (OUT/status/sources.hashed, by
path: catalog/ingest.py's plan); a chunk that ingests a file still hashes its bytes against
the plan's sha256 before and after it reads them.

Light on purpose (json, hashlib, pyarrow through store/parquet only where models.parquet is
read): `scenegen status` and the reader use it without the build extra.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from ..errors import DamagedFileError
from . import paths
from .manifest import _stat_key, atomic_write_text, file_problem

MODELS_INFO = "models_info.json"
SHARED = (paths.MODELS, MODELS_INFO, paths.VIEWS)  # and every depth_views/<model_id>.parquet
CACHE = "assets.hashed"  # in OUT/status/
SOURCES_CACHE = "sources.hashed"  # in OUT/status/: the catalog's source files (by path)
FIX = "re-run the build command, which writes it again from the catalog's source files"


def shared_files(out: str | Path) -> list[str]:
    """The shared files OUT holds, relative to it: SHARED and each model's depth views."""
    out = Path(out)
    names = [n for n in SHARED if (out / n).is_file()]
    return names + sorted(f"{paths.DEPTH_VIEWS}/{p.name}"
                          for p in (out / paths.DEPTH_VIEWS).glob("*.parquet"))


class StatCache:
    """OUT/status/assets.hashed (or `name`), read once and written back once (`save`) where
    it changed; a read-only dataset hashes again next time."""

    def __init__(self, out: str | Path, name: str = CACHE):
        self.path = Path(out) / paths.STATUS / name
        try:
            doc = json.loads(self.path.read_text())
        except (OSError, ValueError):
            doc = {}
        self.keys: dict = doc if isinstance(doc, dict) else {}
        self.changed = False

    def problem(self, out: Path, rel: str, want: dict, strict: bool = False) -> str | None:
        """What is wrong with OUT/rel against `want` ({"bytes", "sha256"}), or None."""
        bad, key = file_problem(out / rel, want, None if strict else self.keys.get(rel))
        if key is not None and self.keys.get(rel) != key:
            self.keys[rel] = key
            self.changed = True
        return bad

    def digest(self, out: Path, rel: str) -> dict | None:
        """{"bytes", "sha256"} of OUT/rel now (hashed unless its stat is the cached one), or
        None where it is missing or no regular file."""
        try:
            size, sha = self._hashed(rel, out / rel)
        except OSError:
            return None
        return {"bytes": size, "sha256": sha}

    def sha256(self, path: Path) -> str:
        """The sha256 of the file at `path` (a catalog's source file: keyed by its path),
        hashed unless its stat is the one it had when last hashed; OSError (NotRegularFile
        for a FIFO, a folder) as sha256_file raises it."""
        import os

        key = os.path.abspath(path)
        return self._hashed(key, key)[1]

    def _hashed(self, key: str, path) -> tuple[int, str]:
        """(size, sha256) of the file at `path`, cached under `key`: its stat taken before
        its bytes (a write while they are hashed changes ctime), the bytes hashed unless
        the stat is the one they last hashed under; OSError as sha256_file raises it."""
        import os

        from .hashing import sha256_file

        st = os.stat(path)
        hit = self.keys.get(key)
        if isinstance(hit, list) and len(hit) == 6 and hit[:5] == _stat_key(st, None)[:5]:
            return st.st_size, hit[5]
        sha = sha256_file(path)
        self.keys[key] = _stat_key(st, sha)
        self.changed = True
        return st.st_size, sha

    def retain(self, keys) -> None:
        """Forget every entry but `keys` (the files a plan still has)."""
        keys = set(keys)
        if set(self.keys) - keys:
            self.keys = {k: v for k, v in self.keys.items() if k in keys}
            self.changed = True

    def save(self) -> None:
        if not self.changed:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.path, json.dumps(self.keys, sort_keys=True))
        except OSError:  # a read-only dataset: hashed again next time
            pass
        self.changed = False


def record(out: str | Path, only=None) -> dict[str, dict]:
    """{relative path: {"bytes", "sha256"}} of the shared files as they are now (`only`:
    those of them): what the command that has just written them records (plan.json
    "assets")."""
    out = Path(out)
    cache = StatCache(out)
    names = [rel for rel in shared_files(out) if only is None or rel in only]
    digests = {rel: d for rel in names if (d := cache.digest(out, rel)) is not None}
    cache.save()
    return digests


def mesh_digests(out: str | Path, mesh_rel: str, collision_rel: str) -> tuple[str, str]:
    """(mesh sha256, collision sha256) of a model's files as the ingest has just written
    them (hashed here: ingest workers run side by side, so none writes the stat cache)."""
    from .hashing import sha256_file

    return sha256_file(Path(out) / mesh_rel), sha256_file(Path(out) / collision_rel)


def matches(out: str | Path, rel: str, sha256: str, cache: StatCache | None = None) -> bool:
    """Whether OUT/rel is there with the bytes that hash to `sha256` (stat-cached)."""
    out = Path(out)
    own = cache is None
    cache = cache or StatCache(out)
    try:
        size = (out / rel).stat().st_size
    except OSError:
        return False
    ok = cache.problem(out, rel, {"bytes": size, "sha256": sha256}) is None
    if own:
        cache.save()
    return ok


@dataclass(frozen=True)
class Problem:
    """A file a dataset depends on that is not what its writer recorded: its path relative
    to OUT, what is wrong, and the usable models whose data it is (None: every model's)."""

    rel: str
    what: str
    models: frozenset | None

    def line(self) -> str:
        return f"{self.rel} {self.what}"

    def touches(self, model_ids) -> bool:
        return self.models is None or model_ids is None or bool(self.models & set(model_ids))


def problems(out: str | Path, recorded: dict | None, strict: bool = False) -> list[Problem]:
    """Every shared file of OUT whose bytes are not those `recorded` (plan.json's "assets")
    holds, and every usable model's mesh and collision shape whose bytes are not those its
    models.parquet row records. `recorded` None (a plan of an older scenegen): the meshes
    alone. `strict`: every byte hashed."""
    out = Path(out)
    cache = StatCache(out)
    found = []
    for rel, want in sorted((recorded or {}).items()):
        bad = cache.problem(out, rel, want, strict) if isinstance(want, dict) else \
            f"{rel} has a damaged record in the plan"
        if bad is not None:
            model = rel.removeprefix(f"{paths.DEPTH_VIEWS}/").removesuffix(".parquet")
            owners = frozenset([model]) if rel.startswith(f"{paths.DEPTH_VIEWS}/") else None
            found.append(Problem(rel, bad.split(" ", 1)[1], owners))
    if not any(p.rel == paths.MODELS for p in found):
        found += _mesh_problems(out, cache, strict)
    cache.save()
    return found


def _mesh_problems(out: Path, cache: StatCache, strict: bool) -> list[Problem]:
    from . import parquet

    try:
        rows = parquet.read(out / paths.MODELS)
    except (OSError, DamagedFileError):  # none yet, or damaged: its own record says so
        return []
    found = []
    for r in rows:
        if r.get("status") != "ok":
            continue
        for rel_key, sha_key in (("mesh_path", "mesh_sha256"),
                                 ("collision_path", "collision_sha256")):
            rel, sha = r.get(rel_key), r.get(sha_key)
            if not rel or not sha:  # a catalog of an older scenegen records none
                continue
            try:
                size = (out / rel).stat().st_size
            except OSError:
                found.append(Problem(rel, "is missing (deleted after it was written)",
                                     frozenset([r["model_id"]])))
                continue
            bad = cache.problem(out, rel, {"bytes": size, "sha256": sha}, strict)
            if bad is not None:
                found.append(Problem(rel, "checksum differs from its record in models.parquet "
                                          "(changed after it was written)",
                                     frozenset([r["model_id"]])))
    return found


def refusal(out: str | Path, problem: Problem, what: str = "", more: int = 0) -> DamagedFileError:
    """The one line a command refuses a damaged catalog file with (`what`: what was not
    done; `more`: how many other files are damaged too)."""
    also = f" (and {more} more file(s))" if more else ""
    tail = f"; {what}" if what else ""
    return DamagedFileError(f"{Path(out) / problem.rel}: {problem.what}{also}{tail}; {FIX}")


def check(out: str | Path, recorded: dict | None, what: str = "", strict: bool = False) -> None:
    """DamagedFileError naming the first file of `problems` (and how many more), or nothing."""
    found = problems(out, recorded, strict)
    if found:
        raise refusal(out, found[0], what, len(found) - 1)


def read(out: str | Path, rel: str, sha256: str | None) -> bytes:
    """OUT/rel's bytes, once they hash to `sha256` (DamagedFileError naming it and the fix
    otherwise; `sha256` None, a file an older scenegen recorded nothing for: as they are)."""
    import hashlib

    path = Path(out) / rel
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DamagedFileError(f"{path}: missing (deleted after it was written); {FIX}") from None
    if sha256 is not None and hashlib.sha256(data).hexdigest() != sha256:
        raise DamagedFileError(f"{path}: its bytes are not those recorded when it was written "
                               f"(changed after the build); {FIX}")
    return data


def verify(out: str | Path, rel: str, recorded: dict | None) -> None:
    """DamagedFileError naming OUT/rel when its bytes are not those `recorded` (the plan's
    or manifest's "assets") holds for it; nothing to compare where it holds none."""
    want = (recorded or {}).get(rel)
    if want is None:
        return
    cache = StatCache(out)
    bad = cache.problem(Path(out), rel, want)
    cache.save()
    if bad is not None:
        raise refusal(out, Problem(rel, bad.split(" ", 1)[1], None))
