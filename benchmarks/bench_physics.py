"""Settling 10-object scenes of the demo models: wall time per scene over 100 scenes.

    .venv/bin/python benchmarks/bench_physics.py [N_SCENES]
"""

import sys
import tempfile
import time

import numpy as np

from scenegen import catalog, scene
from scenegen.config import Config

n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
cfg = Config()
cfg.scene.objects_min = cfg.scene.objects_max = 10
out = tempfile.mkdtemp()
res = catalog.ingest(catalog.DEMO_DIR, out, cfg.catalog, labels=catalog.DEMO_LABELS,
                     progress=False)
models = {r.model_id: r for r in res.ok}
walls, restarts, limits, failed, sim = [], 0, 0, 0, []
for i in range(n):
    spec = scene.sample_scene(cfg, res.ok, 0, i)
    t = time.perf_counter()
    s = scene.settle_scene(spec, models, out, cfg)
    walls.append(time.perf_counter() - t)
    restarts += s["physics"]["restarts"]
    limits += s["physics"]["time_limit_hits"]
    failed += s["status"] != "ok"
    sim.append(s["physics"]["sim_time_s"])
w = np.array(walls)
print(f"{n} scenes of 10 objects: wall median {np.median(w):.3f} s, p90 {np.quantile(w, 0.9):.3f} s, "
      f"worst {w.max():.3f} s; simulated time to rest median {np.median(sim):.2f} s; "
      f"restarts {restarts}, time-limit hits {limits}, failed scenes {failed}")
