"""Growing a catalog: 10 files added to (then removed from) an ingested catalog of 2,000.

    .venv/bin/python benchmarks/catalog/bench_catalog_growth.py [--count 2000] [--add 10]
        [--workers 2] [--json FILE]

1. `models generate --count COUNT+ADD` (the generated hardware catalog, with labels); ADD
   files set aside.
2. The cold ingest of COUNT files (hand labels, so no symmetry estimate; convex-hull
   collision shapes: what this measures is what an ingest does again, not the per-file cost,
   which bench_ingest_scale.py measures).
3. The same ingest again with nothing changed (the floor: hashing every file, the cache,
   the merge), then with the ADD files back (they alone are read), then with them removed.
   Each: seconds, files read, and whether every earlier model kept its model id and obj_id.

Everything lives in one temporary folder (about 150 MB at 2,000 parts), removed at the end.

Last result: benchmarks/results/catalog-growth-2026-12-22.json.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402

SETS = ["--set", "catalog.estimate_symmetry=false", "--set", "catalog.convex_ratio=0.000001"]


def _ingest(src: Path, cat: Path, labels: Path, workers: int) -> tuple[float, str]:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "scenegen", "models", "ingest", str(src),
                          "--out", str(cat), "--labels", str(labels), "--workers", str(workers),
                          *SETS], capture_output=True, text=True)
    if res.returncode not in (0, 1):
        raise SystemExit(res.stdout + res.stderr)
    return time.perf_counter() - t0, res.stdout


def _ids(cat: Path) -> dict[str, tuple[str, int]]:
    import pyarrow.parquet as pq

    t = pq.read_table(cat / "models.parquet", columns=["source_path", "model_id", "obj_id"])
    return {r["source_path"]: (r["model_id"], r["obj_id"]) for r in t.to_pylist()}


def _cached(stdout: str) -> int:
    line = next(ln for ln in stdout.splitlines() if ln.startswith("catalog:"))
    return int(line.split("(")[1].split(" from cache")[0])


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--count", type=int, default=2000)
    ap.add_argument("--add", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="scenegen-growth-"))
    try:
        gen, aside, cat = tmp / "gen", tmp / "aside", tmp / "cat"
        subprocess.run([sys.executable, "-m", "scenegen", "models", "generate", "--count",
                        str(args.count + args.add), "--out", str(gen)], check=True,
                       capture_output=True)
        labels = tmp / "labels.json"
        shutil.move(gen / "symmetry_labels.json", labels)
        parts = sorted(p for p in gen.iterdir() if p.is_file())
        aside.mkdir()
        for p in parts[-args.add:]:
            shutil.move(p, aside / p.name)
        out: dict = {"count": args.count, "add": args.add, "workers": args.workers}
        out["cold_s"], _ = _ingest(gen, cat, labels, args.workers)
        before = _ids(cat)
        out["unchanged_s"], so = _ingest(gen, cat, labels, args.workers)
        out["unchanged_cached"] = _cached(so)
        for p in aside.iterdir():
            shutil.move(p, gen / p.name)
        out["added_s"], so = _ingest(gen, cat, labels, args.workers)
        out["added_cached"] = _cached(so)
        after = _ids(cat)
        out["added_kept_ids"] = all(after.get(k) == v for k, v in before.items())
        out["added_new"] = len(set(after) - set(before))
        for p in parts[-args.add:]:
            (gen / p.name).unlink()
        out["removed_s"], so = _ingest(gen, cat, labels, args.workers)
        out["removed_reported"] = next((ln.split(":")[0].strip() for ln in so.splitlines()
                                        if "whose file is gone" in ln), "")
        again = _ids(cat)
        out["removed_kept_ids"] = all(again.get(k) == v for k, v in before.items())
        out["catalog_mb"] = round(sum(p.stat().st_size for p in cat.rglob("*")
                                      if p.is_file()) / 1e6, 1)
        report(out, args.json)
        print(f"cold {out['cold_s']:.0f} s for {args.count} files; again unchanged "
              f"{out['unchanged_s']:.1f} s; +{args.add} files {out['added_s']:.1f} s "
              f"({out['added_cached']} cached, ids kept: {out['added_kept_ids']}); "
              f"-{args.add} files {out['removed_s']:.1f} s ({out['removed_reported']})")
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
