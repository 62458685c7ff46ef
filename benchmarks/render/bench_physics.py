"""Settling 10-object scenes of the demo models: wall time per scene.

    .venv/bin/python benchmarks/render/bench_physics.py [--scenes 100] [--json FILE]

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import demo_parts, parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=100)
    args = ap.parse_args(argv)
    import numpy as np

    from scenegen import scene
    from scenegen.config import Config

    cfg = Config()
    cfg.scene.objects_min = cfg.scene.objects_max = 10
    demo = demo_parts(cfg)
    walls, restarts, limits, failed, sim = [], 0, 0, 0, []
    for i in range(args.scenes):
        spec = scene.sample_scene(cfg, demo.ok, 0, i)
        with timer() as t:
            s = scene.settle_scene(spec, demo.models, demo.out, cfg)
        walls.append(t())
        restarts += s["physics"]["restarts"]
        limits += s["physics"]["time_limit_hits"]
        failed += s["status"] != "ok"
        sim.append(s["physics"]["sim_time_s"])
    w = np.array(walls)
    figures = {"scenes": args.scenes, "wall_median_s": float(np.median(w)),
               "wall_p90_s": float(np.quantile(w, 0.9)), "wall_max_s": float(w.max()),
               "sim_time_to_rest_median_s": float(np.median(sim)), "restarts": restarts,
               "time_limit_hits": limits, "failed_scenes": int(failed)}
    print(f"{args.scenes} scenes of 10 objects: wall median {np.median(w):.3f} s, "
          f"p90 {np.quantile(w, 0.9):.3f} s, worst {w.max():.3f} s; simulated time to rest "
          f"median {np.median(sim):.2f} s; restarts {restarts}, time-limit hits {limits}, "
          f"failed scenes {failed}")
    return report(figures, args.json)


if __name__ == "__main__":
    main()
