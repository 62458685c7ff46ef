"""Depth views of each model from the discretised viewing sphere (the paper's input format).

For view j (model-to-camera rotation R_j, direction d_j) a pinhole camera at distance
D = 3 r from the model origin (r = largest vertex distance from the origin) looks at the
origin with a square S x S image whose field of view just holds the bounding sphere
(f = 0.95 * (S / 2) / tan(asin(r / D))). Ray casting uses Embree (embreex): exact z-depth
along the optical axis, no anti-aliasing. The 4 rolls of a direction are the roll-0 image
rotated by multiples of 90 degrees (square image, centred principal point), so only the
directions are ray cast.

Normalisation per image: hit pixels map to [EPS, 1] with the nearest point at 1 and the
farthest at EPS; missing depth is 0.  depth_m = max - (n - EPS) / (1 - EPS) * (max - min).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np

from ..posemath import views

log = logging.getLogger(__name__)

EPS = 0.1
DISTANCE_FACTOR = 3.0


def camera_setup(vertices: np.ndarray, size: int) -> tuple[float, float]:
    """(distance D, focal f in pixels) for a model's vertices."""
    r = float(np.linalg.norm(vertices, axis=1).max())
    D = DISTANCE_FACTOR * r
    f = 0.95 * (size / 2.0) / math.tan(math.asin(r / D))
    return D, f


class Caster:
    """Embree scene of one mesh (float32), first-hit distances for ray batches."""

    def __init__(self, vertices: np.ndarray, faces: np.ndarray):
        from embreex import rtcore_scene as rtcs
        from embreex.mesh_construction import TriangleMesh

        self.scene = rtcs.EmbreeScene()
        tris = np.asarray(vertices, dtype=np.float32)[np.asarray(faces)]
        TriangleMesh(self.scene, tris)

    def distances(self, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        return self.hits(origins, dirs)[0]

    def hits(self, origins: np.ndarray, dirs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance along each ray, inf where none; the triangle hit, -1 where none)."""
        res = self.scene.run(origins.astype(np.float32), dirs.astype(np.float32), output=1)
        t = np.asarray(res["tfar"], dtype=np.float64)
        hit = np.asarray(res["geomID"]) >= 0
        return np.where(hit, t, np.inf), np.where(hit, np.asarray(res["primID"]), -1)


def render_direction(caster: Caster, direction: np.ndarray, D: float, f: float, size: int
                     ) -> np.ndarray:
    """(S, S) metric z-depth of the roll-0 view from `direction`, inf where nothing is hit."""
    R = views.look_at_origin(direction)
    c = (size - 1) / 2.0
    u, v = np.meshgrid(np.arange(size), np.arange(size))
    d_cam = np.stack([(u - c) / f, (v - c) / f, np.ones_like(u, dtype=np.float64)], axis=-1)
    d_cam = d_cam.reshape(-1, 3)
    n = np.linalg.norm(d_cam, axis=1, keepdims=True)
    d_unit = d_cam / n
    dirs = d_unit @ R  # camera -> model frame: R^T d
    origin = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction) * D
    t = caster.distances(np.broadcast_to(origin, dirs.shape), dirs)
    z = t * d_unit[:, 2]
    return z.reshape(size, size)


def roll_image(img: np.ndarray, k: int) -> np.ndarray:
    """The image of roll k from the roll-0 image: R_k = Rz(k * 90 deg) @ R_0."""
    return np.rot90(img, -k)


def normalise(z: np.ndarray) -> tuple[np.ndarray, float, float]:
    hit = np.isfinite(z)
    if not hit.any():
        return np.zeros(z.shape, np.float32), 0.0, 0.0
    lo, hi = float(z[hit].min()), float(z[hit].max())
    span = max(hi - lo, 1e-12)
    n = np.where(hit, EPS + (1.0 - EPS) * (hi - np.where(hit, z, hi)) / span, 0.0)
    return n.astype(np.float32), lo, hi


def denormalise(n: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Metric depth from a normalised view (0 stays 0)."""
    n = np.asarray(n, dtype=np.float64)
    return np.where(n > 0, hi - (n - EPS) / (1.0 - EPS) * (hi - lo), 0.0)


def depth_views(vertices: np.ndarray, faces: np.ndarray, n_views: int, size: int) -> dict:
    """Normalised depth maps (N, S, S) float32 with per-view metric min / max."""
    caster = Caster(vertices, faces)
    D, f = camera_setup(vertices, size)
    dirs = views.directions(n_views)
    out = np.zeros((n_views, size, size), np.float32)
    lo = np.zeros(n_views)
    hi = np.zeros(n_views)
    for i, d in enumerate(dirs):
        z = render_direction(caster, d, D, f, size)
        n, a, b = normalise(z)
        for k in range(views.N_ROLLS):
            j = i * views.N_ROLLS + k
            out[j] = roll_image(n, k)
            lo[j], hi[j] = a, b
    return {"depth": out, "depth_min_m": lo, "depth_max_m": hi, "distance_m": D, "focal_px": f}


def _views_to_write(out: Path, records: list, size: int, images: str,
                    recorded: dict | None) -> list:
    """(record, views key) of each model whose depth views file is missing, of another key
    or size, or not the bytes the plan `recorded` (a warning names it: written again)."""
    from ..store import paths
    from ..store.assets import StatCache, matches

    stats = StatCache(out)

    def written(r) -> bool:  # the file the plan recorded, where it recorded one
        rel = f"{paths.DEPTH_VIEWS}/{r.model_id}.parquet"
        want = (recorded or {}).get(rel)
        if want is None or matches(out, rel, want.get("sha256", ""), stats):
            return True
        log.warning("%s: its bytes are not those recorded when it was written (changed after "
                    "the build): written again", out / rel)
        return False

    keyed = [(r, views_key(r, size, images)) for r in records]
    todo = [(r, key) for r, key in keyed
            if not (_current(paths.depth_view_path(out, r.model_id), key, size) and written(r))]
    stats.save()
    return todo


def write_depth_views(out: Path, records: list, size: int, progress: bool = True,
                      workers: int | None = None, timeout_s: float | None = None,
                      images: str = "sga1", recorded: dict | None = None) -> dict[str, str]:
    """OUT/depth_views/<model_id>.parquet for every record that has none yet (or one whose
    bytes are not those `recorded`, the plan's "assets", holds), one model a job
    in the supervised worker pool (`workers`, default one per core): a model whose worker
    crashes, runs out of memory or passes `timeout_s` costs that model alone. Each file is a
    function of its mesh alone, so any number of workers writes the same bytes; `images`
    (output.images) stores each view SGA1 or as a PNG Image cell. Returns {model_id: why}
    for the models that failed."""
    import os

    from tqdm import tqdm

    from ..workers import Failure, run_isolated

    todo = _views_to_write(out, records, size, images, recorded)
    if not todo:
        return {}
    jobs = [(str(out), r.model_id, r.mesh_path, int(size), key, images) for r, key in todo]
    workers = max(1, min(workers or os.cpu_count() or 1, len(jobs)))
    failed: dict[str, str] = {}
    bar = tqdm(total=len(jobs), desc="depth views", unit="model", disable=not progress,
               leave=False)
    try:
        for k, res in run_isolated(write_model_views, jobs, workers=workers, timeout_s=timeout_s,
                                   retries=1):
            if isinstance(res, Failure):
                failed[todo[k][0].model_id] = f"its depth views failed: {res.reason}"
            bar.update(1)
    finally:
        bar.close()
    return failed


# v2: roll 0 of each direction only, "Up"-filtered (0.14 MB a model against 0.57 on the demo
# parts at 128 px, benchmarks/catalog/bench_depth_view_bytes.py: the reader rotates it into the other
# rolls, exactly the arrays v1 stored); v1: every view
VIEWS_VERSION = "v2"  # raise it when the files hold other values from the same mesh


def expand_rolls(rows: list[dict], n_views: int) -> list[tuple[int, dict, int]]:
    """[(view_index, row, roll k)] of every view of a sphere: a file of every view gives each
    row as it is (k 0); a file of roll-0 rows (views_key version v2 on) gives each row N_ROLLS
    times, view i * N_ROLLS + k being its image rotated by `roll_image(., k)`."""
    if len(rows) == n_views:
        return [(r["view_index"], r, 0) for r in rows]
    return [(r["view_index"] + k, r, k) for r in rows for k in range(views.N_ROLLS)]


def views_key(rec, size: int, images: str = "sga1") -> str:
    """What a model's depth views file is a function of: its catalog fingerprint (mesh path,
    scale, frame, ...) but its obj_id (given at the merge, after a cluster ingest's chunks
    wrote the views: pipeline/jobs/chunks.py), its face count, the view size, VIEWS_VERSION and,
    for PNG cells, the encoding."""
    import dataclasses

    from ..store.built_from import model_fingerprint

    geometry = {**dataclasses.asdict(rec), "obj_id": None}
    return rekeyed(f"{model_fingerprint(geometry)}/{rec.n_faces_render}/"
                   f"{int(size)}/{EPS}/{DISTANCE_FACTOR}/{VIEWS_VERSION}", images)


def rekeyed(key: str, images: str) -> str:
    """A views_key for the encoding `images`: PNG cells add "/png" (SGA1, the default, adds
    nothing, so the default's keys are those written before output.images existed)."""
    return key.removesuffix("/png") + ("/png" if images == "png" else "")


def _current(path: Path, key: str, size: int) -> bool:
    """Whether `path` holds the depth views of `key` (views_key): its footer's key, or for a
    file written before the key existed, its views' size (read from the first one's header)."""
    from ..errors import DamagedFileError
    from ..store import parquet
    from ..store.images import DECODE_ERRORS, decode_unit_depth

    if not path.exists():
        return False
    try:
        written = parquet.file_info(path)["metadata"].get("views_key")
        if written is not None:
            return written == key
        first = parquet.read_rows(path, [0])[0]["depth"]
        return decode_unit_depth(first).shape == (size, size)
    except (DamagedFileError, OSError, *DECODE_ERRORS):  # damaged: written again
        return False


def write_model_views(job: tuple[str, str, str, int, str, str]) -> str:
    """One model's depth views file (a worker's job: OUT, model id, mesh path, size, key,
    image encoding)."""
    import trimesh

    from ..store import images as codec
    from ..store import paths

    out, model_id, mesh_path, size, key = Path(job[0]), job[1], job[2], job[3], job[4]
    mesh = trimesh.load(out / mesh_path, process=False)
    rows = []
    for n in views.SUPPORTED:
        dv = depth_views(mesh.vertices, mesh.faces, n, size)
        for j in range(0, n, views.N_ROLLS):  # roll 0 of each direction (expand_rolls)
            rows.append({"model_id": model_id, "n_views": n, "view_index": j,
                         "depth": codec.encode_cell("depth", codec.unit_to_uint16(dv["depth"][j]),
                                                    job[5], up=True),
                         "depth_min_m": float(dv["depth_min_m"][j]),
                         "depth_max_m": float(dv["depth_max_m"][j]),
                         "distance_m": float(dv["distance_m"]),
                         "focal_px": float(dv["focal_px"])})
    write_views_file(paths.depth_view_path(out, model_id), rows, key, job[5])
    return model_id


def write_views_file(path: Path, rows: list[dict], key: str, images: str) -> None:
    """A model's depth views file as the catalog writes it (atomically): its columns under
    output.images, its views_key in the footer, the `huggingface` features under png.
    `scenegen convert` writes through this too."""
    import json

    from ..store import parquet, schema

    columns = schema.depth_view_columns(images)
    parquet.write(path, rows, schema=parquet.schema(columns), metadata={"views_key": key},
                  other_metadata={"huggingface": json.dumps(schema.hf_features(columns))}
                  if images == "png" else None)
