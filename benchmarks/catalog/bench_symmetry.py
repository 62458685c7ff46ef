"""Symmetry estimation time per model at about 200k faces (the catalog's face budget).

    .venv/bin/python benchmarks/catalog/bench_symmetry.py [--faces 200000] [--json FILE]

Each demo part is subdivided (geometry unchanged) to about --faces faces, turned by a random
rotation, and estimated; prints orders, seconds and the median.

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--faces", type=int, default=200_000)
    args = ap.parse_args(argv)
    import json

    import numpy as np
    import trimesh

    from scenegen import catalog
    from scenegen.catalog import symmetry
    from scenegen.config import CatalogConfig
    from scenegen.posemath.rotations import random_rotations

    cfg = CatalogConfig()
    labels = json.loads(catalog.DEMO_LABELS.read_text())["models"]
    rng = np.random.default_rng(0)
    rows, secs = {}, []
    for p in sorted(catalog.DEMO_DIR.glob("*.ply")):
        m = trimesh.load(p)
        v, f = m.vertices, m.faces
        while len(f) * 4 <= args.faces:
            v, f = trimesh.remesh.subdivide(v, f)
        R = random_rotations(rng, 1)[0]
        v = v @ R.T
        with timer() as t:
            e = symmetry.estimate(v, f, cfg)
        ok = e.orders_int == labels[p.name]["sym_orders"]
        rows[p.stem] = {"faces": int(len(f)), "seconds": round(t(), 3), "orders": e.orders_int,
                        "label": labels[p.name]["sym_orders"], "match": ok}
        secs.append(t())
        print(f"{p.stem:18s} {len(f):>7} faces  {t():.2f} s  {e.orders_int} "
              f"{'ok' if ok else 'label ' + str(labels[p.name]['sym_orders'])}")
    med = float(np.median(secs))
    print(f"median {med:.2f} s per model, max {max(secs):.2f} s")
    return report({"models": rows, "median_s": med, "max_s": max(secs)}, args.json)


if __name__ == "__main__":
    main()
