"""Settling a sampled scene on the table with PyBullet, and the paper's restart rule.

`settle_scene` places the objects (`sample.place`), lets physics settle them, checks the
result (on the table, above its top, no interpenetration) and restarts with a fresh placement
when it is invalid, up to `physics.max_restarts` times.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

from ..catalog.records import ModelRecord
from ..config import TABLE_HALF_M as TABLE_HALF
from ..config import Config
from ..posemath.rotations import quat_to_matrix
from .sample import bounding_radius, place, place_distractors
from .spec import SceneSpec


def settle_scene(spec: SceneSpec, models: dict[str, ModelRecord], catalog_dir: str | Path,
                 cfg: Config, first_placement: tuple | None = None) -> SceneSpec:
    """Fill in settled world poses and physics statistics; restart on an invalid result.

    `first_placement` (kept indices, positions, quaternions) replaces the first sampled
    placement, to test the restart rule.
    """
    from .physics import simulate

    catalog_dir = Path(catalog_dir)
    t0 = time.perf_counter()
    bodies = _part_bodies(spec, models, catalog_dir, cfg)
    stats = {"restarts": 0, "time_limit_hits": 0, "sim_time_s": 0.0, "steps": 0,
             "wall_s": 0.0, "dropped": 0, "restart_reasons": [], "max_penetration_m": 0.0}
    spec = json.loads(json.dumps(spec))
    extra = _distractor_bodies(spec, catalog_dir, cfg)
    for attempt in range(cfg.physics.max_restarts + 1):
        kept, objs, dk, pos, quats = _placed(spec, models, cfg, attempt, first_placement, extra)
        if not kept:
            reason = "no object could be placed on the table"
            break
        res = simulate([bodies[o["model_id"]] for o in objs] + [extra[k] for k in dk], pos, quats,
                       cfg.physics)
        _count_run(stats, res)
        reason = _invalid(res, objs, models, catalog_dir, cfg)
        if reason is None:
            stats["dropped"] = len(spec["objects"]) - len(kept)
            _accept(spec, objs, dk, res, cfg)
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


def _count_run(stats: dict, res) -> None:
    """A simulation's time, steps, time-limit hit and deepest penetration into `stats`."""
    stats["sim_time_s"] = round(res.sim_time_s, 6)
    stats["steps"] = res.steps
    stats["time_limit_hits"] += int(res.hit_time_limit)
    stats["max_penetration_m"] = round(res.max_penetration_m, 6)


def _placed(spec: SceneSpec, models: dict[str, ModelRecord], cfg: Config, attempt: int,
            first_placement: tuple | None, extra: list) -> tuple:
    """(kept part indices, their objects, kept distractor indices, positions, quaternions)
    of an attempt's placement: the parts', then the distractors' around them."""
    if attempt == 0 and first_placement is not None:
        kept, pos, quats = first_placement
    else:
        kept, pos, quats = place(spec, models, cfg, attempt)
    if not kept:
        return kept, [], [], pos, quats
    objs = [spec["objects"][i] for i in kept]
    dk = []
    if extra:
        taken = [(np.asarray(p_), bounding_radius(models[o["model_id"]]))
                 for o, p_ in zip(objs, pos)]
        dk, dpos, dquats = place_distractors(spec, taken, cfg, attempt)
        pos, quats = np.concatenate([pos, dpos]), np.concatenate([quats, dquats])
    return kept, objs, dk, pos, quats


def _part_bodies(spec: SceneSpec, models: dict[str, ModelRecord], catalog_dir: Path,
                 cfg: Config) -> dict:
    """A PyBullet body per model of the spec: its collision hulls, mass from its volume at
    the physics density, and centre of mass."""
    from .physics import Body

    bodies = {}
    for obj in spec["objects"]:
        rec = models[obj["model_id"]]
        if rec.model_id not in bodies:
            bodies[rec.model_id] = Body(collision_path=str(catalog_dir / rec.collision_path),
                                        mass_kg=max(rec.volume_m3 * cfg.physics.density_kg_m3,
                                                    1e-4),
                                        com=_com(catalog_dir, rec))
    return bodies


def _accept(spec: SceneSpec, objs: list, dk: list, res, cfg: Config) -> None:
    """A valid settle into the spec: the kept objects' poses and new instance indices, the
    distractors', status ok."""
    for o, p_, q_ in zip(objs, res.positions, res.quats):
        o["pose"] = {"t": [round(float(v), 9) for v in p_],
                     "q": [round(float(v), 9) for v in q_]}
    spec["objects"] = [dict(o, instance_index=i) for i, o in enumerate(objs)]
    if spec.get("distractors"):  # placed or not, the list becomes the settled ones
        _settle_distractors(spec, dk, res, len(objs), cfg)
    spec["status"], spec["reason"] = "ok", ""


def _distractor_bodies(spec: SceneSpec, root: Path, cfg: Config) -> list:
    """A PyBullet body per distractor of the spec (their shapes written under root)."""
    from . import distractors
    from .physics import Body

    out = []
    for d in spec.get("distractors", []):
        _, coll = distractors.files(d, root)
        out.append(Body(collision_path=str(coll), com=[0.0, 0.0, 0.0],
                        mass_kg=max(distractors.volume(d) * cfg.physics.density_kg_m3, 1e-4)))
    return out


def _settle_distractors(spec: SceneSpec, kept: list[int], res, n_objects: int,
                        cfg: Config) -> None:
    """The settled distractors, each with its pose and an instance index after the objects'
    (its id in the frames); one that left the table or fell through it is left out."""
    from . import distractors

    out = []
    for j, k in enumerate(kept):
        p_, q_ = res.positions[n_objects + j], res.quats[n_objects + j]
        d = spec["distractors"][k]
        if abs(p_[0]) > TABLE_HALF or abs(p_[1]) > TABLE_HALF or \
                p_[2] < -cfg.physics.penetration_tolerance_m:
            continue
        out.append({**d, "key": distractors.key(d), "instance_index": n_objects + len(out),
                    "pose": {"t": [round(float(v), 9) for v in p_],
                             "q": [round(float(v), 9) for v in q_]}})
    spec["distractors"] = out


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
