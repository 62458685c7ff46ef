"""Ingest at a catalog's scale: a generated catalog in five formats, timed stage by stage.

    .venv/bin/python benchmarks/catalog/bench_ingest_scale.py [--count 2000] [--workers 2] [--json F]

1. `models generate --count N --random-orientation --formats stl,ply,obj,off,glb`.
2. Stages, per file, in a pool of --workers processes, as ingest runs them: read
   (cad.load), repair (normalise: clean, weld, decimate, scale), symmetry (the estimator),
   collision (the mesh written, V-HACD hulls) and depth views (the 80 + 168 views the labels
   use); each worker's peak RSS.
3. The real `catalog.ingest` of the folder on the same workers, cold and then warm (the
   cache by content), and the catalog's size on disk; then depth views for every model, as
   `plan` writes them.
4. A plan over that catalog (`scenegen plan`, its catalog already ingested) and a 2-scene
   build of it at `preview` (scene sampling and the shard's peak RSS, mesh cache included).

Seconds per file by stage and the totals extrapolate linearly to a catalog of 6,660 or
100,000 files (ingest is per file; docs/PERFORMANCE.md states them).

Last result: benchmarks/results/bench_ingest_scale-200-2026-12-22.json,
benchmarks/results/bench_ingest_scale-2000-2026-12-17.json.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402


def _stages(path: str) -> dict:
    """One file through ingest's stages, each timed (in a worker)."""
    from scenegen.catalog import cad, normalise
    from scenegen.catalog import symmetry as estimator
    from scenegen.catalog.collision import build_collision
    from scenegen.catalog.normalise import realign
    from scenegen.config import CatalogConfig
    from scenegen.crops.depth_views import depth_views
    from scenegen.posemath import views

    cfg = CatalogConfig()
    out = {"file": Path(path).name}
    t = time.perf_counter()
    loaded = cad.load(path, default_units=cfg.units)
    out["read_s"] = time.perf_counter() - t
    t = time.perf_counter()
    mesh, _, _ = normalise(loaded.mesh, cfg)
    out["repair_s"] = time.perf_counter() - t
    t = time.perf_counter()
    est = estimator.estimate(mesh.vertices, mesh.faces, cfg)
    realign(mesh, est.transform(), cfg)
    out["symmetry_s"] = time.perf_counter() - t
    tmp = Path(tempfile.mkdtemp())
    t = time.perf_counter()
    mesh.export(tmp / "m.ply")
    build_collision(mesh, tmp / "c.obj", cfg)
    out["collision_s"] = time.perf_counter() - t
    t = time.perf_counter()
    for n in views.SUPPORTED:
        depth_views(mesh.vertices, mesh.faces, n, 128)
    out["depth_views_s"] = time.perf_counter() - t
    shutil.rmtree(tmp, ignore_errors=True)
    out["faces"] = int(len(mesh.faces))
    out["rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def _du_mb(path: Path) -> float:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) / 2 ** 20


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--count", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", type=Path, help="work in this folder and keep it")
    args = ap.parse_args(argv)
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    import numpy as np

    from scenegen import catalog
    from scenegen.catalog import generate
    from scenegen.config import CatalogConfig

    work = args.keep or Path(tempfile.mkdtemp(prefix="scenegen-ingest-scale-"))
    parts = work / "parts"
    t = time.perf_counter()
    labels = generate.generate(args.count, args.seed, parts, formats=generate.FORMATS,
                               random_orientation=True, progress=False)
    gen_s = time.perf_counter() - t
    files = sorted(str(p) for p in parts.iterdir() if p.suffix != ".json")
    print(f"{len(files)} parts generated in {gen_s:.1f} s ({_du_mb(parts):.0f} MB)")

    t = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool:
        rows = list(pool.map(_stages, files, chunksize=4))
    stage_wall = time.perf_counter() - t
    stages = ("read_s", "repair_s", "symmetry_s", "collision_s", "depth_views_s")
    per = {k: float(np.mean([r[k] for r in rows])) for k in stages}
    total = sum(per.values())
    print(f"stages, seconds per file (mean over {len(rows)}, {args.workers} workers, "
          f"{stage_wall:.0f} s wall):")
    for k in stages:
        p95 = float(np.quantile([r[k] for r in rows], 0.95))
        print(f"  {k[:-2]:<12}{per[k]:>7.3f}  ({100 * per[k] / total:4.1f} %, p95 {p95:.2f})")
    rss = max(r["rss_mb"] for r in rows)
    print(f"  peak RSS of a worker: {rss:.0f} MB")

    cat = work / "catalog"
    t = time.perf_counter()
    res = catalog.ingest(parts, cat, CatalogConfig(), labels=labels, progress=False,
                         workers=args.workers)
    cold = time.perf_counter() - t
    t = time.perf_counter()
    res2 = catalog.ingest(parts, cat, CatalogConfig(), labels=labels, progress=False,
                          workers=args.workers)
    warm = time.perf_counter() - t
    size_mb = _du_mb(cat)
    agree = sum(list(r.sym_orders) == list(r.sym_orders_estimated) for r in res.ok)
    frame_off = [r.source_path for r in res.ok if "from the estimated" in r.reason]
    missed = [(r.source_path, r.sym_orders, r.sym_orders_estimated) for r in res.ok
              if list(r.sym_orders) != list(r.sym_orders_estimated)]
    print(f"the estimate agrees with the generator's label on {agree} of {len(res.ok)} "
          f"(frames noted off: {len(frame_off)}); misses: {missed[:10]}")
    from scenegen.crops.depth_views import write_depth_views

    t = time.perf_counter()
    write_depth_views(cat, res.ok, 128, progress=False)
    dv_s = time.perf_counter() - t
    print(f"catalog.ingest: {len(res.ok)} ok, {len(res.rejected)} rejected; cold {cold:.0f} s "
          f"({cold / len(files):.2f} s a file on {args.workers} workers), warm {warm:.1f} s "
          f"({res2.cached} cached); depth views {dv_s:.0f} s; catalog {size_mb:.0f} MB on "
          f"disk (+{_du_mb(cat / 'depth_views') if (cat / 'depth_views').exists() else 0:.0f} "
          f"MB depth views)")

    ds = work / "ds"
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    cmd = [sys.executable, "-m", "scenegen", "build", "--models", str(parts), "--labels",
           str(labels), "--out", str(ds), "--scenes", "2", "--shard-size", "2", "--preset",
           "preview", "--set", "cameras.n_oblique=2", "--set", "cameras.n_overhead=1",
           "--workers", "1"]
    shutil.copytree(cat, ds, dirs_exist_ok=True)  # the ingest cache: plan re-ingests warm
    t = time.perf_counter()
    subprocess.run(cmd[:4] + ["--dry-run"] + cmd[4:], check=True, env=env, cwd=work,
                   capture_output=True)
    dry = time.perf_counter() - t
    t = time.perf_counter()
    wrap = [sys.executable, "-c", "import resource, subprocess, sys; subprocess.run(sys.argv[1:], "
            "check=True, capture_output=True); "
            "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)"]
    run = subprocess.run(wrap + cmd, check=True, env=env, cwd=work, capture_output=True, text=True)
    build_s = time.perf_counter() - t
    rec = json.loads((ds / "status" / "shard-00000.json").read_text())
    child_rss = int(run.stdout.split()[-1]) / 1024  # the build's largest process
    print(f"build over the catalog: --dry-run {dry:.1f} s, 2 scenes at preview {build_s:.0f} s; "
          f"shard stages {rec.get('stage_seconds')}; largest process {child_rss:.0f} MB")
    out = {"count": len(files), "workers": args.workers, "generate_s": round(gen_s, 2),
           "stage_s_per_file": {k: round(v, 4) for k, v in per.items()},
           "stage_wall_s": round(stage_wall, 1), "worker_peak_rss_mb": round(rss),
           "ingest_cold_s": round(cold, 1), "ingest_warm_s": round(warm, 2),
           "ok": len(res.ok), "rejected": len(res.rejected),
           "labels_agreed": agree, "label_misses": [list(map(str, m)) for m in missed],
           "frames_noted_off": frame_off,
           "depth_views_s": round(dv_s, 1), "catalog_mb": round(size_mb, 1),
           "dry_run_s": round(dry, 1), "build_2_scenes_s": round(build_s, 1),
           "build_stage_seconds": rec.get("stage_seconds"),
           "build_peak_rss_mb": round(child_rss)}
    for n in (6660, 100_000):
        out[f"ingest_hours_{n}"] = round(cold / len(files) * n / 3600, 2)
        print(f"{n:,} files: ingest ~{out[f'ingest_hours_{n}']:.1f} h on {args.workers} "
              f"workers here (linear in files)")
    report(out, args.json)
    if args.keep is None:
        shutil.rmtree(work, ignore_errors=True)
    return out


if __name__ == "__main__":
    main()
