"""Renderer memory over many scenes in one process (RSS after each scene), preview frames.

    .venv/bin/python benchmarks/render/bench_render_memory.py [--scenes 50] [--json FILE]

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import demo_parts, parser, report, rss_mib, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=50)
    args = ap.parse_args(argv)
    from scenegen.config import Config
    from scenegen.render.blender import BlenderRenderer

    n = args.scenes
    cfg = Config()
    cfg.render.preset = "preview"
    cfg.render.width, cfg.render.height, cfg.render.spp = 160, 120, 4
    cfg.cameras.n_oblique, cfg.cameras.n_overhead = 3, 1
    demo = demo_parts(cfg)
    r = BlenderRenderer(cfg.render.resolved())
    rss = []
    with timer() as t:
        for i in range(n):
            spec = demo.settled(cfg, i)
            if spec["status"] == "ok":
                r.render_scene(spec, demo.paths)
            rss.append(rss_mib())
    figures = {"scenes": n, "seconds": round(t(), 2), "rss_first_mib": rss[0],
               "rss_10_mib": rss[min(9, n - 1)], "rss_last_mib": rss[-1], "rss_max_mib": max(rss)}
    print(f"{n} scenes ({len(spec['cameras'])} cameras each, 160x120) in {t():.1f} s; "
          f"RSS after scene 1: {rss[0]:.0f} MiB, 10: {rss[min(9, n - 1)]:.0f} MiB, "
          f"last: {rss[-1]:.0f} MiB, max: {max(rss):.0f} MiB")
    return report(figures, args.json)


if __name__ == "__main__":
    main()
