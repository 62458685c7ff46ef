"""`scenegen build`: catalog -> scene specs -> physics -> render -> crops -> shards.

A shard (`shard_size` consecutive scenes) is a pure function of (config, catalog, shard
index): it writes only its own two files, each to a temporary name renamed into place when
complete, and becomes visible in OUT/manifest.json only then. Re-running skips complete
shards and redoes the rest; a different config hash is refused unless `force`.
"""

from __future__ import annotations

import json
import math
import multiprocessing as mp
import os
import shutil
import sys
import threading
import time
import traceback
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

import numpy as np

from . import __version__, catalog, shards
from .config import Config

MANIFEST = "manifest.json"


class BuildError(RuntimeError):
    """A build that cannot start; the message says why and what to do."""


@dataclass
class BuildReport:
    out: Path
    shards_total: int
    shards_built: int
    shards_skipped: int
    shards_failed: int
    scenes_failed: int
    samples: int
    seconds: float = 0.0
    failures: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return self.shards_failed == 0 and self.scenes_failed == 0


def _versions() -> dict[str, str]:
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


def read_manifest(out: Path) -> dict | None:
    p = Path(out) / MANIFEST
    return json.loads(p.read_text()) if p.exists() else None


def write_manifest(out: Path, manifest: dict) -> None:
    p = Path(out) / MANIFEST
    tmp = p.with_name(f".{MANIFEST}.tmp{os.getpid()}")
    tmp.write_text(json.dumps(manifest, indent=1, sort_keys=True))
    os.replace(tmp, p)


def _shard_is_complete(out: Path, entry: dict, scene_range: tuple[int, int]) -> bool:
    if entry.get("status") != "complete" or list(entry.get("scenes", [])) != list(scene_range):
        return False
    for kind in ("crops", "scenes"):
        f = out / kind / shards.shard_name(entry["index"])
        if not f.exists() or f.stat().st_size != entry.get("files", {}).get(kind, {}).get("bytes"):
            return False
    return True


def prepare(cfg: Config, out: Path, models_dir: Path | None, manifest_path: Path | None,
            progress: bool = True) -> catalog.IngestResult:
    """Catalog, views.parquet and depth views: everything shards share."""
    from . import tables, views

    if models_dir is None:
        models_dir, manifest_path = catalog.DEMO_DIR, manifest_path or catalog.DEMO_MANIFEST
    result = catalog.ingest(models_dir, out, cfg.catalog, manifest=manifest_path,
                            progress=progress)
    if not result.ok:
        raise BuildError(f"{models_dir}: no usable model among {len(result.records)} files\n"
                         f"{result.summary()}")
    cols = views.views_table()
    rows = [dict(zip(cols, vals)) for vals in zip(*cols.values())]
    tables.write(out / "views.parquet", rows)
    write_depth_views(out, result.ok, cfg, progress=progress)
    return result


def write_depth_views(out: Path, records: list, cfg: Config, progress: bool = True) -> None:
    import trimesh
    from tqdm import tqdm

    from . import depth_views, tables
    from .samples import encode_png

    size = cfg.labels.depth_view_size
    schema = tables.schema(shards.DEPTH_VIEW_COLUMNS)
    for rec in tqdm(records, desc="depth views", unit="model", disable=not progress, leave=False):
        path = out / "depth_views" / f"{rec.model_id}.parquet"
        if path.exists():
            continue
        mesh = trimesh.load(out / rec.mesh_path, process=False)
        rows = []
        for n in (80, 168):
            dv = depth_views.cached_depth_views(mesh.vertices, mesh.faces, n, size,
                                                out / "cache" / "depth_views")
            for j in range(n):
                img = np.rint(dv["depth"][j] * 65535.0).astype(np.uint16)
                rows.append({"model_id": rec.model_id, "n_views": n, "view_index": j,
                             "depth": encode_png(img), "depth_min_m": float(dv["depth_min_m"][j]),
                             "depth_max_m": float(dv["depth_max_m"][j]),
                             "distance_m": float(dv["distance_m"]),
                             "focal_px": float(dv["focal_px"])})
        tables.write(path, rows, schema=schema)


def build(cfg: Config, out: str | Path, models_dir: str | Path | None = None,
          manifest_path: str | Path | None = None, workers: int | None = None,
          force: bool = False, dry_run: bool = False, keep_frames: bool = False,
          progress: bool = True) -> BuildReport:
    from tqdm import tqdm

    t0 = time.perf_counter()
    out = Path(out)
    cfg.render.resolved()  # fail early on a bad preset
    old = read_manifest(out)
    if old is not None and old.get("config_hash") != cfg.hash():
        if not force:
            raise BuildError(
                f"{out}: built with config {old.get('config_hash')}, this run's config is "
                f"{cfg.hash()}; use another --out, or --force to rebuild it with the new config")
        for kind in ("crops", "scenes"):
            shutil.rmtree(out / kind, ignore_errors=True)
        old = None
    out.mkdir(parents=True, exist_ok=True)
    result = prepare(cfg, out, Path(models_dir) if models_dir else None,
                     Path(manifest_path) if manifest_path else None, progress=progress)
    if progress:
        print(result.summary(), file=sys.stderr)
    ranges = plan_shards(cfg.dataset.scenes, cfg.dataset.shard_size)
    old_entries = {e["index"]: e for e in (old or {}).get("shards", [])}
    entries = []
    todo = []
    for i, rng in enumerate(ranges):
        e = old_entries.get(i)
        if e is not None and _shard_is_complete(out, e, rng):
            entries.append(e)
        else:
            status = "partial" if e is not None else "missing"
            entries.append({"index": i, "scenes": list(rng), "status": status, "rows": 0})
            todo.append(i)
    manifest = {
        "schema_version": shards.SCHEMA_VERSION, "scenegen_version": __version__,
        "versions": _versions(), "config": cfg.to_dict(), "config_hash": cfg.hash(),
        "dataset_seed": cfg.dataset.seed, "scenes_planned": cfg.dataset.scenes,
        "shard_size": cfg.dataset.shard_size,
        "models_dir": str(models_dir) if models_dir else "(bundled demo models)",
        "models": len(result.ok), "shards": entries,
    }
    write_manifest(out, manifest)
    report = BuildReport(out=out, shards_total=len(ranges), shards_built=0,
                         shards_skipped=len(ranges) - len(todo), shards_failed=0,
                         scenes_failed=0, samples=sum(e.get("rows", 0) for e in entries))
    if dry_run or not todo:
        report.seconds = time.perf_counter() - t0
        return report
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    ctx = mp.get_context("spawn")
    cfg_dict = cfg.to_dict()
    n_todo_scenes = sum(ranges[i][1] - ranges[i][0] for i in todo)
    bar = tqdm(total=n_todo_scenes, desc="scenes", unit="scene", disable=not progress,
               dynamic_ncols=True)
    started = time.perf_counter()
    counters = {"samples": 0, "failed": 0}
    with ctx.Manager() as manager:
        queue = manager.Queue()

        def pump():
            while True:
                msg = queue.get()
                if msg is None:
                    return
                counters["samples"] += msg["samples"]
                counters["failed"] += msg["failed"]
                rate = counters["samples"] / max((time.perf_counter() - started) / 60.0, 1e-9)
                bar.set_postfix(samples=counters["samples"], per_min=f"{rate:.0f}",
                                failed=counters["failed"], refresh=False)
                bar.update(1)

        th = threading.Thread(target=pump, daemon=True)
        th.start()
        jobs = [(str(out), i, ranges[i], cfg_dict, keep_frames, queue) for i in todo]
        with ctx.Pool(workers, maxtasksperchild=1) as pool:
            for res in pool.imap_unordered(_run_shard_job, jobs):
                entry = entries[res["index"]]
                entry.update(res)
                if res["status"] == "complete":
                    report.shards_built += 1
                    report.samples += res["rows"]
                    report.scenes_failed += res["scenes_failed"]
                    report.failures += res.get("scene_failures", [])
                else:
                    report.shards_failed += 1
                    report.failures.append(f"shard {res['index']}: {res.get('reason')}")
                entry.pop("scene_failures", None)
                write_manifest(out, manifest)
        queue.put(None)
        th.join(timeout=5)
    bar.close()
    report.seconds = time.perf_counter() - t0
    return report


def _clean_sys_path() -> None:
    """Spawned workers inherit the parent's sys.path; if the parent had imported bpy, that
    holds Blender's script folders, whose pure-Python `bpy` would shadow the real module."""
    sys.path[:] = [p for p in sys.path
                   if not (f"{os.sep}scripts{os.sep}" in p and "blender" in p.lower()
                           or f"bpy{os.sep}" in p and f"{os.sep}scripts" in p)]


def _run_shard_job(args) -> dict:
    out, index, scene_range, cfg_dict, keep_frames, queue = args
    _clean_sys_path()
    try:
        return run_shard(Path(out), index, scene_range, Config.from_dict(cfg_dict),
                         keep_frames=keep_frames, queue=queue)
    except Exception as exc:  # a failing shard must not stop the others
        tb = traceback.format_exc(limit=3).strip().splitlines()[-1]
        return {"index": index, "status": "failed", "reason": f"{type(exc).__name__}: {exc} "
                f"({tb})", "rows": 0}


def run_shard(out: Path, index: int, scene_range: tuple[int, int], cfg: Config,
              keep_frames: bool = False, queue=None) -> dict:
    """Build one shard: its scenes' rows and crops, each file renamed into place when done."""
    import trimesh

    from . import scene as scene_mod
    from . import tables
    from .render.blender import BlenderRenderer
    from .samples import scene_rows

    t0 = time.perf_counter()
    recs = [r for r in catalog.read_catalog(out) if r.status == "ok"]
    models = {r.model_id: r for r in recs}
    mesh_paths = {r.model_id: out / r.mesh_path for r in recs}
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    renderer = BlenderRenderer(cfg.render.resolved(),
                               keep_frames=(out / "frames") if keep_frames else None)
    crop_rows, scene_table, failures = [], [], []
    try:
        for s in range(*scene_range):
            spec = scene_mod.sample_scene(cfg, recs, cfg.dataset.seed, s)
            rows, skipped, render_s, crop_s = [], 0, 0.0, 0.0
            try:
                spec = scene_mod.settle_scene(spec, models, out, cfg)
                if spec["status"] == "ok":
                    for o in spec["objects"]:
                        if o["model_id"] not in meshes:
                            m = trimesh.load(mesh_paths[o["model_id"]], process=False)
                            meshes[o["model_id"]] = (np.asarray(m.vertices), np.asarray(m.faces))
                    t1 = time.perf_counter()
                    frames = renderer.render_scene(spec, mesh_paths)
                    t2 = time.perf_counter()
                    rows, skipped = scene_rows(spec, frames, models, meshes, cfg)
                    render_s, crop_s = t2 - t1, time.perf_counter() - t2
            except Exception as exc:  # a failing scene is recorded and the shard goes on
                spec["status"], spec["reason"] = "failed", f"{type(exc).__name__}: {exc}"
            if spec["status"] != "ok":
                failures.append(f"{spec['scene_id']}: {spec['reason']}")
                rows = []
            crop_rows += rows
            scene_table.append(_scene_row(spec, len(rows), skipped, render_s, crop_s))
            if queue is not None:
                queue.put({"samples": len(rows), "failed": int(spec["status"] != "ok")})
    finally:
        renderer.close()
    meta = {"config_hash": cfg.hash(), "shard_index": index, "scenes": list(scene_range),
            "config": cfg.to_dict()}
    name = shards.shard_name(index)
    crops_path, scenes_path = out / "crops" / name, out / "scenes" / name
    tables.write(crops_path, crop_rows, schema=tables.schema(shards.CROP_COLUMNS),
                 metadata=meta, row_group_size=64)
    tables.write(scenes_path, scene_table, schema=tables.schema(shards.SCENE_COLUMNS),
                 metadata=meta)
    files = {k: {"bytes": p.stat().st_size, "sha256": catalog.sha256_file(p)}
             for k, p in (("crops", crops_path), ("scenes", scenes_path))}
    return {"index": index, "scenes": list(scene_range), "status": "complete",
            "rows": len(crop_rows), "scenes_failed": len(failures), "files": files,
            "seconds": round(time.perf_counter() - t0, 2), "scene_failures": failures}


def _scene_row(spec: dict, n_samples: int, skipped: int, render_s: float, crop_s: float) -> dict:
    cams = spec["cameras"]
    return {"scene_id": spec["scene_id"], "scene_index": spec["scene_index"],
            "status": spec["status"], "reason": spec["reason"],
            "spec": json.dumps(spec, sort_keys=True), "physics": json.dumps(spec["physics"]),
            "n_objects": len(spec["objects"]),
            "model_ids": [o["model_id"] for o in spec["objects"]],
            "material_ids": [o["material_id"] for o in spec["objects"]],
            "table_material_id": spec["table_material_id"],
            "light_position": spec["light"]["position"], "light_power_w": spec["light"]["power_w"],
            "camera_kind": [c["kind"] for c in cams], "cam_K": [c["cam_K"] for c in cams],
            "cam_R_w2c": [c["cam_R_w2c"] for c in cams], "cam_t_w2c": [c["cam_t_w2c"] for c in cams],
            "samples": n_samples, "skipped": skipped, "render_s": round(render_s, 3),
            "crop_s": round(crop_s, 3)}
