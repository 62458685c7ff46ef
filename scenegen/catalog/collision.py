"""Collision shapes for PyBullet: the convex hull, or a V-HACD convex decomposition.

V-HACD itself is pybullet's (scenegen.bullet, the only module that imports pybullet).
"""

from __future__ import annotations

from pathlib import Path

import trimesh

from ..config import CatalogConfig


def build_collision(mesh: trimesh.Trimesh, out_path: Path, cfg: CatalogConfig) -> tuple[int, str]:
    """Write the collision shape (OBJ, one object per convex part): (part count, note)."""
    hull = mesh.convex_hull
    ratio = abs(mesh.volume) / hull.volume if mesh.is_watertight and hull.volume > 0 else 0.0
    if ratio >= cfg.convex_ratio:
        hull.export(out_path)
        return 1, ""
    from ..bullet import convex_decomposition

    return convex_decomposition(mesh, out_path, resolution=cfg.vhacd_resolution,
                                depth=cfg.vhacd_depth, timeout_s=cfg.vhacd_timeout_s)
