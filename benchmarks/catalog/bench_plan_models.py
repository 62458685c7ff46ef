"""`scenegen plan` and `build --dry-run` as whole commands over catalogs of N models.

    .venv/bin/python benchmarks/catalog/bench_plan_models.py [--models 1000 10000] [--workers 2]
        [--json FILE]

For each N: N distinct boxes (cheap meshes: 12 triangles, random sides of 10-60 mm, written
as STL) in a models folder; then, each one `scenegen` command in a fresh process (wall
seconds and its peak RSS, bench_plan.run):
1. the cold `plan` (every file read, hand-label-free: symmetry estimation off, convex-hull
   collision shapes, 16 px depth views, so that the per-file cost stays small: what is
   measured is what grows with N, not the per-file work bench_ingest_scale.py measures);
2. the same `plan` again (the whole command over an ingested catalog of N rows: every file
   hashed and found in the cache, the merge, N depth views files found current, the plan and
   the manifest written);
3. `build --dry-run` of the same (the catalog ingested into a temporary folder from OUT's
   cache, the plan and cost estimate printed, nothing written in OUT).
Per-model figures at each N show whether anything grows faster than linearly. Everything is
in one temporary folder (about 60 KB a model), removed at the end.

Last result: benchmarks/results/plan-models-100k-2026-12-22.json,
benchmarks/results/plan-models-2026-12-22.json.
"""

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402
from bench_plan import run

SETS = ["labels.depth_view_size=16", "catalog.estimate_symmetry=false",
        "catalog.convex_ratio=0.000001", "render.width=96", "render.height=72"]


def boxes(folder: Path, n: int, seed: int = 0) -> None:
    import numpy as np
    import trimesh

    folder.mkdir(parents=True)
    rng = np.random.default_rng(seed)
    for i in range(n):
        box = trimesh.creation.box(extents=rng.uniform(10.0, 60.0, 3))
        box.export(folder / f"box_{i:06d}.stl")


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--models", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scenes", type=int, default=5000)
    args = ap.parse_args()
    out: dict = {"workers": args.workers, "scenes": args.scenes, "runs": {}}
    sets = [a for s in SETS for a in ("--set", s)]
    for n in args.models:
        tmp = Path(tempfile.mkdtemp(prefix="scenegen-planmodels-"))
        try:
            boxes(tmp / "models", n)
            common = ["--models", str(tmp / "models"), "--scenes", str(args.scenes),
                      "--preset", "preview", "--out", str(tmp / "out"), *sets]
            row = {}
            for name, cmd in (("cold_plan", ["plan", *common, "--workers", str(args.workers)]),
                              ("plan", ["plan", *common, "--workers", str(args.workers)]),
                              ("dry_run", ["build", *common, "--dry-run"])):
                s, rss, rc = run(cmd)
                if rc != 0:
                    raise SystemExit(f"{name} at {n} models exited {rc}")
                row[name] = {"s": round(s, 2), "peak_mb": round(rss), "ms_per_model":
                             round(1000 * s / n, 3)}
                print(f"{n:>7} models  {name:<10} {s:8.1f} s  {rss:6.0f} MB  "
                      f"{1000 * s / n:7.2f} ms a model", flush=True)
            out["runs"][str(n)] = row
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    report(out, args.json)


if __name__ == "__main__":
    sys.exit(main())
