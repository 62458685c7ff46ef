"""One shard: its scenes sampled, settled, rendered and cropped, written atomically.

A shard (`shard_size` consecutive scenes) is a pure function of (config, catalog, shard
index): it writes only its own two files, each to a temporary name renamed into place when
complete. Nothing here knows about process pools or schedulers.
"""

from __future__ import annotations

import json
import logging
import os
import sys
import time
from pathlib import Path

import numpy as np

from .. import stopping
from ..appearance import rig
from ..config import Config, RunOptions
from ..render.strategy import SceneRender
from ..scene.spec import SceneSpec
from ..store import paths, schema
from ..store.built_from import model_fingerprint, stamp
from ..store.hashing import sha256_file
from ..workers import DISK_ERRNOS

log = logging.getLogger(__name__)


def run_shard(out: Path, index: int, scene_range: tuple[int, int], cfg: Config,
              run: RunOptions | None = None) -> dict:
    """Build one shard; returns its manifest entry (status "complete"). `run` (threads,
    passes kept, the per-scene callback) changes how it runs, never the data."""
    t0 = time.perf_counter()
    run = run or RunOptions()
    _clear_temporaries(out, index)
    work = _ShardWork(out, cfg, run, scene_range)
    log.info("shard %d: scenes %d..%d", index, *scene_range)
    work.stages["setup"] = time.perf_counter() - t0
    try:
        for s in range(*scene_range):
            stopping.check()  # a SIGTERM noted while Blender ran
            n_rows, failed = work.scene(s)
            if run.on_scene is not None:
                run.on_scene({"samples": n_rows, "failed": int(failed)})
    finally:
        work.close()
    stamp = work.catalog_stamp()
    files = work.write(index, scene_range, stamp)
    seconds = round(time.perf_counter() - t0, 2)
    log.info("shard %d: %d rows, %d scenes failed, %.1f s", index, len(work.crop_rows),
             len(work.failures), seconds)
    return {"index": index, "scenes": list(scene_range), "status": "complete",
            "config_hash": cfg.hash(), "catalog": stamp, "model_samples": work.model_samples(),
            "rows": len(work.crop_rows),
            "scenes_failed": len(work.failures), "files": files,
            "seconds": seconds, "stage_seconds": {k: round(v, 3) for k, v in work.stages.items()},
            "render_calls": {k: round(v, 3)
                             for k, v in work.renderer.stats.render_calls().items()},
            "scene_failures": work.failures}


def _clear_temporaries(out: Path, index: int) -> None:
    """What a writer killed while writing this shard left (files are renamed into place)."""
    for kind in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS):
        for stale in (out / kind).glob(f".{paths.shard_name(index)}.tmp*"):
            stale.unlink(missing_ok=True)


class _ShardWork:
    """One shard's state: the catalog, one renderer for all its scenes (flat memory) and the
    render strategy of its config, the rows so far, and the seconds spent per stage."""

    def __init__(self, out: Path, cfg: Config, run: RunOptions, scene_range: tuple[int, int]):
        from .. import catalog
        from ..render.blender import BlenderRenderer
        from ..render.strategy import SceneInputs, strategy_for
        from ..scene.sample import Pool, sample_scene

        self.out, self.cfg = out, cfg
        # the pool from two columns of models.parquet; every scene drawn now (a few ms
        # each), then the records of only the models they drew: a shard of a 100,000-model
        # catalog reads 8 x its scenes of them, not 100,000
        self.pool = Pool(catalog.usable_pool(out))
        self.specs = {s: sample_scene(cfg, self.pool, cfg.dataset.seed, s)
                      for s in range(*scene_range)}
        self.models = catalog.read_records(
            out, {o["model_id"] for sp in self.specs.values() for o in sp["objects"]})
        self.inputs = SceneInputs(self.models, {m: out / r.mesh_path
                                                for m, r in self.models.items()}, root=out)
        self.strategy = strategy_for(cfg)
        self.stages = dict.fromkeys(("setup", "physics", "scene_build", "render", "readback",
                                     "crop", "write"), 0.0)
        self.renderer = BlenderRenderer(cfg.render.resolved(), run)
        self.draws: dict[str, int] = {}  # model_id -> objects of it drawn (the catalog stamp)
        self.crop_rows: list[dict] = []
        self.scene_table: list[dict] = []
        self.frame_rows: list[dict] = []
        self.failures: list[str] = []

    def scene(self, s: int) -> tuple[int, bool]:
        """Sample, settle, render and crop scene s; a failing scene is recorded (its reason
        in the scenes table) and the shard goes on. Returns (rows, failed)."""
        from ..scene.settle import settle_scene

        spec = self.specs.pop(s)  # drawn with the shard's other scenes (__init__)
        for o in spec["objects"]:
            self.draws[o["model_id"]] = self.draws.get(o["model_id"], 0) + 1
        done = SceneRender([], 0, b"", 0.0, 0.0)
        try:
            log.info("scene %s: physics", spec["scene_id"])
            tp = time.perf_counter()
            spec = settle_scene(spec, self.models, self.out, self.cfg)
            self.stages["physics"] += time.perf_counter() - tp
            if spec["status"] == "ok":
                log.info("scene %s: rendering %d cameras (render.region %s)", spec["scene_id"],
                         len(spec["cameras"]), self.strategy.name)
                done = self.strategy.render(self.renderer, spec, self.inputs)
                self.stages["crop"] += done.crop_s
                self.frame_rows += [frame_row(spec, f, self.cfg.crops.depth_scale_mm,
                                               self.cfg.output.images)
                                    for f in done.frames]
        except Exception as exc:
            if isinstance(exc, OSError) and exc.errno in DISK_ERRNOS:
                raise  # not this scene's fault: every later one would fail alike
            log.exception("scene %s failed", spec["scene_id"])
            spec["status"], spec["reason"] = "failed", f"{type(exc).__name__}: {exc}"
        rows = done.rows if spec["status"] == "ok" else []
        if spec["status"] != "ok":
            self.failures.append(f"{spec['scene_id']}: {spec['reason']}")
        self.crop_rows += rows
        self.scene_table.append(scene_row(spec, len(rows), done.skipped, done.render_s,
                                          done.crop_s, done.thumbnail))
        return len(rows), spec["status"] != "ok"

    def close(self) -> None:
        self.renderer.close()
        self.stages.update(self.renderer.stats.stages())

    def model_samples(self) -> dict[str, list[int]]:
        """model_id -> [objects drawn, crop rows written] (the build reports models that
        gave none)."""
        rows: dict[str, int] = {}
        for r in self.crop_rows:
            rows[r["model_id"]] = rows.get(r["model_id"], 0) + 1
        return {m: [n, rows.get(m, 0)] for m, n in sorted(self.draws.items())}

    def catalog_stamp(self) -> dict:
        """What this shard took from the catalog (store.built_from): the pool's size and the
        fingerprint of every model its scenes drew."""
        import dataclasses

        return stamp(self.pool, self.draws,
                     lambda m: model_fingerprint(dataclasses.asdict(self.models[m])))

    def write(self, index: int, scene_range: tuple[int, int], stamp: dict) -> dict:
        """The shard's files, each written atomically; returns their sizes and checksums."""
        tw = time.perf_counter()
        meta = {"config_hash": self.cfg.hash(), "shard_index": index,
                "scenes": list(scene_range), "config": self.cfg.to_dict(), "catalog": stamp}
        tables = [(paths.CROPS, self.crop_rows), (paths.SCENES, self.scene_table)]
        if self.cfg.output.frames:
            tables.append((paths.FRAMES, self.frame_rows))
        files = {kind: write_table(paths.shard_path(self.out, kind, index), kind, rows, meta,
                                   self.cfg.output.images, self.cfg.output.object_coords)
                 for kind, rows in tables}
        self.stages["write"] = time.perf_counter() - tw
        return files


ROW_GROUP_ROWS = {paths.CROPS: 64, paths.SCENES: None, paths.FRAMES: 8}


def write_table(path: Path, kind: str, rows: list[dict], meta: dict, images: str,
                coords: bool = False) -> dict:
    """One shard file of `kind` (crops, scenes, frames) as a build writes it: its columns
    and row groups, the footer `meta`, and under output.images = png the `huggingface`
    features; written atomically. Returns its {"bytes", "sha256"}. `scenegen convert`
    writes through this too, so a converted file is the file a build would have written."""
    from ..store import parquet

    columns = schema.shard_columns(kind, images, coords)
    hf = ({"huggingface": json.dumps(schema.hf_features(columns))}
          if kind != paths.SCENES and images == "png" else None)
    parquet.write(path, rows, schema=parquet.schema(columns), metadata=meta,
                  row_group_size=ROW_GROUP_ROWS[kind], other_metadata=hf)
    return {"bytes": path.stat().st_size, "sha256": sha256_file(path)}


def frame_row(spec: SceneSpec, frame, depth_scale_mm: float, images: str = "sga1") -> dict:
    """The frames-table row of one rendered camera (schema.frame_columns): the whole frame,
    its images SGA1 or, with output.images = png, PNG Image cells."""
    from ..scene.cameras import camera_arrays
    from ..store import images as codec

    cam = next(c for c in spec["cameras"] if c["index"] == frame.camera_index)
    K, R, t = camera_arrays(cam)
    return {"scene_id": spec["scene_id"], "scene_index": spec["scene_index"],
            "camera_index": cam["index"], "camera_kind": cam["kind"],
            "width": cam["width"], "height": cam["height"], "cam_K": K.ravel().tolist(),
            "cam_R_w2c": R.ravel().tolist(), "cam_t_w2c": t.tolist(),
            **_frame_images(codec, frame, depth_scale_mm, images),
            "depth_scale_mm": depth_scale_mm}


def _frame_images(codec, frame, depth_scale_mm: float, images: str) -> dict:
    depth = codec.depth_to_uint16(frame.depth, depth_scale_mm)
    return {"rgb": codec.encode_cell("rgb", frame.rgb, images),
            "depth": codec.encode_cell("depth", depth, images),
            "instance": codec.encode_cell("instance", frame.instance.astype(np.uint16), images)}


def scene_row(spec: SceneSpec, n_samples: int, skipped: int, render_s: float,
              crop_s: float, thumb: bytes = b"") -> dict:
    """The scenes-table row of a scene (schema.SCENE_COLUMNS)."""
    cams = spec["cameras"]
    lit = rig.rig_of(spec)
    paper = lit.lights[0] if lit.is_paper else None
    return {"scene_id": spec["scene_id"], "scene_index": spec["scene_index"],
            "status": spec["status"], "reason": spec["reason"],
            "spec": json.dumps(spec, sort_keys=True), "physics": json.dumps(spec["physics"]),
            "n_objects": len(spec["objects"]),
            "model_ids": [o["model_id"] for o in spec["objects"]],
            "material_ids": [o["material_id"] for o in spec["objects"]],
            "table_material_id": spec["table_material_id"],
            "light_position": list(paper.position) if paper else None,
            "light_power_w": paper.power_w if paper else None, "rig": lit.to_json(),
            "camera_kind": [c["kind"] for c in cams], "cam_K": [c["cam_K"] for c in cams],
            "cam_R_w2c": [c["cam_R_w2c"] for c in cams], "cam_t_w2c": [c["cam_t_w2c"] for c in cams],
            "samples": n_samples, "skipped": skipped, "render_s": round(render_s, 3),
            "crop_s": round(crop_s, 3), "thumbnail": thumb}


def clean_sys_path() -> None:
    """Spawned workers inherit the parent's sys.path; if the parent had imported bpy, that
    holds Blender's script folders, whose pure-Python `bpy` would shadow the real module."""
    sys.path[:] = [p for p in sys.path
                   if not (f"{os.sep}scripts{os.sep}" in p and "blender" in p.lower()
                           or f"bpy{os.sep}" in p and f"{os.sep}scripts" in p)]
