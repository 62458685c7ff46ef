"""Seconds per frame at a preset on a fixed demo scene (for before/after comparisons).

    .venv/bin/python benchmarks/render/bench_render_cost.py [--preset preview] [--cameras 4] [--json FILE]

Renders scenes 0.. (seed 0) of the demo catalog, each from --cameras cameras after one
warm-up frame, and prints the mean seconds per frame.

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import demo_parts, parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--preset", default="preview")
    ap.add_argument("--cameras", type=int, default=4, help="timed cameras per scene")
    ap.add_argument("--scenes", type=int, default=1, help="scenes 0.. (averages materials)")
    ap.add_argument("--catalog", help="reuse an ingested demo catalog folder")
    args = ap.parse_args(argv)
    import numpy as np

    from scenegen.config import Config
    from scenegen.render.blender import BlenderRenderer

    cfg = Config()
    cfg.render.preset = args.preset
    demo = demo_parts(cfg, args.catalog)
    r = BlenderRenderer(cfg.render.resolved())
    secs = []
    for k in range(args.scenes):
        spec = demo.settled(cfg, k)
        spec["cameras"] = spec["cameras"][: args.cameras + 1]
        r.build(spec, demo.paths)
        r.render_camera(spec["cameras"][0])  # warm-up (scene sync, kernels)
        for cam in spec["cameras"][1:]:
            with timer() as t:
                r.render_camera(cam)
            secs.append(t())
        r.clear()
    r.close()
    med = float(np.mean(secs))
    print(f"{args.preset}: {med:.2f} s per frame (mean of {len(secs)})")
    return report({"preset": args.preset, "s_per_frame": med, "frames": secs}, args.json)


if __name__ == "__main__":
    main()
