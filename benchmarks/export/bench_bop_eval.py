"""The evaluation time of one results file against an export's models_eval/, as written now
(even_remesh) and as before (CAD triangles split to the spacing), side by side in one run.

    python benchmarks/export/bench_bop_eval.py DEST --python TOOLKIT_PY [--repeats 2]

DEST: a `scenegen export bop` folder. Two copies of it go to a scratch folder beside it
(removed at the end: about twice DEST's size), one with each models_eval/; the toolkit's
perfect results (create_pose_results_file_from_gt.py) are scored against both, alternately,
with `scenegen export bop-eval` (VSD, MSSD, MSPD). Prints seconds per error and the vertex
counts, and the JSON line at the end.

Last result: benchmarks/results/bop-eval-2026-12-20.json.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("dest", type=Path)
    ap.add_argument("--python", required=True, help="a Python with the toolkit (pip install -e)")
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
    import trimesh

    from scenegen.export.bop import models as bop_models
    from scenegen.export.bop.toolkit import eval as bop_eval

    dest = args.dest.resolve()
    tk = bop_eval.toolkit_of(args.python)
    out: dict = {"dest": str(dest)}
    with tempfile.TemporaryDirectory(prefix="bench-bop-eval-", dir=dest.parent) as tmp:
        copies = {}
        info = json.loads((dest / "models" / "models_info.json").read_text())
        for kind in ("split", "even"):
            root = Path(tmp) / kind / dest.name
            shutil.copytree(dest, root)
            n = 0
            for p in sorted((root / "models").glob("obj_*.ply")):
                mesh = trimesh.load(p, process=False)
                s = info[p.stem.removeprefix("obj_").lstrip("0")]["diameter"] / bop_models.EVAL_EDGES
                if kind == "even":
                    v, f = bop_models.even_remesh(mesh, s)
                else:
                    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices, mesh.faces,
                                                            max_edge=s, max_iter=12)
                trimesh.Trimesh(v, f, process=False).export(root / "models_eval" / p.name)
                n += len(v)
            copies[kind] = root
            out[f"{kind}_vertices"] = n
        results = Path(tmp) / "results"
        bop_eval.run_scripts(args.python, [[str(tk / "scripts" / "create_pose_results_file_from_gt.py"),
                                            [f"--dataset={dest.name}", "--split=train",
                                             "--targets_filename=test_targets_bop19.json",
                                             f"--results_path={results}"]]],
                             [copies["even"]], Path(tmp) / "gt.log", cwd=tk)
        (gt,) = results.glob("*.csv")
        times: dict = {k: {e: [] for e in bop_eval.ERRORS} for k in copies}
        scores: dict = {}
        for rep in range(args.repeats):
            for kind in (("split", "even") if rep % 2 == 0 else ("even", "split")):
                for e in bop_eval.ERRORS:
                    t0 = time.perf_counter()
                    s = bop_eval.evaluate(copies[kind], [gt], args.python, errors=(e,),
                                          eval_dir=Path(tmp) / f"eval-{kind}-{rep}")
                    times[kind][e].append(time.perf_counter() - t0)
                    scores[f"{kind}_{e}"] = s[gt.stem][f"bop19_average_recall_{e}"]
        for kind in copies:
            out[f"{kind}_seconds"] = {e: round(float(np.median(v)), 1) for e, v in times[kind].items()}
            out[f"{kind}_seconds"]["total"] = round(sum(out[f"{kind}_seconds"].values()), 1)
        out["scores"] = scores
    for kind in ("split", "even"):
        print(f"models_eval {kind:5s}: {out[kind + '_vertices']:7d} vertices, seconds "
              f"{out[kind + '_seconds']}")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
