"""Scene specs: plain, seeded data from (dataset seed, scene index) alone.

`sample_scene` draws everything but the object poses: models, materials, light, cameras, from
one generator seeded with [seed, index]. `settle_scene` draws initial poses (a generator of
its own per attempt, [seed, index, 1, attempt], so restarts do not shift the other draws),
lets PyBullet settle them, checks the result and restarts on failure (paper's rule). The spec
is JSON; the same inputs give byte-identical JSON on any machine.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from . import cameras, materials
from .catalog import ModelRecord
from .config import TABLE_HALF_M as TABLE_HALF
from .config import Config
from .rotations import matrix_to_quat, quat_to_matrix, random_rotations


def scene_id(seed: int, index: int) -> str:
    return f"s{seed}-{index:06d}"


def sample_scene(cfg: Config, models: list[ModelRecord], seed: int, index: int,
                 weights: np.ndarray | None = None) -> dict:
    """The scene spec (without settled poses) for scene `index` of dataset `seed`."""
    ok = sorted((m for m in models if m.status == "ok"), key=lambda m: m.model_id)
    if not ok:
        raise ValueError("no usable models in the catalog: nothing to put in a scene")
    rng = np.random.default_rng([seed, index])
    preset = cfg.render.resolved()
    n = int(rng.integers(cfg.scene.objects_min, cfg.scene.objects_max + 1))
    p = None if weights is None else np.asarray(weights, dtype=np.float64) / np.sum(weights)
    picks = rng.choice(len(ok), size=n, replace=True, p=p)
    lib = materials.library()
    objects = []
    for i, k in enumerate(picks):
        mat = lib.objects[int(rng.integers(len(lib.objects)))]
        objects.append({"instance_index": i, "model_id": ok[k].model_id,
                        "material_id": mat["id"], "material_jitter": materials.jitter(rng)})
    table = lib.woods[int(rng.integers(len(lib.woods)))]
    lc = cfg.light
    light = {"position": [float(rng.uniform(-lc.xy_range_m, lc.xy_range_m)),
                          float(rng.uniform(-lc.xy_range_m, lc.xy_range_m)),
                          float(rng.uniform(lc.z_min_m, lc.z_max_m))],
             "power_w": float(rng.uniform(lc.power_min_w, lc.power_max_w)),
             "ambient_strength": float(lc.ambient_strength)}
    cams = cameras.sample_rig(rng, cfg.cameras, preset.width, preset.height)
    return {"scene_id": scene_id(seed, index), "dataset_seed": int(seed),
            "scene_index": int(index), "config_hash": cfg.hash(), "objects": objects,
            "table_material_id": table["id"], "table_jitter": materials.jitter(rng),
            "light": light, "cameras": cams, "status": "planned", "reason": "", "physics": {}}


def spec_json(spec: dict) -> str:
    return json.dumps(spec, sort_keys=True, separators=(",", ":"))


def place(spec: dict, models: dict[str, ModelRecord], cfg: Config, attempt: int
          ) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Initial poses above the table without overlaps (bounding spheres), by rejection.

    Returns (kept instance indices, positions (K, 3), quaternions (K, 4)); an object that
    cannot be placed in `placement_tries` draws is left out.
    """
    rng = np.random.default_rng([spec["dataset_seed"], spec["scene_index"], 1, attempt])
    sc = cfg.scene
    kept, pos, radii = [], [], []
    rots = random_rotations(rng, len(spec["objects"]))
    for obj in spec["objects"]:
        r = 0.5 * float(np.linalg.norm(models[obj["model_id"]].extents))
        h = max(sc.spawn_half_extent_m, 0.0)
        for _ in range(sc.placement_tries):
            xy = rng.uniform(-min(h, TABLE_HALF - r), min(h, TABLE_HALF - r), size=2)
            z = r + rng.uniform(sc.spawn_z_min_m, sc.spawn_z_max_m)
            c = np.array([xy[0], xy[1], z])
            if all(np.linalg.norm(c - q) > r + rq for q, rq in zip(pos, radii)):
                kept.append(obj["instance_index"])
                pos.append(c)
                radii.append(r)
                break
    quats = matrix_to_quat(rots[kept]) if kept else np.zeros((0, 4))
    return kept, np.array(pos).reshape(-1, 3), quats


def settle_scene(spec: dict, models: dict[str, ModelRecord], catalog_dir: str | Path,
                 cfg: Config, first_placement: tuple | None = None) -> dict:
    """Fill in settled world poses and physics statistics; restart on an invalid result.

    `first_placement` (kept indices, positions, quaternions) replaces the first sampled
    placement, to test the restart rule.
    """
    from .physics import Body, simulate

    catalog_dir = Path(catalog_dir)
    t0 = time.perf_counter()
    bodies = {}
    for obj in spec["objects"]:
        rec = models[obj["model_id"]]
        if rec.model_id not in bodies:
            bodies[rec.model_id] = Body(collision_path=str(catalog_dir / rec.collision_path),
                                        mass_kg=max(rec.volume_m3 * cfg.physics.density_kg_m3,
                                                    1e-4),
                                        com=_com(catalog_dir, rec))
    stats = {"restarts": 0, "time_limit_hits": 0, "sim_time_s": 0.0, "steps": 0,
             "wall_s": 0.0, "dropped": 0, "restart_reasons": [], "max_penetration_m": 0.0}
    spec = json.loads(json.dumps(spec))
    for attempt in range(cfg.physics.max_restarts + 1):
        if attempt == 0 and first_placement is not None:
            kept, pos, quats = first_placement
        else:
            kept, pos, quats = place(spec, models, cfg, attempt)
        if not kept:
            reason = "no object could be placed on the table"
            break
        objs = [spec["objects"][i] for i in kept]
        res = simulate([bodies[o["model_id"]] for o in objs], pos, quats, cfg.physics)
        stats["sim_time_s"] = round(res.sim_time_s, 6)
        stats["steps"] = res.steps
        stats["time_limit_hits"] += int(res.hit_time_limit)
        stats["max_penetration_m"] = round(res.max_penetration_m, 6)
        reason = _invalid(res, objs, models, catalog_dir, cfg)
        if reason is None:
            stats["dropped"] = len(spec["objects"]) - len(kept)
            for o, p_, q_ in zip(objs, res.positions, res.quats):
                o["pose"] = {"t": [round(float(v), 9) for v in p_],
                             "q": [round(float(v), 9) for v in q_]}
            spec["objects"] = [dict(o, instance_index=i) for i, o in enumerate(objs)]
            spec["status"], spec["reason"] = "ok", ""
            break
        stats["restart_reasons"].append(reason)
        if attempt < cfg.physics.max_restarts:
            stats["restarts"] += 1
    else:
        spec["status"] = "failed"
        spec["reason"] = f"physics: still invalid after {cfg.physics.max_restarts} restarts " \
                         f"({reason})"
    if spec["status"] != "ok" and not spec["reason"]:
        spec["status"], spec["reason"] = "failed", f"physics: {reason}"
    stats["wall_s"] = round(time.perf_counter() - t0, 4)
    spec["physics"] = stats
    return spec


def _invalid(res, objs, models, catalog_dir: Path, cfg: Config) -> str | None:
    tol = cfg.physics.penetration_tolerance_m
    if res.initial_penetrating:
        i, j = res.initial_penetrating[0]
        return f"objects {i} and {j} were placed interpenetrating"
    for o, p_, q_ in zip(objs, res.positions, res.quats):
        if abs(p_[0]) > TABLE_HALF or abs(p_[1]) > TABLE_HALF:
            return f"object {o['instance_index']} ({o['model_id']}) left the table"
        low = (_hull_vertices(catalog_dir, models[o["model_id"]]) @ quat_to_matrix(q_).T)[:, 2]
        if p_[2] + low.min() < -tol:
            return f"object {o['instance_index']} ({o['model_id']}) is below the table top"
    if res.pairs_penetrating:
        i, j = res.pairs_penetrating[0]
        return f"objects {i} and {j} interpenetrate by {res.max_penetration_m * 1000:.1f} mm"
    return None


_SHAPES: dict[str, tuple[np.ndarray, list[float]]] = {}


def _shape(catalog_dir: Path, rec: ModelRecord) -> tuple[np.ndarray, list[float]]:
    """(convex hull vertices, centre of mass) of a catalog render mesh, loaded once."""
    key = str(catalog_dir / rec.mesh_path)
    if key not in _SHAPES:
        import trimesh

        m = trimesh.load(key, process=False)
        hull = m.convex_hull
        com = m.center_mass if m.is_watertight and m.volume > 0 else hull.center_mass
        _SHAPES[key] = (np.asarray(hull.vertices), [float(v) for v in com])
    return _SHAPES[key]


def _hull_vertices(catalog_dir: Path, rec: ModelRecord) -> np.ndarray:
    return _shape(catalog_dir, rec)[0]


def _com(catalog_dir: Path, rec: ModelRecord) -> list[float]:
    return _shape(catalog_dir, rec)[1]


def world_pose(obj: dict) -> tuple[np.ndarray, np.ndarray]:
    """(R_m2w, t_m2w) of a settled object."""
    return quat_to_matrix(np.asarray(obj["pose"]["q"])), np.asarray(obj["pose"]["t"])


def model_to_camera(obj: dict, cam: dict) -> tuple[np.ndarray, np.ndarray]:
    """(cam_R_m2c, cam_t_m2c) of a settled object seen by a camera."""
    R_mw, t_mw = world_pose(obj)
    _, R_wc, t_wc = cameras.camera_arrays(cam)
    return R_wc @ R_mw, R_wc @ t_mw + t_wc
