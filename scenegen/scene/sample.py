"""Drawing a scene spec from (dataset seed, scene index) alone.

`sample_scene` draws everything but the object poses: models, materials, light, cameras, from
one generator seeded with [seed, index]. `place` draws initial poses above the table (a
generator of its own per physics attempt, [seed, index, 1, attempt], so restarts do not shift
the other draws). The same inputs give byte-identical JSON on any machine.
"""

from __future__ import annotations

import numpy as np

from ..appearance import library, look
from ..catalog.records import ModelRecord
from ..config import TABLE_HALF_M as TABLE_HALF
from ..config import Config
from ..posemath.rotations import matrix_to_quat, random_rotations
from . import cameras
from .spec import SceneSpec, scene_id


def sample_scene(cfg: Config, models: list[ModelRecord] | Pool, seed: int, index: int,
                 weights: np.ndarray | None = None) -> SceneSpec:
    """The scene spec (without settled poses) for scene `index` of dataset `seed`; `models`
    the catalog's records, or its usable ids already sorted (a `Pool`: all a draw needs)."""
    pool = isinstance(models, Pool)
    ok = models if pool else usable(models)
    if not ok:
        raise ValueError("no usable models in the catalog: nothing to put in a scene")
    rng = np.random.default_rng([seed, index])
    preset = cfg.render.resolved()
    n = int(rng.integers(cfg.scene.objects_min, cfg.scene.objects_max + 1))
    p = None if weights is None else np.asarray(weights, dtype=np.float64) / np.sum(weights)
    picks = rng.choice(len(ok), size=n, replace=True, p=p)
    lib = library.library()
    objects = []
    for i, k in enumerate(picks):
        mat = lib.objects[int(rng.integers(len(lib.objects)))]
        objects.append({"instance_index": i, "model_id": ok[k] if pool else ok[k].model_id,
                        "material_id": mat["id"], "material_jitter": library.jitter(rng)})
    table = lib.woods[int(rng.integers(len(lib.woods)))]
    light = look.paper_light(cfg, rng)  # drawn by every look: it keeps the later draws in place
    cams = cameras.sample_rig(rng, cfg.cameras, preset.width, preset.height)
    spec = {"scene_id": scene_id(seed, index), "dataset_seed": int(seed),
            "scene_index": int(index), "config_hash": cfg.hash(), "objects": objects,
            "table_material_id": table["id"], "table_jitter": library.jitter(rng),
            "light": light, "cameras": cams, "status": "planned", "reason": "", "physics": {}}
    # the varied factors' draws, from generators of their own: the above is unchanged
    return look.draw(cfg, seed, index, spec).apply(spec)


class Pool(list):
    """The usable model ids sorted by model_id, the order every draw indexes
    (catalog.usable_pool reads them from two columns of models.parquet)."""


_USABLE: list = []  # [models list, its length, its usable models sorted]: the last one asked


def usable(models: list[ModelRecord]) -> list[ModelRecord]:
    """The usable models by model_id, the order every draw indexes. Sorted once per list a
    shard passes for all its scenes (a catalog of 100,000 models took 53 ms a scene to sort
    again, benchmarks/catalog/bench_catalog_scale.py): kept while the same list object, of the same
    length, is passed again."""
    if _USABLE and _USABLE[0] is models and _USABLE[1] == len(models):
        return _USABLE[2]
    ok = sorted((m for m in models if m.status == "ok"), key=lambda m: m.model_id)
    _USABLE[:] = [models, len(models), ok]
    return ok


def place(spec: SceneSpec, models: dict[str, ModelRecord], cfg: Config, attempt: int
          ) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Initial poses above the table without overlaps (bounding spheres), by rejection.

    Returns (kept instance indices, positions (K, 3), quaternions (K, 4)); an object that
    cannot be placed in `placement_tries` draws is left out.
    """
    rng = np.random.default_rng([spec["dataset_seed"], spec["scene_index"], 1, attempt])
    kept, pos, radii = [], [], []
    rots = random_rotations(rng, len(spec["objects"]))
    for obj in spec["objects"]:
        if _spot(rng, bounding_radius(models[obj["model_id"]]), cfg.scene, pos, radii):
            kept.append(obj["instance_index"])
    quats = matrix_to_quat(rots[kept]) if kept else np.zeros((0, 4))
    return kept, np.array(pos).reshape(-1, 3), quats


def place_distractors(spec: SceneSpec, taken: list[tuple[np.ndarray, float]], cfg: Config,
                      attempt: int) -> tuple[list[int], np.ndarray, np.ndarray]:
    """Initial poses of the spec's distractors, as `place` does for its objects and clear of
    them (`taken`: their (centre, radius)), from a generator of their own ([seed, index, 3,
    attempt]): a scene without distractors places exactly as before."""
    from . import distractors

    items = spec.get("distractors", [])
    rng = np.random.default_rng([spec["dataset_seed"], spec["scene_index"], 3, attempt])
    kept, pos, radii = [], [c for c, _ in taken], [r for _, r in taken]
    rots = random_rotations(rng, len(items))
    for k, d in enumerate(items):
        if _spot(rng, distractors.radius(d), cfg.scene, pos, radii):
            kept.append(k)
    quats = matrix_to_quat(rots[kept]) if kept else np.zeros((0, 4))
    return kept, np.array(pos[len(taken):]).reshape(-1, 3), quats


def bounding_radius(rec: ModelRecord) -> float:
    """Half the bounding box's diagonal: the sphere placement keeps clear of the others."""
    return 0.5 * float(np.linalg.norm(rec.extents))


def _spot(rng: np.random.Generator, r: float, sc, pos: list, radii: list) -> bool:
    """Draw the centre of a bounding sphere of radius r above the table, clear of every
    sphere of (pos, radii), up to `placement_tries` times; on success append it to both."""
    h = max(sc.spawn_half_extent_m, 0.0)
    for _ in range(sc.placement_tries):
        xy = rng.uniform(-min(h, TABLE_HALF - r), min(h, TABLE_HALF - r), size=2)
        z = r + rng.uniform(sc.spawn_z_min_m, sc.spawn_z_max_m)
        c = np.array([xy[0], xy[1], z])
        if all(np.linalg.norm(c - q) > r + rq for q, rq in zip(pos, radii)):
            pos.append(c)
            radii.append(r)
            return True
    return False
