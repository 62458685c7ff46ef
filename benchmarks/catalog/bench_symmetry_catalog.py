"""Cross-check: the geometric symmetry estimator against construction labels.

    .venv/bin/python benchmarks/catalog/bench_symmetry_catalog.py [--count 300] [--threads] [--json FILE]

Generates --count parts (`scenegen models generate`, random orientations, STL / PLY / OBJ /
OFF / GLB in turn), reads each back through the catalog's loader and normalisation, estimates
its symmetry and compares with the label by construction. Prints the agreement, the paper's
per-class scores and every disagreement with its family and variant.

Last result: benchmarks/results/bench_symmetry_catalog-2000-2026-12-17.json.
"""

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def _one(args):
    path, cfg_dict = args
    from scenegen.catalog import cad, normalise, symmetry
    from scenegen.config import CatalogConfig

    cfg = CatalogConfig(**cfg_dict)
    mesh, _, _ = normalise(cad.load(path).mesh, cfg)
    with timer() as t:
        e = symmetry.estimate(mesh.vertices, mesh.faces, cfg)
    return Path(path).name, e.orders_int, t(), len(mesh.faces)


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--count", type=int, default=300)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--threads", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--edge-samples", type=int, default=None,
                    help="catalog.symmetry_edge_samples (0: surface points only, the old rule)")
    ap.add_argument("--max-move", type=float, default=None,
                    help="catalog.symmetry_outlier_max_move (0.49: no bound, the old rule)")
    args = ap.parse_args(argv)
    import dataclasses
    import json
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    import numpy as np

    from scenegen.catalog import generate
    from scenegen.catalog.symmetry import evaluate, score_lines
    from scenegen.config import CatalogConfig

    out = Path(tempfile.mkdtemp(prefix="scenegen-symcheck-"))
    with timer() as tg:
        labels_path = generate.generate(args.count, args.seed, out, threads=args.threads,
                                        formats=generate.FORMATS, random_orientation=True,
                                        progress=False)
    labels = json.loads(labels_path.read_text())["models"]
    cfg = dataclasses.asdict(CatalogConfig())
    if args.max_move is not None:
        cfg["symmetry_outlier_max_move"] = args.max_move
    if args.edge_samples is not None:
        cfg["symmetry_edge_samples"] = args.edge_samples
    jobs = [(str(out / name), cfg) for name in labels]
    with timer() as te, ProcessPoolExecutor(args.workers, mp_context=mp.get_context("spawn")) as pool:
        results = list(pool.map(_one, jobs, chunksize=4))
    pred = {name: orders for name, orders, _, _ in results}
    secs = [s for _, _, s, _ in results]
    score = evaluate(pred, {k: v["sym_orders"] for k, v in labels.items()})
    print(f"{args.count} parts ({'threaded' if args.threads else 'plain'}, random orientations, "
          f"5 formats), generated in {tg():.1f} s, estimated in {te():.1f} s on {args.workers} "
          f"workers; median {np.median(secs):.2f} s per model")
    print("\n".join(score_lines(score, about=lambda k: f"{labels[k]['family']} "
                                                       f"{labels[k]['variant']} {labels[k]['params']}")))
    score["median_s"] = float(np.median(secs))
    score["count"], score["threads"] = args.count, args.threads
    score["max_move"] = cfg["symmetry_outlier_max_move"]
    return report(score, args.json)


if __name__ == "__main__":
    main()
