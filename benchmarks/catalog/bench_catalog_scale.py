"""Planning and scene sampling over a catalog of 10^3..10^5 models: seconds and peak RSS.

    .venv/bin/python benchmarks/catalog/bench_catalog_scale.py [--models 1000 10000 100000]
        [--scenes 50] [--json FILE]

The catalog is synthetic: one demo part's record repeated under N model ids and obj ids (the
sampler and the catalog files need records, not meshes). Each N runs in a fresh process: the
per-model steps of planning that do not read meshes (obj_ids assigned, models.parquet
written and read back, the catalog read as a shard reads it) and `sample_scene` for
--scenes scenes (milliseconds a scene, and what sorting the usable models again for each
scene would add: what it did before they were sorted once per list), and a shard's start
as it is now (`shard_start_s`: the pool from models.parquet's model_id and status columns,
the --scenes scenes drawn, the records of only their models; `read_catalog_s` is what a
shard read before its first scene until 2026-12-25). Peak RSS is the
process's maximum resident set. What it answers (issue 47): does anything grow faster than
linearly in the catalog's size? Writes nothing outside a temporary folder, which it removes.

Last result: benchmarks/results/catalog-scale-2026-12-25.json.
"""

import dataclasses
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


def one(n: int, scenes: int) -> dict:
    from scenegen import catalog
    from scenegen.catalog.obj_ids import assign_obj_ids
    from scenegen.config import Config
    from scenegen.scene.sample import sample_scene
    from scenegen.store import parquet, paths

    tmp = Path(tempfile.mkdtemp(prefix="catalog-scale-"))
    try:
        demo = catalog.ingest(catalog.DEMO_DIR, tmp / "demo", Config().catalog,
                              labels=catalog.DEMO_LABELS, workers=2, progress=False)
        base = demo.ok[0]
        recs = [dataclasses.replace(base, model_id=f"part{i:07d}-{base.model_id[-10:]}",
                                    source_path=f"p/{i:07d}.ply", obj_id=0) for i in range(n)]
        out = {"models": n}
        t = time.perf_counter()
        recs = assign_obj_ids(tmp, recs, {})
        out["assign_obj_ids_s"] = time.perf_counter() - t
        t = time.perf_counter()
        parquet.write(tmp / paths.MODELS, [dataclasses.asdict(r) for r in recs])
        out["models_parquet_write_s"] = time.perf_counter() - t
        out["models_parquet_mb"] = (tmp / paths.MODELS).stat().st_size / 1e6
        t = time.perf_counter()
        ok = [r for r in catalog.read_catalog(tmp) if r.status == "ok"]
        out["read_catalog_s"] = time.perf_counter() - t
        cfg = Config()
        t = time.perf_counter()
        for s in range(scenes):
            sample_scene(cfg, ok, 0, s)
        out["sample_scene_ms"] = (time.perf_counter() - t) / scenes * 1e3
        t = time.perf_counter()
        for _ in range(scenes):
            sorted((m for m in ok if m.status == "ok"), key=lambda m: m.model_id)
        out["sorting_again_a_scene_would_cost_ms"] = (time.perf_counter() - t) / scenes * 1e3
        # a shard's start as pipeline/shard.py makes it now: the pool from two columns, the
        # shard's scenes drawn, the records of only the drawn models (read_catalog_s above
        # is what it read before)
        from scenegen.scene.sample import Pool

        t = time.perf_counter()
        pool = Pool(catalog.usable_pool(tmp))
        specs = [sample_scene(cfg, pool, 0, s) for s in range(scenes)]
        drawn = catalog.read_records(tmp, {o["model_id"] for sp in specs for o in sp["objects"]})
        out["shard_start_s"] = time.perf_counter() - t
        out["shard_models_read"] = len(drawn)
        out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        return out
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--models", type=int, nargs="+", default=[1000, 10000, 100000])
    ap.add_argument("--scenes", type=int, default=50)
    ap.add_argument("--one", type=int, help=argparse_hidden())
    args = ap.parse_args(argv)
    if args.one:
        print(json.dumps(one(args.one, args.scenes)))
        return {}
    rows = []
    for n in args.models:
        res = subprocess.run([sys.executable, __file__, "--one", str(n), "--scenes",
                              str(args.scenes)], capture_output=True, text=True,
                             env={**os.environ, "PYTHONWARNINGS": "ignore"})
        if res.returncode:
            raise SystemExit(res.stderr[-3000:])
        row = json.loads(res.stdout.strip().splitlines()[-1])
        rows.append(row)
        print("  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                        for k, v in row.items()), flush=True)
    return report({"rows": rows, "scenes": args.scenes}, args.json)


def argparse_hidden():
    import argparse

    return argparse.SUPPRESS


if __name__ == "__main__":
    main()
