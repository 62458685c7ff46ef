"""Object-coordinate and normal maps of a crop (output.object_coords): for each pixel of the
crop's visible mask, the ray through its centre (integer coordinates, crop_K) is cast on the
model's render mesh in the model frame (Embree, as the depth views are); the first hit is the
surface the pixel shows (the pixel is visible, so nothing else is in front), its point the
pixel's XYZ and its triangle's outward normal the pixel's normal. A mask pixel whose centre
ray misses the mesh (a silhouette pixel of a crop resampled from its frame) gets none.

Stored as 16-bit integers (schema.COORD_COLUMNS), 0 = no hit:
    xyz:     value = round((p - lo) / step) + 1, lo the mesh's box minimum, step its longest
             side / 65534 (a 20 mm part: 0.3 um; a 1 m one: 15 um)
    normals: value = round((n + 1) * 32767) + 1 (3e-5 of a unit)
"""

from __future__ import annotations

import numpy as np

from ..store import images as codec
from .depth_views import Caster


class CoordMaps:
    """One Embree scene per model (built on first use), shared by a shard's crops."""

    def __init__(self, meshes: dict[str, tuple[np.ndarray, np.ndarray]]):
        self.meshes = meshes
        self._casters: dict[str, tuple[Caster, np.ndarray, np.ndarray, float]] = {}

    def _model(self, model_id: str):
        hit = self._casters.get(model_id)
        if hit is None:
            v, f = self.meshes[model_id]
            v, f = np.asarray(v, np.float64), np.asarray(f, np.int64)
            n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
            n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-30)
            lo = v.min(axis=0)
            step = max(float((v.max(axis=0) - lo).max()) / 65534.0, 1e-12)
            hit = (Caster(v, f), n, lo, step)
            self._casters[model_id] = hit
        return hit

    def cells(self, model_id: str, R: np.ndarray, t: np.ndarray, crop_K: np.ndarray,
              mask: np.ndarray) -> dict:
        """The crop row's xyz, xyz_lo_m, xyz_step_m and normals cells."""
        caster, normals, lo, step = self._model(model_id)
        xyz, nrm = maps(caster, normals, R, t, crop_K, mask)
        hit = ~np.isnan(xyz[..., 0])
        q = np.zeros(xyz.shape, np.uint16)
        q[hit] = np.clip(np.rint((xyz[hit] - lo) / step) + 1, 1, 65535).astype(np.uint16)
        qn = np.zeros(xyz.shape, np.uint16)
        qn[hit] = np.clip(np.rint((nrm[hit] + 1.0) * 32767.0) + 1, 1, 65535).astype(np.uint16)
        return {"xyz": codec.encode_array(q, up=False), "xyz_lo_m": lo.tolist(),
                "xyz_step_m": step, "normals": codec.encode_array(qn, up=False)}


def maps(caster: Caster, normals: np.ndarray, R: np.ndarray, t: np.ndarray, K: np.ndarray,
         mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((S, S, 3) model-frame points, NaN where none; (S, S, 3) unit normals, 0 where none)
    of the mask's pixels, for the model-to-camera pose (R, t) and intrinsics K."""
    h, w = mask.shape
    xyz = np.full((h, w, 3), np.nan)
    nrm = np.zeros((h, w, 3))
    vv, uu = np.nonzero(mask)
    if not len(uu):
        return xyz, nrm
    d_cam = np.linalg.solve(K, np.stack([uu, vv, np.ones_like(uu)]).astype(np.float64)).T
    d = d_cam @ R  # R^T d in the model frame
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    origin = -R.T @ t
    dist, prim = caster.hits(np.broadcast_to(origin, d.shape), d)
    ok = np.isfinite(dist)
    xyz[vv[ok], uu[ok]] = origin + dist[ok, None] * d[ok]
    nrm[vv[ok], uu[ok]] = normals[prim[ok]]
    return xyz, nrm
