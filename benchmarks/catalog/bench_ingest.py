"""Catalog ingest: cold and warm (cached) times on the demo set and on a folder of 55 files.

    .venv/bin/python benchmarks/catalog/bench_ingest.py [--json FILE]

Last result: none committed (run it with --json FILE to keep one).
"""

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    args = parser(__doc__).parse_args(argv)
    import trimesh

    from scenegen import catalog
    from scenegen.config import CatalogConfig

    def timed(src, out, labels=None):
        with timer() as t:
            res = catalog.ingest(src, out, CatalogConfig(), labels=labels, progress=False)
        return t(), res

    tmp = Path(tempfile.mkdtemp())
    cold, res = timed(catalog.DEMO_DIR, tmp / "demo", catalog.DEMO_LABELS)
    warm, res2 = timed(catalog.DEMO_DIR, tmp / "demo", catalog.DEMO_LABELS)
    print(f"demo set ({len(res.records)} files): cold {cold:.2f} s, warm {warm:.3f} s "
          f"({res2.cached} cached)")
    out = {"demo_files": len(res.records), "demo_cold_s": round(cold, 3),
           "demo_warm_s": round(warm, 4)}
    src = tmp / "many"
    src.mkdir()
    for p in sorted(catalog.DEMO_DIR.glob("*.ply")):  # 11 parts x 5 variants
        m = trimesh.load(p)
        for k in range(5):
            v = m.copy()
            v.apply_scale([1.0 + 0.1 * k, 1.0, 1.0 + 0.05 * k])
            v.export(src / f"{p.stem}_{k}.{('stl', 'ply', 'obj', 'off', 'glb')[k]}")
    cold, res = timed(src, tmp / "many_cat")
    warm, res2 = timed(src, tmp / "many_cat")
    print(f"folder of {len(res.records)} files (STL/PLY/OBJ/OFF/GLB, {len(res.ok)} ok): "
          f"cold {cold:.2f} s, warm {warm:.3f} s ({res2.cached} cached)")
    out.update({"folder_files": len(res.records), "folder_ok": len(res.ok),
                "folder_cold_s": round(cold, 3), "folder_warm_s": round(warm, 4)})
    shutil.rmtree(tmp)
    return report(out, args.json)


if __name__ == "__main__":
    main()
