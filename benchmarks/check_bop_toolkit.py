"""A scenegen BOP export checked with the BOP toolkit's own code (by hand: the toolkit is not
on PyPI, so it cannot be a test dependency).

    python benchmarks/check_bop_toolkit.py --toolkit /path/to/bop_toolkit DEST [--python PY]

DEST is `scenegen export bop` output; PY a Python with the toolkit's dependencies (numpy < 2,
pypng, imageio, scipy, vispy, pyopengl, opencv, scikit-image, matplotlib, tqdm, pytz). The
toolkit is copied to a scratch folder and registered the documented way: the two lines the
export prints, appended to its dataset_params.py; nothing else of it is changed. Then:
1. its loaders read every scene_gt, scene_camera, rgb and depth image and every eval model;
2. its enumerate_test_targets.py (its `p` set to this dataset, as the script is used) gives
   the same test targets as DEST/test_targets_bop19.json;
3. eval_calc_errors.py and eval_calc_scores.py score the ground truth (recall 1.0 expected)
   and the ground truth turned 30 degrees about each model's X (well below 1.0), with MSSD
   and MSPD (VSD needs its OpenGL renderer).
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

INNER = r'''
import glob, json, os, subprocess, sys
import numpy as np
tk, D, name = sys.argv[1], sys.argv[2], sys.argv[3]
sys.path.insert(0, tk)
from bop_toolkit_lib import dataset_params, inout
sp = dataset_params.get_split_params(D, name, "train", "pbr")
mp = dataset_params.get_model_params(D, name, "eval")
out = {"scene_ids": sp["scene_ids"], "im_size": sp["im_size"], "obj_ids": mp["obj_ids"]}
rows = []
for sid in sp["scene_ids"]:
    gt = inout.load_scene_gt(sp["scene_gt_tpath"].format(scene_id=sid))
    inout.load_scene_camera(sp["scene_camera_tpath"].format(scene_id=sid))
    for im_id, gts in gt.items():
        rgb = inout.load_im(sp["rgb_tpath"].format(scene_id=sid, im_id=im_id))
        depth = inout.load_depth(sp["depth_tpath"].format(scene_id=sid, im_id=im_id))
        assert rgb.shape[:2] == depth.shape == tuple(sp["im_size"][::-1])
        rows += [(sid, im_id, g["obj_id"], g["cam_R_m2c"], g["cam_t_m2c"]) for g in gts]
for oid in mp["obj_ids"]:
    inout.load_ply(mp["model_tpath"].format(obj_id=oid))
out["gt_poses"] = len(rows)
res = os.path.join(D, "_check_results")
os.makedirs(res, exist_ok=True)
c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
turn = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
for tag, P in (("gt", np.eye(3)), ("rot30", turn)):
    lines = ["scene_id,im_id,obj_id,score,R,t,time"]
    for sid, im, oid, R, t in rows:
        R = np.reshape(R, (3, 3)) @ P
        lines.append(f"{sid},{im},{oid},1.0,{' '.join(map(str, R.ravel()))},"
                     f"{' '.join(map(str, np.ravel(t)))},1.0")
    open(os.path.join(res, f"{tag}_{name}-train-pbr.csv"), "w").write("\n".join(lines) + "\n")
src = open(os.path.join(tk, "scripts", "enumerate_test_targets.py")).read()
for a, b in (('"dataset": "tudl"', f'"dataset": "{name}"'),
             ('"dataset_split": "test"', '"dataset_split": "train"'),
             ('"dataset_split_type": None', '"dataset_split_type": "pbr"'),
             ('"test_targets_bop19.json"', '"_check_targets.json"')):
    assert a in src, a
    src = src.replace(a, b)
enum = os.path.join(tk, "scripts", "_enumerate_this.py")
open(enum, "w").write(src)
env = dict(os.environ, PYTHONPATH=tk, BOP_PATH=D)
subprocess.run([sys.executable, enum], env=env, check=True, capture_output=True)
key = lambda t: (t["scene_id"], t["im_id"], t["obj_id"], t["inst_count"])
ours = json.load(open(os.path.join(D, name, "test_targets_bop19.json")))
theirs = json.load(open(os.path.join(D, name, "_check_targets.json")))
os.remove(os.path.join(D, name, "_check_targets.json"))
out["targets"] = len(ours)
out["targets_equal"] = sorted(map(key, ours)) == sorted(map(key, theirs))
ev = os.path.join(D, "_check_eval")
for tag in ("gt", "rot30"):
    for err in ("mssd", "mspd"):
        run = lambda script, *a: subprocess.run(
            [sys.executable, os.path.join(tk, "scripts", script), *a, f"--eval_path={ev}",
             f"--datasets_path={D}"], env=env, check=True, capture_output=True)
        run("eval_calc_errors.py", f"--error_type={err}", "--num_workers=1",
            f"--result_filenames={tag}_{name}-train-pbr.csv", f"--results_path={res}")
        (d,) = glob.glob(os.path.join(ev, f"{tag}_{name}-train-pbr", f"error={err}*"))
        run("eval_calc_scores.py", f"--error_dir_paths={os.path.relpath(d, ev)}")
        (f,) = glob.glob(os.path.join(d, "scores*.json"))
        out[f"{tag}_{err}_recall"] = json.load(open(f))["recall"]
print(json.dumps(out))
'''


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("dest", type=Path, help="a `scenegen export bop` folder")
    ap.add_argument("--toolkit", type=Path, required=True, help="a bop_toolkit checkout")
    ap.add_argument("--python", default=sys.executable, help="a Python with its dependencies")
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from scenegen.export.bop_params import registration_lines

    dest = args.dest.resolve()
    with tempfile.TemporaryDirectory(prefix="bop-check-") as tmp:
        tk = Path(tmp) / "bop_toolkit"
        shutil.copytree(args.toolkit, tk, ignore=shutil.ignore_patterns(".git"))
        params = tk / "bop_toolkit_lib" / "dataset_params.py"
        params.write_text(params.read_text() + "\n" + "\n".join(registration_lines(dest)) + "\n")
        run = subprocess.run([args.python, "-c", INNER, str(tk), str(dest.parent), dest.name],
                             capture_output=True, text=True)
    for scratch in ("_check_results", "_check_eval"):
        shutil.rmtree(dest.parent / scratch, ignore_errors=True)
    if run.returncode:
        sys.exit(f"the toolkit failed on {dest}:\n{run.stderr[-3000:]}")
    out = json.loads(run.stdout.strip().splitlines()[-1])
    print(json.dumps(out, indent=1))
    ok = (out["targets_equal"] and out["gt_mssd_recall"] == 1.0 and out["gt_mspd_recall"] == 1.0
          and out["rot30_mssd_recall"] < 1.0)
    print("the toolkit reads and scores the export as expected" if ok else "NOT as expected")
    return out


if __name__ == "__main__":
    main()
