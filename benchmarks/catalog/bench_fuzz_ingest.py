"""Fuzzing ingest: mutated copies of real CAD files, zero crashes of the parent allowed.

    .venv/bin/python benchmarks/catalog/bench_fuzz_ingest.py [--count 500] [--json FILE]

Makes real STEP and IGES files (OpenCASCADE through gmsh) and STL / OBJ / GLB / PLY files
of a demo part, writes --count mutated copies (bytes overwritten, truncated, a block
duplicated or deleted; seeded), ingests them all and counts rejected, repaired and accepted
files, and how many readers crashed or timed out in their worker.

Last result: none committed (run it with --json FILE to keep one).
"""

import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--count", type=int, default=500)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    import gmsh
    import numpy as np
    import trimesh

    from scenegen import catalog
    from scenegen.config import CatalogConfig

    tmp = Path(tempfile.mkdtemp(prefix="scenegen-fuzz-"))
    seeds = tmp / "seeds"
    seeds.mkdir()
    gmsh.initialize()
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.occ.addBox(0, 0, 0, 20, 10, 5)
    gmsh.model.occ.addCylinder(30, 0, 0, 0, 0, 12, 4)
    gmsh.model.occ.synchronize()
    for ext in ("step", "igs"):
        gmsh.write(str(seeds / f"part.{ext}"))
    gmsh.finalize()
    nut = trimesh.load(catalog.DEMO_DIR / "hex_nut.ply")
    for ext in ("stl", "obj", "glb", "ply"):
        nut.export(seeds / f"nut.{ext}")
    rng = np.random.default_rng(0)
    src = tmp / "fuzz"
    src.mkdir()
    originals = sorted(seeds.iterdir())
    for i in range(args.count):
        base = originals[i % len(originals)]
        data = bytearray(base.read_bytes())
        kind = ("overwrite", "truncate", "duplicate", "delete")[int(rng.integers(4))]
        at = int(rng.integers(0, len(data)))
        n = int(rng.integers(1, 400))
        if kind == "overwrite":
            data[at:at + n] = rng.integers(0, 256, len(data[at:at + n]), dtype=np.uint8).tobytes()
        elif kind == "truncate":
            data = data[:at]
        elif kind == "duplicate":
            data[at:at] = data[at:at + n]
        else:
            del data[at:at + n]
        (src / f"{i:04d}_{kind}{base.suffix}").write_bytes(bytes(data))
    with timer() as t:
        res = catalog.ingest(src, tmp / "cat", CatalogConfig(), progress=True, workers=args.workers)
    recs = res.records
    out = {"files": len(recs),
           "accepted": sum(r.status == "ok" and not r.repaired for r in recs),
           "repaired": sum(r.status == "ok" and r.repaired for r in recs),
           "rejected": sum(r.status == "rejected" for r in recs),
           "reader_crashed": sum("crashed" in r.reason for r in recs),
           "reader_timed_out": sum("timed out" in r.reason for r in recs),
           "seconds": round(t(), 1)}
    print(f"{out['files']} mutated files in {out['seconds']} s: {out['accepted']} accepted, "
          f"{out['repaired']} repaired, {out['rejected']} rejected ({out['reader_crashed']} "
          f"reader crashes, {out['reader_timed_out']} timeouts, contained); parent alive")
    shutil.rmtree(tmp, ignore_errors=True)
    return report(out, args.json)


if __name__ == "__main__":
    main()
