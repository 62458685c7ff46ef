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
from ..config import Config
from ..errors import BuildError
from ..store import schema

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
            progress: bool = True, workers: int | None = None) -> IngestResult:
    """Catalog, views.parquet and depth views: everything shards share."""
    from .. import catalog  # trimesh and OpenCASCADE: the build extra, imported when used
    from ..crops.depth_views import write_depth_views
    from ..posemath import views
    from ..store import parquet, paths

    if models_dir is None:
        models_dir, labels_path = catalog.DEMO_DIR, labels_path or catalog.DEMO_LABELS
    result = catalog.ingest(models_dir, out, cfg.catalog, labels=labels_path,
                            progress=progress, workers=workers)
    if not result.ok:
        raise BuildError(f"{models_dir}: no usable model among {len(result.records)} files\n"
                         f"{result.summary()}")
    cols = views.views_table()
    rows = [dict(zip(cols, vals)) for vals in zip(*cols.values())]
    parquet.write(out / paths.VIEWS, rows)
    write_depth_views(out, result.ok, cfg.labels.depth_view_size, progress=progress)
    return result


def make_plan(cfg: Config, out: Path, models_dir: Path | None = None,
              labels_path: Path | None = None, force: bool = False, progress: bool = True,
              workers: int | None = None) -> dict:
    """`scenegen plan`: refuse a folder planned with another config (unless `force`), ingest
    the catalog once into OUT, and write OUT/plan.json and the initial OUT/manifest.json.

    Re-planning a folder with the same config keeps every shard done so far; only the scene
    count may change (shard ranges are fixed by the shard size, which is hashed)."""
    import shutil

    from ..store import paths

    out = Path(out)
    cfg.validate()
    old = _previous_plan(out, cfg, force)
    if old is not None and old.get("config_hash") != cfg.hash():
        if not force:
            raise BuildError(
                f"{out}: planned with config {old.get('config_hash')}, this run's config is "
                f"{cfg.hash()}; use another --out, or --force to rebuild it with the new config")
        for kind in (*paths.SHARD_KINDS, paths.STATUS):
            shutil.rmtree(out / kind, ignore_errors=True)
    out.mkdir(parents=True, exist_ok=True)
    result = prepare(cfg, out, Path(models_dir) if models_dir else None,
                     Path(labels_path) if labels_path else None, progress=progress,
                     workers=workers)
    if progress:
        print(result.summary(), file=sys.stderr)
    plan = {
        "schema_version": schema.SCHEMA_VERSION, "scenegen_version": __version__,
        "versions": versions(), "config": cfg.to_dict(), "config_hash": cfg.hash(),
        "dataset_seed": cfg.dataset.seed, "scenes_planned": cfg.dataset.scenes,
        "shard_size": cfg.dataset.shard_size,
        "models_dir": str(Path(models_dir).resolve()) if models_dir else "(bundled demo models)",
        "models": len(result.ok),
        "models_rejected": [f"{r.source_path}: {r.reason}" for r in result.rejected],
        "shards": [{"index": i, "scenes": list(r)}
                   for i, r in enumerate(plan_shards(cfg.dataset.scenes, cfg.dataset.shard_size))],
    }
    from ..store.manifest import atomic_write_text, write_manifest

    atomic_write_text(out / paths.PLAN, json.dumps(plan, indent=1, sort_keys=True))
    write_manifest(out, manifest_from(out, plan))
    return plan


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
    if damaged and not force and not any(d.get("config_hash") == cfg.hash() for d in found):
        raise damaged[0]
    for exc in damaged:
        log.warning("%s: writing it again", str(exc).split(": ", 1)[0])
    return found[0] if found else None


def read_plan(out: str | Path, required: bool = True) -> dict | None:
    from ..errors import UsageError
    from ..store import paths

    p = Path(out) / paths.PLAN
    if not p.exists():
        if not required:
            return None
        raise UsageError(f"{out}: no plan.json; run `scenegen plan --out {out} ...` first "
                         f"(or `scenegen build`, which plans and builds)")
    from ..store.manifest import read_json

    return read_json(p, "the build plan", "re-run `scenegen plan` (or `scenegen build`) with "
                     "the same options and --force to write it again, or delete it")


def plan_config(plan: dict) -> Config:
    return Config.from_dict(plan["config"], source="plan.json")


def manifest_from(out: str | Path, plan: dict, extra: dict | None = None) -> dict:
    """OUT/manifest.json as the plan and the shards' status records say it is now."""
    man = {k: v for k, v in plan.items() if k != "shards"}
    man["shards"] = [manifest_entry(out, s) for s in plan["shards"]]
    man.update(extra or {})
    return man


def manifest_entry(out: str | Path, shard: dict) -> dict:
    """One shard's manifest entry (`shard`: its plan entry) from its record, lock and files."""
    from . import records

    i, rng = shard["index"], tuple(shard["scenes"])
    rec = records.read_record(out, i)
    state, why = records.shard_state_why(out, i, rng, rec)
    e = {"index": i, "scenes": list(rng), "status": state, "rows": 0}
    if state == "complete":
        e.update({k: rec[k] for k in ("rows", "files", "seconds", "scenes_failed") if k in rec})
    elif why:
        e["reason"] = why
    return e
