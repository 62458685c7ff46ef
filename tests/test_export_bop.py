"""BOP in and out: `scenegen export bop` of a build with whole frames, read back by a small
reader written here from the BOP format description (JSON files, 16-bit depth PNG, 0/255
masks, PLY models in mm), never by scenegen's own code; stable obj ids; BOP model folders in."""

import collections
import hashlib
import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import trimesh
from conftest import _paused, _wait_for_pause
from scipy.spatial import cKDTree

from scenegen import catalog, cli, dataset
from scenegen.config import Config, RunOptions
from scenegen.export.bop import SPLIT
from scenegen.pipeline import build
from scenegen.posemath import symmetry

QUIET = RunOptions(progress_bars=False)

pytestmark = [pytest.mark.blender, pytest.mark.slow]


def _read_json(path: Path) -> dict:
    return {int(k): v for k, v in json.loads(path.read_text()).items()}


def _silhouette(pts_mm, faces, K, R, t, W, H) -> np.ndarray:
    """The model's projected triangles filled at pixel centres (this test's own raster)."""
    pc = pts_mm @ R.T + t
    uv = (pc @ K.T)[:, :2] / pc[:, 2:3]
    out = np.zeros((H, W), np.uint8)
    for tri in np.round(uv[faces] * 16).astype(np.int32):
        cv2.fillConvexPoly(out, tri, 1, lineType=cv2.LINE_8, shift=4)
    return out.astype(bool)


@pytest.fixture(scope="module")
def exported(tmp_path_factory, small_config, three_demo_models):
    root = tmp_path_factory.mktemp("bop")
    models, labels = three_demo_models(root / "models")
    cfg = small_config(width=160, height=120)
    cfg.dataset.scenes, cfg.dataset.shard_size = 2, 1
    cfg.output.frames = True
    cfg.catalog.scale_policy = "none"  # metric size: the CAD's own millimetres
    rep = build(cfg, root / "ds", models_dir=models, labels_path=labels, workers=1, run=QUIET)
    assert rep.ok, rep.failures
    assert cli.main(["export", "bop", str(root / "ds"), str(root / "bop")]) == 0
    return cfg, root / "ds", root / "bop", models


def test_every_gt_pose_projects_the_model_onto_its_masks_and_depth(exported):
    cfg, ds_dir, bop, _ = exported
    cam = json.loads((bop / "camera.json").read_text())
    W, H = cam["width"], cam["height"]
    info = _read_json(bop / "models" / "models_info.json")
    meshes = {oid: trimesh.load(bop / "models" / f"obj_{oid:06d}.ply", process=False)
              for oid in info}
    for oid, m in meshes.items():  # metric size kept: diameters as the source files' mm
        assert abs(np.linalg.norm(m.extents) - np.linalg.norm(m.bounding_box.extents)) < 1e-6
        assert info[oid]["diameter"] > 10.0  # millimetres, not metres
    (scene,) = sorted((bop / "train_pbr").iterdir())
    sc, sg = _read_json(scene / "scene_camera.json"), _read_json(scene / "scene_gt.json")
    si = _read_json(scene / "scene_gt_info.json")
    checked = 0
    for im_id, gts in sg.items():
        K = np.array(sc[im_id]["cam_K"]).reshape(3, 3)
        depth = cv2.imread(str(scene / "depth" / f"{im_id:06d}.png"), cv2.IMREAD_UNCHANGED)
        assert depth.dtype == np.uint16 and depth.shape == (H, W)
        depth_mm = depth * sc[im_id]["depth_scale"]
        assert cv2.imread(str(scene / "rgb" / f"{im_id:06d}.jpg")).shape == (H, W, 3)
        for gt_id, gt in enumerate(gts):
            R, t = np.array(gt["cam_R_m2c"]).reshape(3, 3), np.array(gt["cam_t_m2c"])
            assert 100.0 < np.linalg.norm(t) < 3000.0  # millimetres
            name = f"{im_id:06d}_{gt_id:06d}.png"
            visib = cv2.imread(str(scene / "mask_visib" / name), cv2.IMREAD_GRAYSCALE) > 127
            whole = cv2.imread(str(scene / "mask" / name), cv2.IMREAD_GRAYSCALE) > 127
            m = meshes[gt["obj_id"]]
            sil = _silhouette(np.asarray(m.vertices), np.asarray(m.faces), K, R, t, W, H)
            g = si[im_id][gt_id]
            # scene_gt_info recomputed from the masks
            assert g["px_count_visib"] == visib.sum()
            assert g["px_count_valid"] == ((depth > 0) & whole).sum()
            assert g["px_count_all"] >= whole.sum()
            assert abs(g["visib_fract"] - g["px_count_visib"] / max(g["px_count_all"], 1)) < 1e-9
            ys, xs = np.nonzero(visib)
            if len(xs):
                assert g["bbox_visib"] == [xs.min(), ys.min(), xs.max() - xs.min(), ys.max() - ys.min()]
                ys, xs = np.nonzero(whole)
                if xs.min() > 0 and ys.min() > 0 and xs.max() < W - 1 and ys.max() < H - 1:
                    assert g["bbox_obj"] == [xs.min(), ys.min(), xs.max() - xs.min(),
                                             ys.max() - ys.min()]  # not truncated: the mask's box
            else:
                assert g["bbox_visib"] == [-1, -1, -1, -1]
            assert (visib <= whole).all()
            if whole.sum() < 30:
                continue
            # the pose projects the model onto its silhouette (they differ only on its
            # one-pixel rim, where rasterisation rules differ), and the visible mask lies on it
            k = np.ones((3, 3), np.uint8)
            rim = (cv2.dilate(whole.astype(np.uint8), k) > 0) & ~(cv2.erode(whole.astype(np.uint8), k) > 0)
            assert not ((sil ^ whole) & ~rim).any(), (im_id, gt_id)
            assert (sil & whole).sum() > 0.5 * whole.sum()
            grown = cv2.dilate(sil.astype(np.uint8), k).astype(bool)
            assert not (visib & ~grown).any()
            # depth agrees with the pose: visible pixels back-projected land on the surface
            vv, uu = np.nonzero(visib & (depth > 0))
            pick = np.linspace(0, len(uu) - 1, min(60, len(uu))).astype(int)
            z = depth_mm[vv[pick], uu[pick]]
            rays = np.linalg.inv(K) @ np.stack([uu[pick], vv[pick], np.ones(len(pick))])
            pts_cam = (rays * z).T
            pts_model = (pts_cam - t) @ R
            surface = trimesh.sample.sample_surface(m, 20000, seed=0)[0]
            dist, _ = cKDTree(surface).query(pts_model)
            assert np.median(dist) < 0.01 * info[gt["obj_id"]]["diameter"] + 0.5, np.median(dist)
            checked += 1
    assert checked >= 3


def test_folders_group_scenes_as_bop_does_with_every_file_the_toolkit_reads(exported, tmp_path,
                                                                            monkeypatch):
    """Two scenes of 3 cameras in one folder at im_ids 0-5 (3 scenes a folder: two folders);
    test targets as the toolkit's enumerate_test_targets.py defines them; models_eval the
    same surface remeshed with vertices on it, evenly about 1/60 of the diameter apart; the
    dataset_params entry answers for this dataset and passes other names on."""
    import runpy

    from scenegen.export.bop import params as bop_params
    from scenegen.export.bop import scenes as bop_scenes

    _, ds_dir, bop, _ = exported
    (folder,) = sorted((bop / SPLIT).iterdir())
    sg, si = _read_json(folder / "scene_gt.json"), _read_json(folder / "scene_gt_info.json")
    assert sorted(sg) == sorted(_read_json(folder / "scene_camera.json")) == list(range(6))
    assert sorted(p.name for p in (folder / "rgb").iterdir()) == [f"{i:06d}.jpg" for i in range(6)]
    want = [{"scene_id": 0, "im_id": im, "obj_id": oid, "inst_count": n}
            for im in sorted(sg) for oid, n in collections.Counter(
                g["obj_id"] for g, i in zip(sg[im], si[im]) if i["visib_fract"] >= 0.1).items()]
    assert json.loads((bop / "test_targets_bop19.json").read_text()) == want and want
    info = _read_json(bop / "models_eval" / "models_info.json")
    for oid in info:
        a = trimesh.load(bop / "models" / f"obj_{oid:06d}.ply", process=False)
        b = trimesh.load(bop / "models_eval" / f"obj_{oid:06d}.ply", process=False)
        s = info[oid]["diameter"] / 60
        _, off, _ = trimesh.proximity.closest_point(a, b.vertices)  # every vertex on it (to
        assert off.max() < 1e-6 * info[oid]["diameter"]  # PLY's float32)
        assert abs(b.area - a.area) < 0.02 * a.area and np.abs(b.bounds - a.bounds).max() < s
        even = a.area / (np.sqrt(3) / 2 * s * s)  # vertices a triangular grid of pitch s has
        assert 0.7 * even < len(b.vertices) < 2 * even, (len(b.vertices), even)
        gap = cKDTree(b.vertices).query(b.vertices, k=2)[0][:, 1]
        assert 0.5 * s < np.median(gap) < 1.5 * s
        angles = trimesh.triangles.angles(b.vertices[b.faces])
        assert np.mean(angles.min(axis=1) < np.radians(5)) < 0.05  # few slivers
    entry = runpy.run_path(str(bop / "bop_dataset_params.py"))
    ns = {"get_model_params": lambda *a, **k: "theirs", "get_split_params": lambda *a, **k: "theirs"}
    entry["register"](ns)
    name = bop.name
    model = ns["get_model_params"](str(bop.parent), name, "eval")
    assert model["obj_ids"] == sorted(info) and model["models_info_path"] == str(
        bop / "models_eval" / "models_info.json")
    assert model["symmetric_obj_ids"] == sorted(
        o for o, v in info.items() if v.get("symmetries_discrete") or v.get("symmetries_continuous"))
    split = ns["get_split_params"](str(bop.parent), name, "train", "pbr")
    assert split["scene_ids"] == [0] and split["im_size"] == (160, 120)
    assert Path(split["rgb_tpath"].format(scene_id=0, im_id=5)).exists()
    assert Path(split["mask_visib_tpath"].format(scene_id=0, im_id=5, gt_id=0)).exists()
    lo, hi = split["depth_range"]
    assert 0 < lo < hi < 3000
    assert ns["get_split_params"](str(bop.parent), "lm", "test") == "theirs"
    with pytest.raises(ValueError, match="one split"):
        ns["get_split_params"](str(bop.parent), name, "test")
    # the entry is data: the loader is the same file in every export, the values are JSON
    assert (bop / "bop_dataset_params.py").read_bytes() == bop_params.LOADER.read_bytes()
    values = json.loads((bop / "bop_dataset_params.json").read_text())
    assert values["name"] == name and values["obj_ids"] == sorted(info)
    assert values["registration"] == bop_params.registration_lines(bop)
    monkeypatch.setattr(bop_scenes, "IMAGES_PER_FOLDER", 3)
    assert cli.main(["export", "bop", str(ds_dir), str(tmp_path / "three")]) == 0
    for k in (0, 1):
        assert sorted(_read_json(tmp_path / "three" / SPLIT / f"{k:06d}" / "scene_gt.json")) == [0, 1, 2]


def test_the_export_is_resumable_and_refuses_a_build_without_frames(exported, tiny_build,
                                                                     tmp_path, capsys):
    _, ds_dir, bop, _ = exported
    assert cli.main(["export", "bop", str(ds_dir), str(bop)]) == 0
    assert "0 scenes written, 2 already there" in capsys.readouterr().out
    _, plain, *_ = tiny_build
    assert cli.main(["export", "bop", str(plain), str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "output.frames=true" in err[0], err


def test_qa_and_reader_work_on_a_dataset_with_frames(exported, tmp_path):
    _, ds_dir, _, _ = exported
    ds = dataset.open(ds_dir)
    assert len(ds) > 0 and ds[0]["obj_id"] >= 1
    assert cli.main(["qa", str(ds_dir), "--out", str(tmp_path / "qa")]) == 0


def test_obj_ids_never_change_when_models_are_added_or_removed(tmp_path):
    src, cat = tmp_path / "models", tmp_path / "cat"
    src.mkdir()
    cfg = Config().catalog
    cfg.estimate_symmetry = False
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", src / "m_nut.ply")
    shutil.copy(catalog.DEMO_DIR / "plain_washer.ply", src / "z_washer.ply")

    results = []

    def ids():
        results.append(catalog.ingest(src, cat, cfg, progress=False))
        return {r.source_path: r.obj_id for r in results[-1].ok}

    first = ids()
    assert sorted(first.values()) == [1, 2]
    shutil.copy(catalog.DEMO_DIR / "l_bracket.ply", src / "a_bracket.ply")  # sorts first
    second = ids()
    assert {k: second[k] for k in first} == first and second["a_bracket.ply"] == 3
    assert results[-1].cached == 2 and results[-1].added == 1 and not results[-1].removed
    (src / "m_nut.ply").unlink()
    shutil.copy(catalog.DEMO_DIR / "dowel_pin.ply", src / "b_pin.ply")
    third = ids()
    assert third["b_pin.ply"] == 4 and first["m_nut.ply"] not in third.values()
    res = results[-1]  # the removal reported, with its obj_id and what it does to datasets
    assert [(s, o) for s, _, o in res.removed] == [("m_nut.ply", first["m_nut.ply"])]
    line = next(ln for ln in res.summary().splitlines() if "removed" in ln)
    assert "m_nut.ply (obj_id 1)" in line and "stay reserved" in line and "stale" in line
    info = json.loads((cat / "models_info.json").read_text())
    assert sorted(map(int, info)) == sorted(third.values())


def test_a_bop_model_folder_is_read_in_mm_with_its_ids_and_symmetries(tmp_path):
    bop = tmp_path / "bop_models"
    bop.mkdir()
    labels = json.loads(catalog.DEMO_LABELS.read_text())["models"]
    info = {}
    for oid, name in ((3, "hex_nut.ply"), (7, "plain_washer.ply")):
        shutil.copy(catalog.DEMO_DIR / name, bop / f"obj_{oid:06d}.ply")  # the parts are in mm
        m = trimesh.load(catalog.DEMO_DIR / name)
        info[str(oid)] = {"diameter": float(np.linalg.norm(m.extents)),
                          **symmetry.to_bop(labels[name]["sym_orders"])}
    (bop / "models_info.json").write_text(json.dumps(info))
    cfg = Config().catalog
    cfg.estimate_symmetry = False
    cfg.units = "inch"  # a BOP folder is mm whatever the default
    cfg.scale_policy = "none"
    res = catalog.ingest(bop, tmp_path / "cat", cfg, progress=False)
    recs = {r.source_path: r for r in res.ok}
    assert {k: r.obj_id for k, r in recs.items()} == {"obj_000003.ply": 3, "obj_000007.ply": 7}
    for oid, name in ((3, "hex_nut.ply"), (7, "plain_washer.ply")):
        r = recs[f"obj_{oid:06d}.ply"]
        assert r.sym_source == "label"
        assert r.sym_orders == symmetry.orders_to_ints(labels[name]["sym_orders"])
        source_mm = trimesh.load(catalog.DEMO_DIR / name).extents
        assert np.allclose(sorted(np.asarray(r.extents) * 1000.0), sorted(source_mm), atol=1e-3)


def test_the_export_is_exact_or_refuses(exported, tmp_path, capsys):
    """Another dataset's DEST is refused (replaced with --force, none of its files left), a
    rebuilt frames shard is exported again, a missing one is one line."""
    from scenegen.pipeline.plan import manifest_from, read_plan
    from scenegen.store import parquet, paths
    from scenegen.store.manifest import write_manifest

    _, src, _, _ = exported
    ds = tmp_path / "ds"
    shutil.copytree(src, ds)
    dest = tmp_path / "bop"
    assert cli.main(["export", "bop", str(ds), str(dest)]) == 0
    first = {p.relative_to(dest) for p in dest.rglob("*") if p.is_file()}
    # an export of the first layout (a folder per scene, PNG): rewritten whole
    rec = json.loads((dest / "scenegen_export.json").read_text())
    del rec["layout"]
    (dest / "scenegen_export.json").write_text(json.dumps(rec))
    old = dest / SPLIT / "000001" / "rgb" / "000000.png"
    old.parent.mkdir(parents=True)
    old.write_bytes(b"x")
    assert cli.main(["export", "bop", str(ds), str(dest)]) == 0
    assert not old.exists()
    assert {p.relative_to(dest) for p in dest.rglob("*") if p.is_file()} == first
    # another dataset: here the same files under another config hash
    other = tmp_path / "other"
    shutil.copytree(src, other)
    man = json.loads((other / "manifest.json").read_text())
    man["config_hash"] = "0123456789abcdef"
    (other / "manifest.json").write_text(json.dumps(man))
    capsys.readouterr()
    assert cli.main(["export", "bop", str(other), str(dest)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds the export of another dataset" in err[0], err
    stray = dest / SPLIT / "000099" / "rgb" / "000000.png"
    stray.parent.mkdir(parents=True)
    stray.write_bytes(b"x")
    assert cli.main(["export", "bop", str(other), str(dest), "--force"]) == 0
    assert not stray.exists()
    assert {p.relative_to(dest) for p in dest.rglob("*") if p.is_file()} == first
    # a DEST of unrelated files is refused too
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("mine")
    assert cli.main(["export", "bop", str(ds), str(junk)]) == 2
    assert "not a scenegen export" in capsys.readouterr().err
    assert cli.main(["export", "bop", str(ds), str(dest), "--force"]) == 0
    # the frames shard rewritten (another valid file, as a rebuild writes): exported again
    frames = paths.shard_path(ds, paths.FRAMES, 0)
    rows = parquet.read(frames)
    info = parquet.file_info(frames)
    parquet.write(frames, rows, schema=parquet._file(frames).schema_arrow.remove_metadata(),
                  metadata={k: v for k, v in info["metadata"].items() if k != "schema_version"},
                  row_group_size=1)
    rec_path = paths.record_path(ds, 0)
    rec = json.loads(rec_path.read_text())
    rec["files"]["frames"] = {"bytes": frames.stat().st_size,
                              "sha256": hashlib.sha256(frames.read_bytes()).hexdigest()}
    rec_path.write_text(json.dumps(rec))
    write_manifest(ds, manifest_from(ds, read_plan(ds)))
    capsys.readouterr()
    assert cli.main(["export", "bop", str(ds), str(dest)]) == 0
    assert "1 scenes written, 1 already there" in capsys.readouterr().out
    # the scenes share a folder: the other scene's images and entries stay
    assert sorted(_read_json(dest / SPLIT / "000000" / "scene_gt.json")) == list(range(6))
    assert {p.relative_to(dest) for p in dest.rglob("*") if p.is_file()} == first
    # a missing frames shard: one line naming it, nothing else written
    frames.unlink()
    assert cli.main(["export", "bop", str(ds), str(tmp_path / "new")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "frames/shard-00000.parquet is missing" in err[0], err
    assert not (tmp_path / "new").exists()


# ---- who writes DEST, and what is complete: real processes, paused at named points --------

def _scenegen(*args, env=None, **kw):
    import subprocess
    import sys

    return subprocess.Popen([sys.executable, "-m", "scenegen", *map(str, args)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**__import__("os").environ, **(env or {})}, **kw)


def _files(dest: Path) -> dict[str, str]:
    """Every file of an export with its sha256 (the lock files aside: their holder's pid;
    the dataset entry names DEST's absolute path, so that path is taken out of it)."""
    return {str(p.relative_to(dest)): hashlib.sha256(
                p.read_bytes().replace(str(dest.resolve()).encode(), b"DEST")).hexdigest()
            for p in sorted(dest.rglob("*")) if p.is_file() and not p.name.endswith(".lock")}


def test_a_second_export_into_one_dest_is_refused_naming_the_first_or_waits(exported, tmp_path):
    _, ds, reference, _ = exported
    dest = tmp_path / "bop"
    first = _scenegen("export", "bop", ds, dest, env=_paused(tmp_path, "export-record", 8))
    _wait_for_pause(first, tmp_path, "export-record")
    second = _scenegen("export", "bop", ds, dest)
    out, err = second.communicate(timeout=120)
    assert second.returncode == 2, out + err
    line, = err.strip().splitlines()
    assert f"pid {first.pid}" in line and "scenegen export bop" in line and "--wait" in line, line
    waiting = _scenegen("export", "bop", ds, dest, "--wait")
    out, err = waiting.communicate(timeout=300)  # goes on once the first has finished
    assert waiting.returncode == 0 and "waiting for it" in err, out + err
    assert first.wait(timeout=60) == 0, first.communicate()
    assert _files(dest) == _files(reference)


@pytest.mark.parametrize("point, sig", [("export-record", "SIGKILL"), ("export-scene", "SIGINT"),
                                        ("export-scene", "SIGTERM")])
def test_an_export_stopped_at_any_moment_resumes_to_the_same_files(exported, tmp_path, point, sig):
    import signal

    _, ds, reference, _ = exported
    dest = tmp_path / "bop"
    proc = _scenegen("export", "bop", ds, dest, env=_paused(tmp_path, point))
    _wait_for_pause(proc, tmp_path, point)
    proc.send_signal(getattr(signal, sig))
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == {"SIGKILL": -9, "SIGINT": 130, "SIGTERM": 143}[sig], out + err
    if sig != "SIGKILL":
        assert "re-run the same command to resume" in err and "Traceback" not in err, err
    again = _scenegen("export", "bop", ds, dest)
    out, err = again.communicate(timeout=300)
    assert again.returncode == 0, out + err
    assert _files(dest) == _files(reference)
    assert not [p for p in dest.rglob(".*.tmp*")]


def test_export_qa_and_reader_refuse_a_dataset_whose_catalog_changed(exported, tmp_path, capsys):
    """`models ingest` into a built dataset with another scale policy: every shard is stale;
    export refuses in one line naming the fix, qa fails naming them, the reader refuses."""
    from scenegen.errors import StaleShardError

    _, src, _, models = exported
    ds = tmp_path / "ds"
    shutil.copytree(src, ds)
    assert cli.main(["models", "ingest", str(models), "--out", str(ds), "--set",
                     "catalog.scale_policy=fit", "--workers", "1"]) == 0
    capsys.readouterr()
    assert cli.main(["export", "bop", str(ds), str(tmp_path / "bop")]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert "2 of 2 shards are not complete" in line and "stale" in line, line
    assert "re-run the build command" in line and "--complete-only" in line, line
    assert not (tmp_path / "bop").exists()
    assert cli.main(["export", "bop", str(ds), str(tmp_path / "bop"), "--complete-only"]) == 2
    assert "no shard is complete" in capsys.readouterr().err
    assert cli.main(["qa", str(ds), "--sample", "5"]) == 1
    out = capsys.readouterr().out
    fail = next(ln for ln in out.splitlines() if "every built shard is current" in ln)
    assert fail.strip().startswith("FAIL") and "2 of 2 shards stale" in fail, out
    assert "shard 0 (scenes 0..0): stale" in fail and "re-run the build command" in fail, fail
    with pytest.raises(StaleShardError, match="built from a catalog|another catalog"):
        dataset.open(ds)


def test_export_complete_only_leaves_out_what_is_not_complete_and_records_it(exported, tmp_path,
                                                                            capsys):
    from scenegen.store import paths

    _, src, _, _ = exported
    ds = tmp_path / "ds"
    shutil.copytree(src, ds)
    paths.shard_path(ds, paths.CROPS, 1).write_bytes(b"damaged")  # shard 1 corrupt
    assert cli.main(["export", "bop", str(ds), str(tmp_path / "bop")]) == 2
    line, = capsys.readouterr().err.strip().splitlines()
    assert "shard 1 (scenes 1..1): corrupt: crops/shard-00001.parquet" in line, line
    assert cli.main(["export", "bop", str(ds), str(tmp_path / "bop"), "--complete-only"]) == 0
    assert "left out (--complete-only): shard 1" in capsys.readouterr().err
    rec = json.loads((tmp_path / "bop" / "scenegen_export.json").read_text())
    assert [s[:8] for s in rec["left_out"]] == ["shard 1 "] and list(rec["scenes"]) == ["000000"]


def test_models_eval_comes_from_the_user_cache_equal_to_a_fresh_remesh(tmp_path, monkeypatch):
    """The remesh is a function of the models/ file and the diameter: kept once in
    SCENEGEN_CACHE, copied by a later export, and the copy is the fresh remesh's bytes."""
    from scenegen.export.bop import models as bop_models

    monkeypatch.setenv("SCENEGEN_CACHE", str(tmp_path / "cache"))
    model = tmp_path / "obj_000001.ply"
    model.write_bytes((catalog.DEMO_DIR / "hex_nut.ply").read_bytes())  # in mm, 16 mm across
    first, second = tmp_path / "a.ply", tmp_path / "b.ply"
    bop_models._write_eval_model(model, first, 20.0)
    (cached,) = (tmp_path / "cache" / "models_eval").glob("*.ply")
    assert cached.read_bytes() == first.read_bytes()
    assert first.read_bytes() == bop_models._eval_ply(model, 20.0)
    cached.write_bytes(b"marker")  # a hit is a copy of the cache file
    bop_models._write_eval_model(model, second, 20.0)
    assert second.read_bytes() == b"marker"
    bop_models._write_eval_model(model, second, 21.0)  # another diameter: another entry
    assert len(list((tmp_path / "cache" / "models_eval").glob("*.ply"))) == 2
