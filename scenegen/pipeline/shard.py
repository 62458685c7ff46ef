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
from ..config import Config
from ..scene.spec import SceneSpec
from ..store import paths, schema
from ..store.hashing import sha256_file

log = logging.getLogger(__name__)


def run_shard(out: Path, index: int, scene_range: tuple[int, int], cfg: Config,
              keep_frames: bool = False, progress=None, threads: int | None = None) -> dict:
    """Build one shard; returns its manifest entry (status "complete").

    `threads` sets Cycles' threads for this run only (a scheduler's CPUs per task); it does
    not change the data, so it is not part of the config or its hash.
    """
    import trimesh

    from .. import catalog
    from ..crops.rows import render_regions, scene_rows
    from ..render.blender import BlenderRenderer
    from ..scene.sample import sample_scene
    from ..scene.settle import settle_scene
    from ..store import parquet

    t0 = time.perf_counter()
    for kind in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS):  # a killed writer's leftovers
        for stale in (out / kind).glob(f".{paths.shard_name(index)}.tmp*"):
            stale.unlink(missing_ok=True)
    recs = [r for r in catalog.read_catalog(out) if r.status == "ok"]
    models = {r.model_id: r for r in recs}
    mesh_paths = {r.model_id: out / r.mesh_path for r in recs}
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    preset = cfg.render.resolved()
    if threads:
        preset.threads = int(threads)
    stages = dict.fromkeys(("setup", "physics", "scene_build", "render", "readback", "crop",
                            "write"), 0.0)
    renderer = BlenderRenderer(preset,
                               keep_frames=(out / paths.PASSES) if keep_frames else None)
    crop_rows, scene_table, frame_rows, failures = [], [], [], []
    log.info("shard %d: scenes %d..%d", index, *scene_range)
    stages["setup"] = time.perf_counter() - t0
    try:
        for s in range(*scene_range):
            stopping.check()  # a SIGTERM noted while Blender ran
            spec = sample_scene(cfg, recs, cfg.dataset.seed, s)
            rows, skipped, render_s, crop_s, thumb = [], 0, 0.0, 0.0, b""
            try:
                log.info("scene %s: physics", spec["scene_id"])
                tp = time.perf_counter()
                spec = settle_scene(spec, models, out, cfg)
                stages["physics"] += time.perf_counter() - tp
                if spec["status"] == "ok":
                    for o in spec["objects"]:
                        if o["model_id"] not in meshes:
                            m = trimesh.load(mesh_paths[o["model_id"]], process=False)
                            meshes[o["model_id"]] = (np.asarray(m.vertices), np.asarray(m.faces))
                    t1 = time.perf_counter()
                    log.info("scene %s: rendering %d cameras", spec["scene_id"],
                             len(spec["cameras"]))
                    regions = (render_regions(spec, meshes, cfg, preset.region_margin_px,
                                              preset.region_merge_px)
                               if preset.region == "crops" and not cfg.output.frames else None)
                    frames = renderer.render_scene(spec, mesh_paths, regions)
                    if cfg.output.frames:
                        frame_rows += [frame_row(spec, f, cfg.crops.depth_scale_mm) for f in frames]
                    log.info("scene %s: cropping", spec["scene_id"])
                    t2 = time.perf_counter()
                    rows, skipped = scene_rows(spec, frames, models, meshes, cfg)
                    thumb = thumbnail(frames[0].rgb) if frames else b""
                    render_s, crop_s = t2 - t1, time.perf_counter() - t2
                    stages["crop"] += crop_s
            except Exception as exc:  # a failing scene is recorded and the shard goes on
                log.exception("scene %s failed", spec["scene_id"])
                spec["status"], spec["reason"] = "failed", f"{type(exc).__name__}: {exc}"
            if spec["status"] != "ok":
                failures.append(f"{spec['scene_id']}: {spec['reason']}")
                rows = []
            crop_rows += rows
            scene_table.append(scene_row(spec, len(rows), skipped, render_s, crop_s, thumb))
            if progress is not None:
                progress({"samples": len(rows), "failed": int(spec["status"] != "ok")})
    finally:
        renderer.close()
        for k in ("scene_build", "render", "readback"):
            stages[k] = renderer.stats[k]
    tw = time.perf_counter()
    meta = {"config_hash": cfg.hash(), "shard_index": index, "scenes": list(scene_range),
            "config": cfg.to_dict()}
    crops_path = paths.shard_path(out, paths.CROPS, index)
    scenes_path = paths.shard_path(out, paths.SCENES, index)
    parquet.write(crops_path, crop_rows, schema=parquet.schema(schema.CROP_COLUMNS),
                  metadata=meta, row_group_size=64)
    parquet.write(scenes_path, scene_table, schema=parquet.schema(schema.SCENE_COLUMNS),
                  metadata=meta)
    written = {paths.CROPS: crops_path, paths.SCENES: scenes_path}
    if cfg.output.frames:
        written[paths.FRAMES] = paths.shard_path(out, paths.FRAMES, index)
        parquet.write(written[paths.FRAMES], frame_rows,
                      schema=parquet.schema(schema.FRAME_COLUMNS), metadata=meta, row_group_size=8)
    files = {k: {"bytes": p.stat().st_size, "sha256": sha256_file(p)} for k, p in written.items()}
    stages["write"] = time.perf_counter() - tw
    seconds = round(time.perf_counter() - t0, 2)
    log.info("shard %d: %d rows, %d scenes failed, %.1f s", index, len(crop_rows),
             len(failures), seconds)
    return {"index": index, "scenes": list(scene_range), "status": "complete",
            "rows": len(crop_rows), "scenes_failed": len(failures), "files": files,
            "seconds": seconds, "stage_seconds": {k: round(v, 3) for k, v in stages.items()},
            "scene_failures": failures}


def frame_row(spec: SceneSpec, frame, depth_scale_mm: float) -> dict:
    """The frames-table row of one rendered camera (schema.FRAME_COLUMNS): the whole frame."""
    from ..scene.cameras import camera_arrays
    from ..store.images import encode_array, encode_depth

    cam = next(c for c in spec["cameras"] if c["index"] == frame.camera_index)
    K, R, t = camera_arrays(cam)
    return {"scene_id": spec["scene_id"], "scene_index": spec["scene_index"],
            "camera_index": cam["index"], "camera_kind": cam["kind"],
            "width": cam["width"], "height": cam["height"], "cam_K": K.ravel().tolist(),
            "cam_R_w2c": R.ravel().tolist(), "cam_t_w2c": t.tolist(),
            "rgb": encode_array(frame.rgb), "depth": encode_depth(frame.depth, depth_scale_mm),
            "depth_scale_mm": depth_scale_mm,
            "instance": encode_array(frame.instance.astype(np.uint16), up=False)}


def thumbnail(rgb: np.ndarray) -> bytes:
    """A frame at half size, PNG (what the QA report draws boxes on)."""
    import cv2

    from ..store.images import encode_png

    small = cv2.resize(rgb, (rgb.shape[1] // 2, rgb.shape[0] // 2), interpolation=cv2.INTER_AREA)
    return encode_png(cv2.cvtColor(small, cv2.COLOR_RGB2BGR), level=6)


def scene_row(spec: SceneSpec, n_samples: int, skipped: int, render_s: float,
              crop_s: float, thumb: bytes = b"") -> dict:
    """The scenes-table row of a scene (schema.SCENE_COLUMNS)."""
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
            "crop_s": round(crop_s, 3), "thumbnail": thumb}


def clean_sys_path() -> None:
    """Spawned workers inherit the parent's sys.path; if the parent had imported bpy, that
    holds Blender's script folders, whose pure-Python `bpy` would shadow the real module."""
    sys.path[:] = [p for p in sys.path
                   if not (f"{os.sep}scripts{os.sep}" in p and "blender" in p.lower()
                           or f"bpy{os.sep}" in p and f"{os.sep}scripts" in p)]
