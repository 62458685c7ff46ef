"""A BOP export checked by the BOP toolkit's own code, at the pinned commit, unedited.

The toolkit is on no registry: `make install-bop-toolkit` installs it from
../shared/thirdparty/ into .venv-bop (editable, with its own dependencies and pycocotools).
Without that archive (a user's clone) this file skips, saying so; in CI it runs. Every
script runs through scenegen/export/bop/toolkit/eval_driver.py, which registers the export the way
the two printed lines would, so nothing of the toolkit is edited; the one script without
command-line options (enumerate_test_targets.py) runs as a copy with its `p` set, as its
own docs say to use it.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from scenegen.export.bop.toolkit import eval as bop_eval

ROOT = Path(__file__).resolve().parents[1]
TARBALL = ROOT.parent / "shared" / "thirdparty" / "bop_toolkit-cea62d6.tar.gz"
PYTHON = ROOT / ".venv-bop" / "bin" / "python"
NAME = "sgci"  # the export's folder name: its BOP dataset name (no _ or -)

pytestmark = [
    pytest.mark.blender,
    pytest.mark.skipif(not TARBALL.is_file(),
                       reason=f"{TARBALL} absent (a clone without ../shared): the BOP "
                              f"toolkit is on no registry"),
    pytest.mark.skipif(TARBALL.is_file() and not PYTHON.is_file(),
                       reason="the BOP toolkit is not installed: make install-bop-toolkit"),
]


@pytest.fixture(scope="module")
def export(tmp_path_factory, small_config, three_demo_models):
    """One scene of three demo parts in metric size, 4 cameras at 160 x 120, exported."""
    from scenegen.config import RunOptions
    from scenegen.export.bop import export_bop
    from scenegen.pipeline import build

    root = tmp_path_factory.mktemp("boptk")
    models, labels = three_demo_models(root / "models")
    cfg = small_config(width=160, height=120)
    cfg.dataset.scenes, cfg.dataset.shard_size = 1, 1
    cfg.cameras.n_oblique, cfg.cameras.n_overhead = 3, 1
    cfg.scene.objects_min, cfg.scene.objects_max = 3, 3
    cfg.output.frames = True
    cfg.catalog.scale_policy = "none"
    rep = build(cfg, root / "ds", models_dir=models, labels_path=labels, workers=2,
                run=RunOptions(progress_bars=False))
    assert rep.ok, rep.failures
    dest = root / "bop" / NAME
    export_bop(root / "ds", dest, progress=False)
    return dest


def _toolkit() -> Path:
    return bop_eval.toolkit_of(str(PYTHON))


def _script_with(tk: Path, script: str, folder: Path, values: dict[str, str]) -> Path:
    """A copy of one of the toolkit's scripts with its `p` values replaced (for the scripts
    without command-line options, as their docs say to use them)."""
    src = (tk / "scripts" / script).read_text()
    for a, b in values.items():
        assert a in src, (script, a)
        src = src.replace(a, b)
    path = folder / script
    path.write_text(src)
    return path


def _run(cmds: list, exports: list[Path], log: Path) -> None:
    bop_eval.run_scripts(str(PYTHON), cmds, exports, log, cwd=_toolkit())


LOADERS = r'''
import json, sys
from bop_toolkit_lib import dataset_params, inout
D, name, out = sys.argv[1], sys.argv[2], sys.argv[3]
sp = dataset_params.get_split_params(D, name, "train", "pbr")
mp = dataset_params.get_model_params(D, name, "eval")
n_gt = n_im = 0
for sid in sp["scene_ids"]:
    gt = inout.load_scene_gt(sp["scene_gt_tpath"].format(scene_id=sid))
    cams = inout.load_scene_camera(sp["scene_camera_tpath"].format(scene_id=sid))
    info = inout.load_json(sp["scene_gt_info_tpath"].format(scene_id=sid), keys_to_int=True)
    for im_id, gts in gt.items():
        rgb = inout.load_im(sp["rgb_tpath"].format(scene_id=sid, im_id=im_id))
        depth = inout.load_depth(sp["depth_tpath"].format(scene_id=sid, im_id=im_id))
        assert rgb.shape[:2] == depth.shape == tuple(sp["im_size"][::-1])
        assert len(info[im_id]) == len(gts) and "cam_K" in cams[im_id]
        for k in range(len(gts)):
            inout.load_im(sp["mask_visib_tpath"].format(scene_id=sid, im_id=im_id, gt_id=k))
        n_gt += len(gts)
        n_im += 1
for oid in mp["obj_ids"]:
    inout.load_ply(mp["model_tpath"].format(obj_id=oid))
json.dump({"images": n_im, "gt": n_gt, "obj_ids": mp["obj_ids"]}, open(out, "w"))
'''


def test_the_toolkit_loads_enumerates_and_scores_the_export(export, tmp_path):
    tk, log = _toolkit(), tmp_path / "toolkit.log"
    loaders = tmp_path / "loaders.py"
    loaders.write_text(LOADERS)
    # enumerate_test_targets.py has no options: a copy with its `p` set to this dataset
    enum = _script_with(tk, "enumerate_test_targets.py", tmp_path, {
        '"dataset": "tudl"': f'"dataset": "{NAME}"',
        '"dataset_split": "test"': '"dataset_split": "train"',
        '"test_targets_bop19.json"': '"theirs_targets.json"'})
    results = tmp_path / "results"
    coco = export / "train_pbr" / "000000" / "scene_gt_coco.json"
    ours_coco = json.loads(coco.read_text())
    _run([[str(loaders), [str(export.parent), NAME, str(tmp_path / "loaded.json")]],
          [str(enum), []],
          # the toolkit's perfect results: split "train", split type None; from each targets file
          [str(tk / "scripts" / "create_pose_results_file_from_gt.py"),
           [f"--dataset={NAME}", "--split=train", "--targets_filename=test_targets_bop19.json",
            f"--results_path={results}"]],
          [str(tk / "scripts" / "create_pose_results_file_from_gt.py"),
           [f"--dataset={NAME}", "--split=train", "--results_name=gt24",
            f"--results_path={results}"]],
          # the toolkit's COCO file of every image, over ours (put back below)
          [str(tk / "scripts" / "calc_gt_coco.py"),
           [f"--dataset={NAME}", "--dataset_split=train", "--use_all_gt",
            f"--datasets_path={export.parent}"]]], [export], log)
    theirs_coco = json.loads(coco.read_text())
    coco.write_text(json.dumps(ours_coco))
    assert ours_coco["annotations"] and ours_coco["annotations"] == theirs_coco["annotations"]
    assert ours_coco["categories"] == theirs_coco["categories"]
    assert ([{**i, "date_captured": ""} for i in theirs_coco["images"]] == ours_coco["images"])
    _read_by_pycocotools(coco)
    info = json.loads((export / "dataset_info.json").read_text())
    assert info["name"] == NAME and info["splits"]["train_pbr"]["images"] == 4
    loaded = json.loads((tmp_path / "loaded.json").read_text())
    scene_gt = json.loads((export / "train_pbr" / "000000" / "scene_gt.json").read_text())
    assert loaded["images"] == len(scene_gt) == 4
    assert loaded["gt"] == sum(map(len, scene_gt.values()))

    def key(t):
        return t["scene_id"], t["im_id"], t["obj_id"], t["inst_count"]

    ours = json.loads((export / "test_targets_bop19.json").read_text())
    theirs = json.loads((export / "theirs_targets.json").read_text())
    assert ours and list(map(key, ours)) == list(map(key, theirs))

    gt = results / f"gt-results_{NAME}-train_pose.csv"
    n_gt = len(gt.read_text().strip().splitlines()) - 1
    # bop24 targets name the images with an instance 10 % visible: here every image, so the
    # results hold every ground-truth pose, as bop19's (min_visib_gt 0) do
    assert len((results / f"gt24_{NAME}-train_pose.csv").read_text().strip().splitlines()) - 1 \
        == n_gt == loaded["gt"]
    # its results hold every instance, an unseen one too (visib_fract 0): of two instances
    # of one object with one target between them, the scores may match the unseen one and
    # miss the seen (its --min_visib_gt is read as a string and cannot be set): keep the
    # instances that are targets, at least 10 % visible
    gt = _visible_only(gt, results / f"gt_{NAME}-train.csv", export)
    sym = _with_rotation(gt, results / f"sym_{NAME}-train.csv", export, symmetry=True)
    rot = _with_rotation(gt, results / f"rot30_{NAME}-train.csv", export, symmetry=False)
    run = subprocess.run([sys.executable, "-m", "scenegen", "export", "bop-eval", str(export),
                          str(gt), str(sym), str(rot), "--python", str(PYTHON),
                          "--eval-dir", str(tmp_path / "eval")],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr[-3000:]
    scores = {p.parent.name: json.loads(p.read_text())
              for p in (tmp_path / "eval").glob("*/scores_bop19.json")}
    for name in (gt.stem, sym.stem):
        for e in ("vsd", "mssd", "mspd"):
            assert scores[name][f"bop19_average_recall_{e}"] == 1.0, (name, scores[name])
    # MSPD is in pixels (thresholds 5-50 px at 640 wide, scaled to 1.25-12.5 here): a 30
    # degree turn of a 2 cm part moves it a few pixels; VSD and MSSD see it plainly
    for e in ("vsd", "mssd", "mspd"):
        assert scores[rot.stem][f"bop19_average_recall_{e}"] < 0.9, scores[rot.stem]
    assert scores[rot.stem]["bop19_average_recall"] < 0.6, scores[rot.stem]
    assert f"{gt.stem}: average_recall_vsd 1.0000" in run.stdout


def _visible_only(src: Path, dst: Path, export: Path) -> Path:
    lines = src.read_text().strip().splitlines()
    keep = [lines[0]]
    seen: dict = {}
    for line in lines[1:]:
        sid, im, oid = (int(v) for v in line.split(",")[:3])
        folder = export / "train_pbr" / f"{sid:06d}"
        if sid not in seen:
            seen[sid] = (json.loads((folder / "scene_gt.json").read_text()),
                         json.loads((folder / "scene_gt_info.json").read_text()))
        gts, infos = seen[sid][0][str(im)], seen[sid][1][str(im)]
        R = np.array(line.split(",")[4].split(), float)
        k = int(np.argmin([np.abs(np.asarray(g["cam_R_m2c"]) - R).max() + 1e3 * (
            g["obj_id"] != oid) for g in gts]))
        if infos[k]["visib_fract"] >= 0.1:
            keep.append(line)
    dst.write_text("\n".join(keep) + "\n")
    return dst


def _read_by_pycocotools(path: Path) -> None:
    """pycocotools (in the toolkit's venv) reads the COCO file, and each annotation's mask is
    its mask_visib image."""
    check = r'''
import sys, imageio.v3 as iio
from pycocotools.coco import COCO
c = COCO(sys.argv[1])
assert sorted(c.getCatIds()) == sorted(k["id"] for k in c.dataset["categories"])
for a in c.loadAnns(c.getAnnIds()):
    m = c.annToMask(a).astype(bool)
    assert m.sum() == a["area"], a["id"]
print(len(c.getAnnIds()))
'''
    run = subprocess.run([str(PYTHON), "-c", check, str(path)], capture_output=True, text=True)
    assert run.returncode == 0 and int(run.stdout.split()[-1]) > 0, run.stderr[-2000:]


def _with_rotation(src: Path, dst: Path, export: Path, symmetry: bool) -> Path:
    """The results of `src` with each model turned in its own frame: by one of its
    symmetries (models_info.json: the same pose to every error), or by 30 degrees about X."""
    info = json.loads((export / "models" / "models_info.json").read_text())
    c, s = np.cos(np.radians(30)), np.sin(np.radians(30))
    turn = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    lines = src.read_text().strip().splitlines()
    out, turned = [lines[0]], 0
    for line in lines[1:]:
        f = line.split(",")
        R = np.array(f[4].split(), float).reshape(3, 3)
        P = turn
        if symmetry:
            syms = info[f[2]].get("symmetries_discrete") or []
            P = np.reshape(syms[0], (4, 4))[:3, :3] if syms else np.eye(3)
            turned += bool(syms)
        f[4] = " ".join(map(str, (R @ P).ravel()))
        out.append(",".join(f))
    if symmetry:
        assert turned, "no part of the scene has a discrete symmetry"
    dst.write_text("\n".join(out) + "\n")
    return dst


def test_the_toolkits_masks_match_the_exports_after_the_half_pixel_shift(export, tmp_path):
    """calc_gt_masks and calc_gt_info on a copy whose cam_K puts pixel centres where the
    toolkit's renderer samples them (cx, cy + 0.5): mask and mask_visib as ours (IoU >= 0.99),
    and px_count_all as ours."""
    name = "sgshift"
    copy = tmp_path / name
    shutil.copytree(export, copy, ignore=shutil.ignore_patterns("mask", "mask_visib"))
    params = json.loads((copy / "bop_dataset_params.json").read_text())
    (copy / "bop_dataset_params.json").write_text(json.dumps({**params, "name": name}))
    cams_path = copy / "train_pbr" / "000000" / "scene_camera.json"
    cams = json.loads(cams_path.read_text())
    for cam in cams.values():
        cam["cam_K"][2] += 0.5
        cam["cam_K"][5] += 0.5
    cams_path.write_text(json.dumps(cams))
    tk = _toolkit()
    info = _script_with(tk, "calc_gt_info.py", tmp_path, {
        '"dataset": "xyzibd"': f'"dataset": "{name}"',
        '"dataset_split": "test"': '"dataset_split": "train"',
        '"modality": "rgb"': '"modality": None', '"sensor": "realsense"': '"sensor": None'})
    _run([[str(tk / "scripts" / "calc_gt_masks.py"),
           [f"--dataset={name}", "--dataset_split=train", f"--datasets_path={tmp_path}"]],
          [str(info), []]], [copy], tmp_path / "masks.log")
    ious = {"mask": [], "mask_visib": []}
    import cv2

    for sub in ious:
        for p in sorted((export / "train_pbr" / "000000" / sub).glob("*.png")):
            a = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE) > 0
            b = cv2.imread(str(copy / "train_pbr" / "000000" / sub / p.name),
                           cv2.IMREAD_GRAYSCALE) > 0
            if (a | b).any():
                ious[sub].append((a & b).sum() / (a | b).sum())
    for sub, values in ious.items():
        assert values and min(values) >= 0.99, (sub, sorted(values)[:5])
    ours = json.loads((export / "train_pbr" / "000000" / "scene_gt_info.json").read_text())
    theirs = json.loads((copy / "train_pbr" / "000000" / "scene_gt_info.json").read_text())
    for im in ours:
        for a, b in zip(ours[im], theirs[im]):
            assert abs(a["px_count_all"] - b["px_count_all"]) <= max(2, 0.01 * b["px_count_all"])


WDS_LOADER = r'''
import json, sys
from pathlib import Path
import numpy as np
from bop_toolkit_lib.dataset import bop_webdataset
folder, out, suffix = Path(sys.argv[1]), sys.argv[2], sys.argv[3]
key_to_shard = json.loads((folder / "key_to_shard.json").read_text())
arrays = {}
for key, n in sorted(key_to_shard.items()):
    im = bop_webdataset.load_image_data(folder / f"shard-{n:06d}.tar", key, load_rgb=True,
                                        load_depth=True, load_mask=True, load_mask_visib=True,
                                        load_gt=True, load_gt_info=True, rgb_suffix=suffix)
    arrays[f"{key}/rgb"] = im["im_rgb"]
    arrays[f"{key}/depth"] = im["im_depth"]
    arrays[f"{key}/mask"] = im["mask"]
    arrays[f"{key}/mask_visib"] = im["mask_visib"]
    arrays[f"{key}/K"] = np.asarray(im["camera"]["cam_K"], float).reshape(3, 3)
    arrays[f"{key}/obj_id"] = np.array([g["obj_id"] for g in im["gt"]])
    arrays[f"{key}/R"] = np.stack([g["cam_R_m2c"] for g in im["gt"]])
    arrays[f"{key}/t"] = np.stack([np.ravel(g["cam_t_m2c"]) for g in im["gt"]])
    arrays[f"{key}/visib_fract"] = np.array([g["visib_fract"] for g in im["gt_info"]])
np.savez(out, **arrays)
'''


def _toolkit_reads(folder: Path, out: Path, suffix: str = ".jpg") -> dict:
    script = out.with_suffix(".py")
    script.write_text(WDS_LOADER)
    res = subprocess.run([str(PYTHON), str(script), str(folder), str(out), suffix],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    with np.load(out) as z:
        return {k: z[k] for k in z.files}


def test_the_webdataset_export_reads_as_the_toolkits_own_conversion_of_the_bop_export(
        export, tmp_path):
    """`export webdataset` (4 images, 3 a shard: 2 tars) read by the toolkit's
    bop_webdataset.load_image_data, key by key, equals what the toolkit's own converters
    (convert_scenewise_to_imagewise, then convert_imagewise_to_webdataset) make of the same
    dataset's `export bop`: the same keys, RGB bytes, depth, masks, poses and K; and it
    agrees with the dataset's frames (visible masks = the instance pass, poses = the
    scene's). A shuffled export holds the same samples in another order, the same on a
    second run."""
    import tarfile

    from scenegen import cli
    from scenegen.export.webdataset import export_webdataset
    from scenegen.scene.cameras import camera_arrays
    from scenegen.scene.spec import model_to_camera
    from scenegen.store import parquet, paths
    from scenegen.store.images import decode_raw

    ds = export.parents[1] / "ds"
    ours = tmp_path / "wds"
    counts = export_webdataset(ds, ours, per_shard=3, progress=False)
    assert counts["images"] == 4 and counts["shards"] == 2
    assert sorted(p.name for p in ours.glob("shard-*.tar")) == ["shard-000000.tar",
                                                               "shard-000001.tar"]
    imw, theirs = tmp_path / "imw", tmp_path / "twds"
    imw.mkdir()
    tk = _toolkit()
    for mod, args in (("convert_scenewise_to_imagewise",  # its --nprocs 0 path is broken
                       ["--input", str(export / "train_pbr"), "--output", str(imw),
                        "--nprocs", "1"]),
                      ("convert_imagewise_to_webdataset",
                       ["--input", str(imw), "--output", str(theirs), "--maxcount", "3"])):
        res = subprocess.run([str(PYTHON), "-m", f"bop_toolkit_lib.dataset.{mod}", *args],
                             capture_output=True, text=True, cwd=tk, timeout=600)
        assert res.returncode == 0, (mod, res.stderr[-3000:])
    a = _toolkit_reads(ours, tmp_path / "ours.npz")
    b = _toolkit_reads(theirs, tmp_path / "theirs.npz")
    assert sorted(a) == sorted(b) and len(a) == 4 * 9
    for k in a:
        if k.endswith(("/R", "/t", "/K", "/visib_fract")):
            np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-6, err_msg=k)
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    # the same images as the dataset's frames, by BOP's definitions
    spec = json.loads(parquet.read(paths.shard_path(ds, paths.SCENES, 0))[0]["spec"])
    frames = parquet.read(paths.shard_path(ds, paths.FRAMES, 0))
    cams = {c["index"]: c for c in spec["cameras"]}
    for f in frames:
        key = f"000000_{f['camera_index']:06d}"
        cam = cams[f["camera_index"]]
        instance = decode_raw(f["instance"])
        depth_mm = decode_raw(f["depth"]).astype(np.float32) * f["depth_scale_mm"]
        np.testing.assert_allclose(a[f"{key}/depth"], depth_mm, rtol=1e-6)
        np.testing.assert_allclose(a[f"{key}/K"], camera_arrays(cam)[0], atol=1e-9)
        for i, obj in enumerate(spec["objects"]):
            np.testing.assert_array_equal(a[f"{key}/mask_visib"][i],
                                          instance == obj["instance_index"] + 1)
            assert (a[f"{key}/mask"][i] >= a[f"{key}/mask_visib"][i]).all()
            R, t = model_to_camera(obj, cam)
            np.testing.assert_allclose(a[f"{key}/R"][i], R, atol=1e-6)
            np.testing.assert_allclose(a[f"{key}/t"][i], t * 1000.0, atol=1e-6)
    # a shuffled export: the same samples in a seeded order, the same bytes twice
    shuf1, shuf2 = tmp_path / "s1", tmp_path / "s2"
    assert cli.main(["export", "webdataset", str(ds), str(shuf1), "--shuffle", "5",
                     "--per-shard", "3"]) == 0
    export_webdataset(ds, shuf2, shuffle=5, per_shard=3, progress=False)
    for name in ("shard-000000.tar", "shard-000001.tar", "key_to_shard.json"):
        assert (shuf1 / name).read_bytes() == (shuf2 / name).read_bytes(), name
    with tarfile.open(shuf1 / "shard-000000.tar") as t1, \
            tarfile.open(ours / "shard-000000.tar") as t0:
        assert t1.getnames() != t0.getnames()
    c = _toolkit_reads(shuf1, tmp_path / "shuf.npz")
    assert sorted(c) == sorted(a)
    for k in a:
        np.testing.assert_array_equal(a[k], c[k], err_msg=k)
