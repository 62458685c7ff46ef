"""Depth views: seconds per model for 80 and 168 views at 128 x 128 (Embree ray casting).

    .venv/bin/python benchmarks/bench_depth_views.py
"""

import time

import trimesh

from scenegen import catalog
from scenegen.crops import depth_views
from scenegen.config import CatalogConfig

for name in ("hex_nut", "t_fitting", "flanged_bushing"):
    m, _, _ = catalog.normalise(trimesh.load(catalog.DEMO_DIR / f"{name}.ply"), CatalogConfig())
    for n in (80, 168):
        t = time.perf_counter()
        depth_views.depth_views(m.vertices, m.faces, n, 128)
        print(f"{name} ({len(m.faces)} faces) N={n}: {time.perf_counter() - t:.3f} s")
big = trimesh.creation.icosphere(subdivisions=7)  # 327,680 faces
t = time.perf_counter()
depth_views.depth_views(big.vertices * 0.1, big.faces, 168, 128)
print(f"icosphere ({len(big.faces)} faces) N=168: {time.perf_counter() - t:.3f} s")
