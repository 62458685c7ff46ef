"""Catalog ingest: cold and warm (cached) times on the demo set and on a folder of 55 files.

    .venv/bin/python benchmarks/bench_ingest.py
"""

import shutil
import tempfile
import time
from pathlib import Path

import trimesh

from scenegen import catalog
from scenegen.config import CatalogConfig


def timed(src, out, manifest=None):
    t = time.perf_counter()
    res = catalog.ingest(src, out, CatalogConfig(), labels=manifest, progress=False)
    return time.perf_counter() - t, res


tmp = Path(tempfile.mkdtemp())
cold, res = timed(catalog.DEMO_DIR, tmp / "demo", catalog.DEMO_LABELS)
warm, res2 = timed(catalog.DEMO_DIR, tmp / "demo", catalog.DEMO_LABELS)
print(f"demo set ({len(res.records)} files): cold {cold:.2f} s, warm {warm:.3f} s "
      f"({res2.cached} cached)")

src = tmp / "many"
src.mkdir()
for i, p in enumerate(sorted(catalog.DEMO_DIR.glob("*.ply"))):  # 11 parts x 5 variants
    m = trimesh.load(p)
    for k in range(5):
        v = m.copy()
        v.apply_scale([1.0 + 0.1 * k, 1.0, 1.0 + 0.05 * k])
        fmt = ("stl", "ply", "obj", "off", "glb")[k]
        v.export(src / f"{p.stem}_{k}.{fmt}")
cold, res = timed(src, tmp / "many_cat")
warm, res2 = timed(src, tmp / "many_cat")
n_ok = len(res.ok)
print(f"folder of {len(res.records)} files (STL/PLY/OBJ/OFF/GLB, {n_ok} ok): cold {cold:.2f} s, "
      f"warm {warm:.3f} s ({res2.cached} cached)")
shutil.rmtree(tmp)
