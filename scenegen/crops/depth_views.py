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

import hashlib
import io
import math
from pathlib import Path

import numpy as np

from ..posemath import views
from ..store.manifest import atomic_write_bytes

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
        res = self.scene.run(origins.astype(np.float32), dirs.astype(np.float32), output=1)
        t = np.asarray(res["tfar"], dtype=np.float64)
        hit = np.asarray(res["geomID"]) >= 0
        return np.where(hit, t, np.inf)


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


def cached_depth_views(vertices: np.ndarray, faces: np.ndarray, n_views: int, size: int,
                       cache_dir: str | Path) -> dict:
    """`depth_views`, cached by mesh content and view-sphere parameters."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    h.update(f"{n_views}/{size}/{EPS}/{DISTANCE_FACTOR}/v1".encode())
    path = Path(cache_dir) / f"{h.hexdigest()[:24]}.npz"
    if path.exists():
        with np.load(path) as z:
            return {k: (z[k] if z[k].ndim else float(z[k])) for k in z.files}
    res = depth_views(vertices, faces, n_views, size)
    path.parent.mkdir(parents=True, exist_ok=True)
    buf = io.BytesIO()  # whole in memory, then one atomic write (a full disk leaves nothing)
    np.savez(buf, **res)
    atomic_write_bytes(path, buf.getvalue())
    return res


def write_depth_views(out: Path, records: list, size: int, progress: bool = True) -> None:
    """OUT/depth_views/<model_id>.parquet for every record that has none yet."""
    import trimesh
    from tqdm import tqdm

    from ..store import parquet, paths, schema
    from ..store.images import encode_unit_depth

    arrow_schema = parquet.schema(schema.DEPTH_VIEW_COLUMNS)
    for rec in tqdm(records, desc="depth views", unit="model", disable=not progress, leave=False):
        path = paths.depth_view_path(out, rec.model_id)
        if path.exists():
            continue
        mesh = trimesh.load(out / rec.mesh_path, process=False)
        rows = []
        for n in views.SUPPORTED:
            dv = cached_depth_views(mesh.vertices, mesh.faces, n, size,
                                    out / "cache" / "depth_views")
            for j in range(n):
                rows.append({"model_id": rec.model_id, "n_views": n, "view_index": j,
                             "depth": encode_unit_depth(dv["depth"][j]),
                             "depth_min_m": float(dv["depth_min_m"][j]),
                             "depth_max_m": float(dv["depth_max_m"][j]),
                             "distance_m": float(dv["distance_m"]),
                             "focal_px": float(dv["focal_px"])})
        parquet.write(path, rows, schema=arrow_schema)
