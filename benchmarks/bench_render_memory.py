"""Renderer memory over many scenes in one process (RSS after each scene), preview frames.

    .venv/bin/python benchmarks/bench_render_memory.py [N_SCENES]
"""

import sys
import tempfile
import time

from scenegen import catalog, scene
from scenegen.config import Config
from scenegen.render.blender import BlenderRenderer


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS"):
                return int(line.split()[1]) / 1024
    return 0.0


n = int(sys.argv[1]) if len(sys.argv) > 1 else 50
cfg = Config()
cfg.render.preset = "preview"
cfg.render.width, cfg.render.height, cfg.render.spp = 160, 120, 4
cfg.cameras.n_oblique, cfg.cameras.n_overhead = 3, 1
out = tempfile.mkdtemp()
res = catalog.ingest(catalog.DEMO_DIR, out, cfg.catalog, labels=catalog.DEMO_LABELS,
                     progress=False)
models = {r.model_id: r for r in res.ok}
paths = {r.model_id: f"{out}/{r.mesh_path}" for r in res.ok}
r = BlenderRenderer(cfg.render.resolved())
rss = []
t = time.perf_counter()
for i in range(n):
    spec = scene.settle_scene(scene.sample_scene(cfg, res.ok, 0, i), models, out, cfg)
    if spec["status"] == "ok":
        r.render_scene(spec, paths)
    rss.append(rss_mib())
print(f"{n} scenes ({len(spec['cameras'])} cameras each, 160x120) in {time.perf_counter() - t:.1f} s; "
      f"RSS after scene 1: {rss[0]:.0f} MiB, 10: {rss[min(9, n - 1)]:.0f} MiB, "
      f"last: {rss[-1]:.0f} MiB, max: {max(rss):.0f} MiB")
