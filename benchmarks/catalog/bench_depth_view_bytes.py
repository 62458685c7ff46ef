"""Bytes a model's depth views file takes: every view unfiltered (views_key v1) against one
image per direction, Up-filtered (v2, what scenegen writes), through the same writer.

    .venv/bin/python benchmarks/catalog/bench_depth_view_bytes.py DATASET [--size 128] [--json FILE]

DATASET: a built dataset (its usable models' render meshes are read). Writes its files into
a temporary folder, removed at the end.

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402


def main() -> None:
    import trimesh

    from scenegen import catalog
    from scenegen.crops.depth_views import depth_views, write_views_file
    from scenegen.posemath import views
    from scenegen.store import images as codec

    ap = parser(__doc__)
    ap.add_argument("dataset", type=Path)
    ap.add_argument("--size", type=int, default=128)
    args = ap.parse_args()
    recs = [r for r in catalog.read_catalog(args.dataset) if r.status == "ok"]
    total = {"v1": 0, "v2": 0}
    with tempfile.TemporaryDirectory() as tmp:
        for r in recs:
            mesh = trimesh.load(args.dataset / r.mesh_path, process=False)
            dvs = {n: depth_views(mesh.vertices, mesh.faces, n, args.size) for n in views.SUPPORTED}
            for version in total:
                step, up = (1, False) if version == "v1" else (views.N_ROLLS, True)
                rows = [{"model_id": r.model_id, "n_views": n, "view_index": j,
                         "depth": codec.encode_unit_depth(dv["depth"][j], up=up),
                         "depth_min_m": float(dv["depth_min_m"][j]),
                         "depth_max_m": float(dv["depth_max_m"][j]),
                         "distance_m": float(dv["distance_m"]), "focal_px": float(dv["focal_px"])}
                        for n, dv in dvs.items() for j in range(0, n, step)]
                p = Path(tmp) / f"{version}.parquet"
                write_views_file(p, rows, "key", "sga1")
                total[version] += p.stat().st_size
    out = {"models": len(recs), "size": args.size,
           **{f"{k}_mb_per_model": round(v / len(recs) / 1e6, 3) for k, v in total.items()},
           "ratio": round(total["v2"] / total["v1"], 3)}
    report(out, args.json)
    print(f"{len(recs)} models at {args.size} px: every view {out['v1_mb_per_model']} MB a model, "
          f"one per direction {out['v2_mb_per_model']} MB ({out['ratio']}x)")


if __name__ == "__main__":
    main()
