"""The one rule for what is complete, in one home: every command that trusts a shard of a
dataset asks `judge` (status, finalize, qa, export bop, a build's resume, run-shard,
`submit --retry-failed`), and the reader applies its two parts to the shards' footers.

A shard is complete only
- in the schema this scenegen writes (its record's schema_version, where it has one), so a
  resumed build never mixes schema versions;
- for the plan's config (its record's config hash) and the catalog as it is now (its
  record's catalog stamp: built_from.py), `built_from.stale_why`;
- while every catalog file its scenes use (models.parquet, models_info.json, views.parquet,
  the meshes, collision shapes and depth views of its models) hashes to what its writer
  recorded (store/assets.py `problems`);
- while the bytes of each of its files hash to the sha256 its record holds,
  `manifest.file_problem` (with the stat cache of manifest.py);
- for the scene range the plan gives it.
Otherwise it is stale, corrupt, running (its lock held), failed, partial or missing.

Light on purpose (json, fcntl, the store): `scenegen status` and the reader use it without
the build extra.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from . import built_from, paths
from .locks import flocked
from .manifest import read_json, shard_files_problem

STATES = ("complete", "running", "partial", "failed", "corrupt", "stale", "missing")
# "stale": complete, but built from another config or catalog than the plan's (built_from)
TO_DO = ("missing", "partial", "failed", "corrupt", "stale")

class Expected:
    """What a complete shard of a plan must have been built from: the plan's config hash and
    OUT's catalog as it is now (models.parquet, read once per change of the file), every
    catalog file as its writer recorded it (`damaged`: store/assets.py `problems`, found
    once; none checked for a dry run's catalog elsewhere, `catalog_dir`)."""

    def __init__(self, out: str | Path, plan: dict, catalog_dir: str | Path | None = None,
                 strict: bool = False):
        from . import assets

        self.config_hash = plan["config_hash"]
        self.catalog = catalog_state(Path(catalog_dir or out))
        self.damaged = [] if catalog_dir is not None else \
            assets.problems(out, _recorded(Path(out), plan), strict)

    def damaged_why(self, rec: dict) -> str | None:
        """Why a shard whose record is `rec` cannot be trusted for its catalog files: the
        first damaged one its scenes use (any of its models' files, or a file every model's
        data comes from), or None."""
        used = None
        stamp = rec.get("catalog")
        if self.catalog is not None and isinstance(stamp, dict) and \
                isinstance(stamp.get("used"), dict):
            try:
                used = {self.catalog.pool[int(p)] for p in stamp["used"]}
            except (ValueError, IndexError):
                used = None
        for p in self.damaged:
            if p.touches(used):
                return (f"{p.rel} (a catalog file its scenes use) {p.what}: re-run the build "
                        f"command, which writes it again from the catalog's source files")
        return None

    def stale_why(self, rec: dict) -> str | None:
        from .schema import SCHEMA_VERSION

        written = rec.get("schema_version")  # records before the field: their schema is the plan's
        if written is not None and str(written) != SCHEMA_VERSION:
            return (f"written in schema {written}, this scenegen writes schema {SCHEMA_VERSION} "
                    f"(a dataset never mixes them: re-running the build rewrites it)")
        return built_from.stale_why(rec, self.config_hash, self.catalog)


def _recorded(out: Path, plan: dict) -> dict | None:
    """The shared files' record: the plan's (or for a copy of the dataset alone, the
    manifest it was given); for a plan of an older scenegen, the manifest's, if any."""
    if "assets" in plan:
        return plan["assets"]
    from ..errors import DamagedFileError
    from .manifest import read_manifest

    try:
        return (read_manifest(out) or {}).get("assets")
    except DamagedFileError:  # the reader and status say so themselves
        return None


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
        from . import parquet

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


def is_locked(out: str | Path, index: int) -> bool:
    """Whether some process holds the shard's lock now (never call it while holding it)."""
    return flocked(paths.lock_path(out, index))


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
        problem = problem or (expected.damaged_why(rec) if stale is None else None)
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


@dataclass
class Verdict:
    """One planned shard as the completeness rule judges it now: its state (one of
    STATES), why (for any state but complete and running), and its status record."""

    index: int
    scenes: tuple[int, int]
    state: str
    why: str
    record: dict | None

    def line(self) -> str:
        """"shard 3 (scenes 150..199): stale: built from another catalog: ..." """
        return (f"shard {self.index} (scenes {self.scenes[0]}..{self.scenes[1] - 1}): "
                f"{self.state}" + (f": {self.why}" if self.why else ""))


def judge(out: str | Path, plan: dict | None = None, expected: Expected | None = None,
          indices: Iterable[int] | None = None) -> list[Verdict]:
    """The one rule for what is complete, applied to every planned shard of OUT (or those
    `indices`): complete only for the plan's config, OUT's catalog as it is now (the
    shard's catalog stamp), and while its bytes hash to what its record holds
    (`shard_state_why`). Every command that trusts a shard asks this: `status`, `finalize`,
    `qa`, `export bop`, a build's resume and `submit --retry-failed`; the reader applies the
    same two functions (built_from.stale_why, manifest.file_problem) to the footers."""
    out = Path(out)
    if plan is None:  # plan.json, or for a copy of the dataset alone its manifest
        from .manifest import read_manifest

        plan = read_plan(out, required=False) or read_manifest(out) or read_plan(out)
    expected = expected or Expected(out, plan)
    shards = plan["shards"] if indices is None else [plan["shards"][i] for i in indices]
    verdicts = []
    for s in shards:
        i, rng = s["index"], tuple(s["scenes"])
        rec = read_record(out, i)
        state, why = shard_state_why(out, i, rng, expected, rec)
        verdicts.append(Verdict(i, rng, state, why, rec))
    return verdicts


def read_plan(out: str | Path, required: bool = True) -> dict | None:
    """OUT/plan.json, checked for a plan's shape (DamagedFileError naming it and the fix), or
    None where there is none and not `required` (UsageError where it is)."""
    from ..errors import DamagedFileError, UsageError

    p = Path(out) / paths.PLAN
    if not p.exists():
        if not required:
            return None
        raise UsageError(f"{out}: no plan.json; run `scenegen plan --out {out} ...` first "
                         f"(or `scenegen build`, which plans and builds)")
    fix = ("re-run `scenegen plan` (or `scenegen build`) with the same options and --force to "
           "write it again, or delete it")
    doc = read_json(p, "the build plan", fix)
    shards = doc.get("shards")
    if not (isinstance(doc.get("config"), dict) and isinstance(doc.get("config_hash"), str)
            and isinstance(doc.get("scenes_planned"), int) and isinstance(shards, list)
            and all(isinstance(s, dict) and s.get("index") == k and isinstance(s.get("scenes"), list)
                    and len(s["scenes"]) == 2 for k, s in enumerate(shards))):
        raise DamagedFileError(f"{p}: the build plan is damaged (not a plan: config, "
                               f"config_hash, scenes_planned and shards 0..N-1); {fix}")
    return doc


LAYOUTS = ("sga1", "png")  # output.images


def other_layout(images: str) -> str:
    return LAYOUTS[1 - LAYOUTS.index(images)]


def journal_path(out: str | Path) -> Path:
    """OUT/status/convert.json: there from a `scenegen convert`'s first write to its last."""
    return Path(out) / paths.STATUS / paths.CONVERT_JOURNAL


def converting(out: str | Path) -> dict | None:
    """The journal of a conversion under way or stopped in OUT ({"images": the layout it
    converts to, "since", "plan": the plan before it}), or None."""
    try:
        doc = json.loads(journal_path(out).read_text())
    except (OSError, ValueError):
        return None
    return doc if isinstance(doc, dict) and doc.get("images") in LAYOUTS else None


def converting_why(out: str | Path) -> str | None:
    """One line saying a conversion of OUT is under way or stopped, and the command that
    finishes it, or None: its shards are then half in one image layout, half in the other."""
    doc = converting(out)
    if doc is None:
        return None
    other = other_layout(doc["images"])
    return (f"a conversion to output.images = {doc['images']} began at {doc.get('since', '?')} "
            f"and has not finished; `scenegen convert {out} --images {doc['images']}` finishes "
            f"it (or --images {other} goes back)")


def refuse_if_converting(out: str | Path, what: str) -> None:
    """BuildError (exit 2) naming the command that finishes a conversion of OUT under way or
    stopped (`converting_why`)."""
    from ..errors import BuildError

    why = converting_why(out)
    if why is not None:
        raise BuildError(f"{out}: {what} refused: {why}")
