"""Planning a build: versions, shard ranges, and the assets every shard shares.

`prepare` ingests the catalog into OUT and writes views.parquet and the depth views; after it,
each shard is a pure function of (config, OUT's catalog, shard index).
"""

from __future__ import annotations

import json
import logging
import math
import sys
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

from .. import __version__
from ..config import HASH_VERSION, Config
from ..errors import BuildError, DamagedFileError, ScenegenError
from ..store import schema
from ..store.complete import read_plan  # noqa: F401  (its home is the store)

if TYPE_CHECKING:
    from ..catalog import IngestResult

log = logging.getLogger(__name__)


def versions() -> dict[str, str]:
    out = {"scenegen": __version__, "python": sys.version.split()[0]}
    for pkg in ("bpy", "pybullet", "trimesh", "numpy", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "missing"
    return out


def plan_shards(n_scenes: int, shard_size: int) -> list[tuple[int, int]]:
    """Scene ranges [start, stop) of each shard."""
    n = math.ceil(n_scenes / shard_size) if n_scenes > 0 else 0
    return [(i * shard_size, min((i + 1) * shard_size, n_scenes)) for i in range(n)]


def prepare(cfg: Config, out: Path, models_dir: Path | None, labels_path: Path | None,
            progress: bool = True, workers: int | None = None,
            cache_from: Path | None = None, catalog_only: bool = False,
            recorded: dict | None = None) -> IngestResult:
    """Catalog, views.parquet and depth views: everything shards share. `catalog_only`:
    the catalog alone (a dry run's); `cache_from`: another catalog folder whose ingest cache
    is read, never written; `recorded`: the previous plan's record of the shared files (a
    depth views file that is not the one it records is written again, as the ingest writes
    again a mesh that is not the one it wrote: store/assets.py)."""
    from .. import catalog  # trimesh and OpenCASCADE: the build extra, imported when used
    from ..crops.depth_views import write_depth_views
    from ..posemath import views
    from ..store import parquet, paths

    if models_dir is None:
        models_dir, labels_path = catalog.DEMO_DIR, labels_path or catalog.DEMO_LABELS
    result = catalog.ingest(models_dir, out, cfg.catalog, labels=labels_path,
                            progress=progress, workers=workers, cache_from=cache_from)
    if not result.ok:
        raise BuildError(f"{models_dir}: no usable model among {len(result.records)} files\n"
                         f"{result.summary()}")
    if catalog_only:
        return result
    cols = views.views_table()
    rows = [dict(zip(cols, vals)) for vals in zip(*cols.values())]
    parquet.write(out / paths.VIEWS, rows)
    failed = write_depth_views(out, result.ok, cfg.labels.depth_view_size, progress=progress,
                               workers=workers, timeout_s=cfg.catalog.reader_timeout_s,
                               images=cfg.output.images, recorded=recorded)
    if failed:  # those models alone leave the catalog, each with its reason
        for model_id, why in sorted(failed.items()):
            log.warning("%s: rejected, %s", model_id, why)
        result = catalog.reject_models(result, failed)
        if not result.ok:
            raise BuildError(f"{models_dir}: no usable model left: {result.summary()}")
    return result


def make_plan(cfg: Config, out: Path, models_dir: Path | None = None,
              labels_path: Path | None = None, force: bool = False, progress: bool = True,
              workers: int | None = None, dry_run_catalog: Path | None = None,
              command: str = "scenegen plan", wait: bool = False,
              accept_environment: bool = False) -> dict:
    """`scenegen plan`: refuse a folder planned with another config (unless `force`), ingest
    the catalog once into OUT, and write OUT/plan.json and the initial OUT/manifest.json.

    Re-planning a folder with the same config keeps every shard done so far; only the scene
    count may change (shard ranges are fixed by the shard size, which is hashed). A folder
    planned with a config that makes the same data under another hash (an older hash, or
    the same values written another way) keeps its shards: their records take the new hash.
    `--force` with another config refuses while any process holds a shard of OUT, then
    removes every shard file, record and log before planning.

    `dry_run_catalog`: a dry run. The catalog is ingested into that (temporary) folder, OUT's
    ingest cache read but nothing in OUT written or removed; the plan is returned, not
    written.

    OUT's writer lock (store/locks.py) is held throughout, and while the plan is replaced
    the shards lock too: a second writer, or --force while shard tasks run, is refused in one
    line naming the holder (`wait`: waits for the writer instead).

    The plan records the environment its shards are built in (environment.py): a re-plan
    in another environment of a folder with complete shards is refused (their data would
    differ) unless `accept_environment`, which the plan then records for every task."""
    out = Path(out)
    cfg.validate()
    if dry_run_catalog is not None:  # writes nothing in OUT: no lock
        return _make_plan(cfg, out, models_dir, labels_path, force, progress, workers,
                          dry_run_catalog, accept_environment)
    from ..store import locks

    with locks.hold(out, command, wait=wait):
        return _make_plan(cfg, out, models_dir, labels_path, force, progress, workers, None,
                          accept_environment)


def _make_plan(cfg: Config, out: Path, models_dir, labels_path, force: bool, progress: bool,
               workers, dry_run_catalog, accept_environment: bool = False) -> dict:
    import contextlib

    from ..store import locks
    from ..store.complete import refuse_if_converting

    refuse_if_converting(out, "planning")
    old = _previous_plan(out, cfg, force)
    same_data = old is not None and _makes_same_data(old, cfg)
    env = _plan_environment(out, old if same_data else None, accept_environment)
    replace = old is not None and not same_data  # another config's plan, replaced (--force)
    replacing = contextlib.nullcontext()
    if replace:
        if not force:
            version = old.get("config_hash_version", 1)
            changes = cfg.data_changes(version)
            if changes:
                raise BuildError(
                    f"{out}: built by an earlier scenegen (config hash version {version}); "
                    + "; ".join(f"since version {v} {why}" for v, why in changes)
                    + "; use another --out, or --force to rebuild it")
            raise BuildError(
                f"{out}: planned with config {old.get('config_hash')}, this run's config is "
                f"{cfg.hash()}; use another --out, or --force to rebuild it with the new config")
        if dry_run_catalog is None:
            # no shard task may start or go on while the plan is replaced under it
            replacing = locks.hold(out, "scenegen --force", name=locks.SHARDS,
                                   busy=lambda _: _held_shards(out, "--force"))
        else:
            _refuse_if_held(out, "--force")
    with replacing:
        if replace and dry_run_catalog is None:
            _refuse_if_held(out, "--force")  # a shard lock of a process without the shards lock
            _clear_shards(out)
        return _write_plan(cfg, out, models_dir, labels_path, progress, workers,
                           dry_run_catalog, old, same_data, env)


def _plan_environment(out: Path, old: dict | None, accept: bool) -> dict:
    """The plan's environment entries: {"environment": the one its shards are built in,
    "accept_other_environments": whether tasks in another may add to them}. A plan of the
    same data keeps its environment while it has complete shards; this process's
    environment differing from it is refused (BuildError naming the differences and the
    fixes) unless `accept` (or the plan accepted others already)."""
    from .. import environment
    from . import records

    here = environment.fingerprint()
    accepted = accept or bool(old and old.get("accept_other_environments"))
    if old is None:
        return {"environment": here, "accept_other_environments": accepted}
    diffs = environment.differences(old.get("environment"), here)
    done = [s["index"] for s in old.get("shards", [])
            if (records.read_record(out, s["index"]) or {}).get("status") == "complete"]
    if not diffs or not done:
        return {"environment": here, "accept_other_environments": accepted}
    if not accepted:
        raise BuildError(environment_refusal(out, old["environment"], diffs, len(done)))
    log.warning("%s: building in another environment than its plan's (%s; here: %s): accepted "
                "(--accept-environment, recorded in the plan); every shard built here records "
                "its own, and status, finalize, qa and every export list them", out,
                environment.short(old["environment"]), "; ".join(diffs[:4]))
    return {"environment": old["environment"], "accept_other_environments": True}


def environment_refusal(out: Path, recorded: dict, diffs: list[str], n_done: int) -> str:
    """The one line a build, plan or shard task in another environment is refused with."""
    from .. import environment

    return (f"{out}: planned in another environment ({environment.short(recorded)}, "
            f"{n_done} shard(s) complete; here: {'; '.join(diffs[:4])}"
            f"{'; ...' if len(diffs) > 4 else ''}): the same config makes other pixels here "
            f"(the README's \"Same hash, same data\"). Build in that environment (make install "
            f"pins it: constraints/build-py311.txt), use another --out, or pass "
            f"--accept-environment to mix them (every shard records its own)")


def _plan_doc(cfg: Config, models_dir, result, env: dict) -> dict:
    """The plan's document: versions, environment, config and its hash, seed, the models
    usable and rejected (`result`, the catalog's preparation), the shards."""
    return {
        "schema_version": schema.SCHEMA_VERSION, "scenegen_version": __version__,
        "versions": versions(), **env, "config": cfg.to_dict(), "config_hash": cfg.hash(),
        "config_hash_version": HASH_VERSION,
        "dataset_seed": cfg.dataset.seed, "scenes_planned": cfg.dataset.scenes,
        "shard_size": cfg.dataset.shard_size,
        "models_dir": str(Path(models_dir).resolve()) if models_dir else "(bundled demo models)",
        "models": len(result.ok),
        "models_rejected": [f"{r.source_path}: {r.reason}" for r in result.rejected],
        "shards": [{"index": i, "scenes": list(r)}
                   for i, r in enumerate(plan_shards(cfg.dataset.scenes, cfg.dataset.shard_size))],
    }


def _write_plan(cfg: Config, out: Path, models_dir, labels_path, progress: bool, workers,
                dry_run_catalog, old: dict | None, same_data: bool, env: dict) -> dict:
    from . import records

    # OUT's catalog as the shards built so far saw it, read before this plan ingests again
    legacy = records.catalog_state(out) if dry_run_catalog is None else None
    if dry_run_catalog is None:
        out.mkdir(parents=True, exist_ok=True)
    result = prepare(cfg, dry_run_catalog or out, Path(models_dir) if models_dir else None,
                     Path(labels_path) if labels_path else None, progress=progress,
                     workers=workers, cache_from=out if dry_run_catalog is not None else None,
                     catalog_only=dry_run_catalog is not None,
                     recorded=(old or {}).get("assets"))
    if progress:
        print(result.summary(), file=sys.stderr)
    plan = _plan_doc(cfg, models_dir, result, env)
    if dry_run_catalog is not None:
        return plan
    from ..store import assets, paths
    from ..store.manifest import atomic_write_text, write_manifest

    plan["assets"] = assets.record(out)  # what every later reader checks the shared files against
    if old is not None and same_data:
        _migrate_records(out, plan, old.get("config_hash"), legacy)
    retired = retire_unplanned(out, len(plan["shards"]))
    if retired:
        log.warning("%s: %d file(s) of shards this plan no longer has (--scenes shrank) moved "
                    "to %s/ (nothing outside the plan stays where tools read shards)", out,
                    retired, out / paths.RETIRED)
    atomic_write_text(out / paths.PLAN, json.dumps(plan, indent=1, sort_keys=True))
    write_manifest(out, manifest_from(out, plan))
    return plan


def _makes_same_data(old: dict, cfg: Config) -> bool:
    """Whether the plan `old` was made with a config that makes the data `cfg` makes (its
    stored hash, or its stored config hashed as this version hashes). A plan of a hash
    version before `cfg.data_since()` was built by code that makes other data from it."""
    if old.get("config_hash_version", 1) < cfg.data_since()[0]:
        return False
    if old.get("config_hash") == cfg.hash():
        return True
    try:
        return Config.from_dict(old["config"], source="plan.json").hash() == cfg.hash()
    except (ScenegenError, KeyError, TypeError, ValueError):  # a config this version cannot read
        # (no config, an unknown section or value) makes other data
        return False


def _held_shards(out: Path, what: str) -> str:
    """One line naming the shards other processes are building in OUT (their locks held),
    or that shard tasks are starting (the shards lock held, no shard lock yet)."""
    held = _held_indices(out)
    if not held:
        return (f"{out}: {what} refused: shard tasks of its plan are running (starting, no "
                f"shard locked yet); stop them first, or use another --out")
    shown = ", ".join(map(str, held[:10])) + (" ..." if len(held) > 10 else "")
    return (f"{out}: {what} refused: {len(held)} shard(s) are being built by another process "
            f"now (shards {shown}); stop that build first, or use another --out")


def _refuse_if_held(out: Path, what: str) -> None:
    """BuildError naming the shards some process is building in OUT (the shards lock or a
    shard's lock held by another process)."""
    from ..store import locks

    if locks.is_held(out, locks.SHARDS) or _held_indices(out):
        raise BuildError(_held_shards(out, what))


def _held_indices(out: Path) -> list[int]:
    """The shards whose lock another process holds now, by index."""
    from ..store import paths
    from . import records

    indices = (p.stem.removeprefix("shard-") for p in (out / paths.STATUS).glob("shard-*.lock"))
    return sorted(int(i) for i in indices if i.isdigit() and records.is_locked(out, int(i)))


def retire_unplanned(out: Path, n_shards: int) -> int:
    """Move every shard file, record and log of an index >= `n_shards` (a plan that shrank)
    to OUT/retired/<kind>/, where neither the reader nor pyarrow.dataset, DuckDB or
    `datasets` globbing crops/*.parquet see it; returns how many files moved. A later plan
    that grows again rebuilds those shards (their records moved too)."""
    import re

    from ..store import paths

    moved = 0
    for kind in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS, paths.STATUS, paths.LOGS):
        for f in sorted((out / kind).glob("shard-*")):
            m = re.match(r"shard-(\d+)\.", f.name)
            if m is None or int(m.group(1)) < n_shards or f.suffix == ".lock":
                continue  # (a lock file stays: a process may hold it)
            dst = out / paths.RETIRED / kind / f.name
            dst.parent.mkdir(parents=True, exist_ok=True)
            f.replace(dst)
            moved += 1
    return moved


def _clear_shards(out: Path) -> None:
    """Every shard file of every kind, the records, locks and logs: what --force rebuilds."""
    import shutil

    from ..store import paths

    for kind in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS, paths.PASSES, paths.STATUS,
                 paths.LOGS, paths.RETIRED):
        shutil.rmtree(out / kind, ignore_errors=True)
    (out / paths.MANIFEST).unlink(missing_ok=True)


def _migrate_records(out: Path, plan: dict, old_hash: str | None, catalog_before) -> None:
    """Records of a plan that makes the same data under another hash take the new hash
    (`file_config_hash` keeps the one their files carry); complete records written before
    catalog stamps existed get one from the catalog they were built with (their scenes'
    model ids, read from the scenes file). Each record is rewritten once."""
    from ..store import parquet, paths
    from . import records

    migrated = 0
    for s in plan["shards"]:
        rec = records.read_record(out, s["index"])
        if rec is None or rec.get("status") != "complete":
            continue
        new = dict(rec)
        if rec.get("config_hash") == old_hash and old_hash != plan["config_hash"]:
            new["config_hash"] = plan["config_hash"]
            new.setdefault("file_config_hash", old_hash)
        if "catalog" not in rec and catalog_before is not None:
            try:
                used = [m for ids in parquet.read(paths.shard_path(out, paths.SCENES, s["index"]),
                                                  columns=["model_ids"]) for m in ids["model_ids"]]
                new["catalog"] = catalog_before.stamp(used)
            except (DamagedFileError, OSError, KeyError):  # unreadable scenes, or a model the
                # old catalog lacks: rebuilt
                new["catalog"] = {"models": -1, "used": {}}
        if new != rec:
            records.write_record(out, s["index"], new)
            migrated += 1
    if migrated:
        log.warning("%s: %d shard record(s) from an earlier version of the plan migrated "
                    "(config hash %s -> %s, catalog stamps)", out, migrated, old_hash,
                    plan["config_hash"])


def _previous_plan(out: Path, cfg: Config, force: bool) -> dict | None:
    """What OUT was planned with: plan.json, else manifest.json. A damaged one is rewritten
    when the other says this config made it (or with `force`); otherwise the error says
    which file and how to rebuild it."""
    from ..errors import DamagedFileError
    from ..store.manifest import read_manifest

    found, damaged = [], []
    for read in (lambda: read_plan(out, required=False), lambda: read_manifest(out)):
        try:
            doc = read()
        except DamagedFileError as exc:
            damaged.append(exc)
            continue
        if doc is not None:
            found.append(doc)
    if damaged and not force and not any(_makes_same_data(d, cfg) for d in found):
        raise damaged[0]
    for exc in damaged:
        log.warning("%s: writing it again", str(exc).split(": ", 1)[0])
    return found[0] if found else None


def shard_timeout(cfg: Config) -> float:
    """The per-shard wall-clock limit: the configured one, or 10 min + 30 s per frame."""
    if cfg.dataset.shard_timeout_s > 0:
        return cfg.dataset.shard_timeout_s
    frames = cfg.dataset.shard_size * (cfg.cameras.n_oblique + cfg.cameras.n_overhead)
    return 600.0 + 30.0 * frames


def plan_config(plan: dict) -> Config:
    return Config.from_dict(plan["config"], source="plan.json")


def manifest_from(out: str | Path, plan: dict, extra: dict | None = None,
                  expected=None, assets: bool = True) -> dict:
    """OUT/manifest.json as the plan and the shards' status records say it is now
    (`expected`: what complete shards must be built from; default the plan and OUT's
    catalog). The shared files' record ("assets") is the plan's, made by the command that
    wrote them (store/assets.py), never the disk's now: a file changed since is found out,
    not recorded. A plan of an older scenegen, which holds none, keeps the manifest's."""
    from . import records

    man = {k: v for k, v in plan.items() if k != "shards"}
    man["shards"] = [_entry(v) for v in records.judge(out, plan, expected)]
    if not assets:
        man.pop("assets", None)
    elif "assets" not in plan:
        man["assets"] = recorded_assets(out, plan)
    man.update(extra or {})
    return man


def recorded_assets(out: str | Path, plan: dict) -> dict:
    """The record of OUT's shared files: the plan's; for a plan of an older scenegen, the
    manifest's, else (the first time) the files as they are."""
    from ..errors import DamagedFileError
    from ..store import assets
    from ..store.manifest import read_manifest

    if "assets" in plan:
        return plan["assets"]
    try:
        man = read_manifest(out) or {}
    except DamagedFileError:
        man = {}
    return man.get("assets") or assets.record(out)


def manifest_entry(out: str | Path, shard: dict, expected) -> dict:
    """One shard's manifest entry (`shard`: its plan entry) as `records.judge` finds it."""
    from . import records

    plan = {"shards": {shard["index"]: shard}}
    return _entry(records.judge(out, plan, expected, indices=[shard["index"]])[0])


def _entry(v) -> dict:
    e = {"index": v.index, "scenes": list(v.scenes), "status": v.state, "rows": 0}
    if v.state == "complete":
        e.update({k: v.record[k] for k in ("rows", "files", "seconds", "scenes_failed",
                                           "config_hash", "file_config_hash", "environment",
                                           "accepted_environment")
                  if k in v.record})
    elif v.why:
        e["reason"] = v.why
    return e
