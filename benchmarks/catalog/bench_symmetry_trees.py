"""The symmetry estimator of two checkouts, side by side on the same generated parts.

    python benchmarks/catalog/bench_symmetry_trees.py --base /tmp/old-checkout [--count 120] [--seed 21]
        [--threads] [--json F]

(`git worktree add /tmp/old-checkout REV` makes the base.) Parts of every family are
generated once by this checkout (random orientations), then one worker process per checkout
estimates them part by part in turn, A, B, A, B, so the machine's drift hits both alike.
Reported: seconds per part of each (median and total), their ratio, and whether both give
the same orders and the same frame (rotation to 1e-6) on every part.

Last result: benchmarks/results/bench_symmetry_trees-122-2026-12-17.json.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402

WORKER = r"""
import json, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
from scenegen.catalog import cad, normalise
from scenegen.catalog import symmetry
from scenegen.config import CatalogConfig
cfg = CatalogConfig()
for line in sys.stdin:
    m = cad.load(line.strip(), default_units=cfg.units).mesh
    m, _, _ = normalise(m, cfg)
    t = time.perf_counter()
    est = symmetry.estimate(m.vertices, m.faces, cfg)
    print(json.dumps({"s": time.perf_counter() - t, "orders": est.orders_int,
                      "R": np.round(est.rotation, 6).tolist()}), flush=True)
"""


def main() -> dict:
    ap = parser(__doc__)
    ap.add_argument("--base", type=Path, required=True, help="the other checkout")
    ap.add_argument("--count", type=int, default=120)
    ap.add_argument("--seed", type=int, default=21)
    ap.add_argument("--threads", action="store_true")
    args = ap.parse_args()
    from scenegen.catalog import generate

    here = Path(__file__).resolve().parents[2]
    parts = Path(tempfile.mkdtemp(prefix="scenegen-sym-trees-"))
    generate.generate(args.count, args.seed, parts, random_orientation=True,
                      threads=args.threads, progress=False)
    files = sorted(str(p) for p in parts.iterdir() if p.suffix != ".json")
    procs = {name: subprocess.Popen([sys.executable, "-c", WORKER, str(tree)],
                                    stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
             for name, tree in (("base", args.base.resolve()), ("this", here))}
    res: dict = {"base": [], "this": []}
    for f in files:
        for name, p in procs.items():
            p.stdin.write(f + "\n")
            p.stdin.flush()
            res[name].append(json.loads(p.stdout.readline()))
    for p in procs.values():
        p.stdin.close()
        p.wait()
    same_orders = sum(a["orders"] == b["orders"] for a, b in zip(res["base"], res["this"]))
    same_frames = sum(a["R"] == b["R"] for a, b in zip(res["base"], res["this"]))
    out = {"count": len(files), "seed": args.seed, "threads": args.threads,
           "same_orders": same_orders, "same_frames": same_frames,
           "differ": [Path(f).name for f, a, b in zip(files, res["base"], res["this"])
                      if a["orders"] != b["orders"] or a["R"] != b["R"]]}
    for name in res:
        s = [r["s"] for r in res[name]]
        out[name] = {"median_s": round(float(np.median(s)), 3), "total_s": round(sum(s), 1)}
    out["speedup"] = round(out["base"]["total_s"] / out["this"]["total_s"], 2)
    print(f"{len(files)} parts: base {out['base']['total_s']} s (median "
          f"{out['base']['median_s']}), this {out['this']['total_s']} s (median "
          f"{out['this']['median_s']}): {out['speedup']}x; same orders {same_orders}, same "
          f"frames {same_frames}")
    report(out, args.json)
    return out


if __name__ == "__main__":
    main()
