"""Depth views: seconds per model for 80 and 168 views at 128 x 128 (Embree ray casting).

    .venv/bin/python benchmarks/catalog/bench_depth_views.py [--json FILE]

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    args = parser(__doc__).parse_args(argv)
    import trimesh

    from scenegen import catalog
    from scenegen.config import CatalogConfig
    from scenegen.crops import depth_views

    out = {}
    for name in ("hex_nut", "t_fitting", "flanged_bushing"):
        m, _, _ = catalog.normalise(trimesh.load(catalog.DEMO_DIR / f"{name}.ply"), CatalogConfig())
        for n in (80, 168):
            with timer() as t:
                depth_views.depth_views(m.vertices, m.faces, n, 128)
            out[f"{name}_N{n}_s"] = round(t(), 4)
            print(f"{name} ({len(m.faces)} faces) N={n}: {t():.3f} s")
    big = trimesh.creation.icosphere(subdivisions=7)  # 327,680 faces
    with timer() as t:
        depth_views.depth_views(big.vertices * 0.1, big.faces, 168, 128)
    out["icosphere_327k_N168_s"] = round(t(), 4)
    print(f"icosphere ({len(big.faces)} faces) N=168: {t():.3f} s")
    return report(out, args.json)


if __name__ == "__main__":
    main()
