"""Normalising a loaded mesh: clean it, centre it, scale it, decimate it; its diameter.

Pure functions of (mesh, catalog config): the same input gives the same output mesh.
"""

from __future__ import annotations

import numpy as np
import trimesh

from ..config import SCALE_POLICIES, CatalogConfig
from ..errors import ConfigError, GeometryError


def normalise(mesh: trimesh.Trimesh, cfg: CatalogConfig) -> tuple[trimesh.Trimesh, list[str], int]:
    """Clean, centre and scale a mesh in metres; returns (mesh, notes, source face count)."""
    notes: list[str] = []
    n_source = len(mesh.faces)
    m = _cleaned(mesh, notes)
    ext = m.extents
    if ext.max() <= 0 or ext.min() < 1e-6 * ext.max():
        axis = "XYZ"[int(np.argmin(ext))]
        raise GeometryError(f"zero extent along {axis} (flat or degenerate geometry; "
                                 f"a solid model is needed)")
    try:
        hull_vol = m.convex_hull.volume
    except (RuntimeError, ValueError, IndexError):  # qhull's QhullError (a RuntimeError) on
        hull_vol = 0.0  # coplanar or too few points
    if hull_vol <= 1e-12 * ext.max() ** 3:
        raise GeometryError("zero volume (all points coplanar)")
    if len(m.faces) > cfg.face_budget:
        m = decimate(m, cfg.face_budget)
        notes.append(f"decimated {n_source} -> {len(m.faces)} faces for rendering")
    trimesh.repair.fix_winding(m)
    if m.is_watertight and m.volume < 0:
        m.invert()
    centre = m.bounds.mean(axis=0)
    m.apply_translation(-centre)
    to_model = np.eye(4)
    to_model[:3, 3] = -centre
    m.metadata["to_model"] = to_model
    scale_to_policy(m, cfg)
    return m, notes, n_source


def _cleaned(mesh: trimesh.Trimesh, notes: list[str]) -> trimesh.Trimesh:
    """The mesh without non-finite vertices (and their faces), degenerate or duplicate
    faces and unreferenced vertices, what was dropped said in `notes`; GeometryError where
    nothing is left."""
    v = np.asarray(mesh.vertices, dtype=np.float64)
    f = np.asarray(mesh.faces, dtype=np.int64)
    finite = np.isfinite(v).all(axis=1)
    if not finite.all():
        bad_faces = ~finite[f].all(axis=1)
        if finite.sum() < 3 or bad_faces.all():
            raise GeometryError("every vertex has NaN or infinite coordinates")
        f = f[~bad_faces]
        v = np.where(finite[:, None], v, 0.0)
        notes.append(f"repaired: dropped {int((~finite).sum())} non-finite vertices and "
                     f"{int(bad_faces.sum())} faces using them")
    m = trimesh.Trimesh(v, f, process=False)
    m.remove_unreferenced_vertices()
    n_before = len(m.faces)
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.update_faces(m.unique_faces())
    m.remove_unreferenced_vertices()
    if len(m.faces) == 0:
        raise GeometryError("no faces left after removing degenerate ones")
    if n_before - len(m.faces) > 0:
        notes.append(f"dropped {n_before - len(m.faces)} degenerate or duplicate faces")
    return m


def scale_to_policy(m: trimesh.Trimesh, cfg: CatalogConfig) -> float:
    """Scale a mesh in place by the catalog's scale policy; updates metadata to_model/scale."""
    diag = float(np.linalg.norm(m.extents))
    if cfg.scale_policy == "fit":
        scale = cfg.target_diagonal_m / diag
    elif cfg.scale_policy == "shrink":
        scale = min(1.0, cfg.max_diagonal_m / diag)
    elif cfg.scale_policy == "none":
        if diag >= cfg.max_diagonal_m:
            raise GeometryError(f"bounding-box diagonal {diag:.3f} m exceeds "
                                f"{cfg.max_diagonal_m} m with scale_policy 'none' (wrong "
                                f"--units?)")
        scale = 1.0
    else:
        raise ConfigError(f"catalog.scale_policy: unknown policy {cfg.scale_policy!r} "
                          f"(choose one of {', '.join(SCALE_POLICIES)})")
    m.apply_scale(scale)
    S = np.diag([scale, scale, scale, 1.0])
    m.metadata["to_model"] = S @ m.metadata.get("to_model", np.eye(4))
    m.metadata["scale"] = m.metadata.get("scale", 1.0) * scale
    return scale


def realign(m: trimesh.Trimesh, transform: np.ndarray, cfg: CatalogConfig) -> None:
    """Re-express a normalised mesh in another frame (4x4, rigid), then re-apply the scale
    policy to its new bounding box; metadata to_model follows."""
    to_model = np.asarray(transform, dtype=np.float64) @ m.metadata.get("to_model", np.eye(4))
    scale = m.metadata.get("scale", 1.0)
    m.apply_transform(transform)
    m.metadata["to_model"], m.metadata["scale"] = to_model, scale
    scale_to_policy(m, cfg)


def decimate(mesh: trimesh.Trimesh, face_budget: int) -> trimesh.Trimesh:
    """Quadric edge-collapse decimation (fast-simplification) down to the face budget."""
    import fast_simplification

    target = 1.0 - face_budget / len(mesh.faces)
    v, f = fast_simplification.simplify(np.asarray(mesh.vertices, dtype=np.float32),
                                        np.asarray(mesh.faces, dtype=np.int32),
                                        target_reduction=min(max(target, 0.0), 0.999))
    out = trimesh.Trimesh(v.astype(np.float64), f, process=True)
    out.update_faces(out.nondegenerate_faces())
    return out


def diameter(mesh: trimesh.Trimesh, exact_limit: int = 3000) -> float:
    """Largest distance between two vertices (attained on the convex hull's vertices).

    Exact for hulls of up to `exact_limit` vertices. Beyond, the candidates are the extreme
    hull vertices along 2,000 evenly spread directions (relative error under 1e-3), because
    all pairs of a 100k-vertex hull would take minutes.
    """
    pts = np.asarray(mesh.convex_hull.vertices)
    if len(pts) > exact_limit:
        k = np.arange(2000) + 0.5
        phi, theta = np.arccos(1 - 2 * k / 2000), np.pi * (1 + 5 ** 0.5) * k
        dirs = np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)
        proj = pts @ dirs.T
        pts = pts[np.unique(np.concatenate([proj.argmax(0), proj.argmin(0)]))]
    best = 0.0
    for i in range(0, len(pts), 1024):
        d = np.linalg.norm(pts[i:i + 1024, None, :] - pts[None, :, :], axis=2)
        best = max(best, float(d.max()))
    return best
