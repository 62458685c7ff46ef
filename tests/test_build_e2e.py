"""`scenegen build` end to end with real Blender at a tiny preview, read back and checked."""

import json
import shutil

import cv2
import numpy as np
import pyarrow.parquet as pq
import pytest
import trimesh

from scenegen import dataset
from scenegen.config import RunOptions
from scenegen.crops import crop
from scenegen.errors import BuildError
from scenegen.pipeline import build
from scenegen.posemath import rotations, views
from scenegen.qa import checks as qa_checks
from scenegen.store import paths
from scenegen.store import schema as shards
from scenegen.store.hashing import sha256_file
from scenegen.store.manifest import read_manifest

QUIET = RunOptions(progress_bars=False)

pytestmark = [pytest.mark.blender, pytest.mark.slow]


@pytest.fixture(scope="module")
def built(tiny_build):
    return tiny_build


def test_schema_and_every_row_read_back_with_plain_pyarrow(built):
    cfg, out, *_ = built
    man = read_manifest(out)
    assert man["config_hash"] == cfg.hash() and man["schema_version"] == shards.SCHEMA_VERSION
    assert [s["status"] for s in man["shards"]] == ["complete", "complete"]
    for s in man["shards"]:
        path = out / "crops" / paths.shard_name(s["index"])
        table = pq.read_table(path)
        assert table.column_names == [c[0] for c in shards.CROP_COLUMNS]
        assert table.num_rows == s["rows"]
        meta = pq.read_schema(path).metadata
        assert meta[b"scenegen.config_hash"].decode() == cfg.hash()
        scenes = pq.read_table(out / "scenes" / paths.shard_name(s["index"]))
        assert scenes.column("status").to_pylist() == ["ok"]
        assert scenes.column_names == [c[0] for c in shards.SCENE_COLUMNS]
        row = scenes.to_pylist()[0]  # the paper's rig: its one point light in both forms
        (light,) = json.loads(row["rig"])["lights"]
        assert light == {"kind": "point", "position": row["light_position"],
                         "power_w": row["light_power_w"], "color": [1.0, 1.0, 1.0],
                         "radius_m": 0.05}
    assert pq.read_table(out / "views.parquet").num_rows == 80 + 168
    models = pq.read_table(out / "models.parquet").to_pylist()
    assert sum(m["status"] == "ok" for m in models) == 3
    ids = pq.read_table(out / "crops" / "shard-00000.parquet").column("sample_id").to_pylist()
    assert len(ids) == len(set(ids)) > 0


def test_labels_agree_with_geometry(built):
    cfg, out, *_ = built
    ds = dataset.open(out)
    assert len(ds) > 0
    meshes = {}
    checked = 0
    for i in range(len(ds)):
        s = ds[i]
        S = cfg.crops.size
        assert s["rgb"].shape == (S, S, 3) and s["rgb"].dtype == np.uint8
        assert s["mask"].dtype == bool and s["depth"].dtype == np.float32
        mid = s["model_id"]
        if mid not in meshes:
            meshes[mid] = trimesh.load(out / "models" / f"{mid}.ply")
        mesh = meshes[mid]
        R = s["cam_R_m2c"]
        # the stored pose reprojects the model onto its crop mask, and the depth agrees with
        # it: the same implementation as the QA report's integrity checks
        r = qa_checks.reprojection(s, mesh.vertices, mesh.faces)
        assert r["outside"] == 0, s["sample_id"]
        assert r["depth_ok"], s["sample_id"]
        if s["visib_fract"] > 0.95 and s["px_count_visib"] >= qa_checks.IOU_MIN_PX:
            assert r["core_missing"] == 0 and r["iou"] >= 0.9, (s["sample_id"], r)
        if s["visib_fract"] == 1.0:  # unoccluded: its crop mask is its silhouette, resampled
            K = np.asarray(s["cam_K"]).reshape(3, 3)
            W, H = s["image_size"]
            sil, _ = crop.amodal_mask(mesh.vertices, mesh.faces, K, R, s["cam_t_m2c"], W, H)
            A = np.asarray(s["crop_K"]).reshape(3, 3) @ np.linalg.inv(K)  # frame -> crop
            sil = cv2.warpAffine(sil.astype(np.uint8), A[:2], (S, S), flags=cv2.INTER_NEAREST,
                                 borderMode=cv2.BORDER_CONSTANT, borderValue=0).astype(bool)
            iou = (sil & s["mask"]).sum() / (sil | s["mask"]).sum()
            assert iou >= 0.98, (s["sample_id"], iou)
            checked += 1
        # view labels are the nearest views of the allocentric rotation (up to symmetry)
        assert np.isclose(s["view_dist_80"][s["view_80"]], s["view_dist_80"].min())
        if tuple(s["sym_orders"]) == (1, 1, 1):
            q = np.asarray(s["quat_allo"])[None]
            assert s["view_80"] == rotations.nearest(q, views.view_quats(80))[0]
            assert s["view_168"] == rotations.nearest(q, views.view_quats(168))[0]
        assert np.allclose(rotations.quat_to_matrix(s["quat_m2c"]), R, atol=1e-6)
        assert 0 < s["visib_fract"] <= 1.0
    assert checked > 0


def test_depth_views_are_readable(built):
    cfg, out, *_ = built
    ds = dataset.open(out)
    mid = next(iter(ds.models))
    for n in (80, 168):
        dv = ds.depth_views(mid, n)
        assert dv.shape == (n, cfg.labels.depth_view_size, cfg.labels.depth_view_size)
        assert dv.max() <= 1.0 and (dv > 0).any()


def test_depth_views_are_stored_once_per_direction_and_read_as_every_view(built):
    """A model's views are the 4 rolls of each direction's image (crops/depth_views.py): its
    file holds roll 0 of each direction, and the reader gives every view exactly as a file
    of every view (views_key v1) held it."""
    from scenegen.crops import depth_views
    from scenegen.store import images

    cfg, out, *_ = built
    ds = dataset.open(out)
    mid, rec = next(iter(ds.models.items()))
    mesh = trimesh.load(out / rec["mesh_path"], process=False)
    rows = pq.read_table(paths.depth_view_path(out, mid)).to_pylist()
    for n in (80, 168):
        assert sorted(r["view_index"] for r in rows if r["n_views"] == n) == list(range(0, n, 4))
        dv = depth_views.depth_views(mesh.vertices, mesh.faces, n, cfg.labels.depth_view_size)
        want = np.stack([images.decode_unit_depth(images.encode_unit_depth(v))
                         for v in dv["depth"]])
        assert np.array_equal(ds.depth_views(mid, n), want)
        assert np.array_equal(ds.depth_view_table(mid, n)["depth_min_m"], dv["depth_min_m"])


def test_reader_iterates_shuffled_and_filters_by_split(built):
    _, out, *_ = built
    ds = dataset.open(out)
    a = [s["sample_id"] for s in ds.iter()]
    b = [s["sample_id"] for s in ds.iter(shuffle=True, seed=1, buffer=8)]
    assert sorted(a) == sorted(b) and len(a) == len(ds)
    assert [s["sample_id"] for s in ds.iter(threads=2)] == a
    parts = [dataset.open(out, split=sp) for sp in ("train", "val", "test")]
    assert sum(len(p) for p in parts) == len(ds)
    models_by_split = [{p.row(i)["model_id"] for i in range(len(p))} for p in parts]
    assert not (models_by_split[0] & models_by_split[1]) and not (models_by_split[0] & models_by_split[2])


def test_deleted_shard_is_rebuilt_alone_and_labels_are_identical(built):
    cfg, out, models, man, _ = built
    before = read_manifest(out)
    keep = out / "crops" / paths.shard_name(0)
    keep_mtime = keep.stat().st_mtime_ns
    gone = out / "crops" / paths.shard_name(1)
    old_rows = pq.read_table(gone, columns=["sample_id", "cam_R_m2c", "view_80", "bbox_visib"]).to_pylist()
    gone.unlink()
    rep = build(cfg, out, models_dir=models, labels_path=man, workers=1, run=QUIET)
    assert rep.shards_built == 1 and rep.shards_skipped == 1
    assert keep.stat().st_mtime_ns == keep_mtime
    new_rows = pq.read_table(gone, columns=["sample_id", "cam_R_m2c", "view_80", "bbox_visib"]).to_pylist()
    assert new_rows == old_rows  # same seed, same scenes, same labels
    after = read_manifest(out)
    assert after["shards"][0] == before["shards"][0]


def test_config_change_is_refused_without_force(built, small_config):
    cfg, out, models, man, _ = built
    other = small_config()
    other.dataset.scenes, other.dataset.shard_size = 2, 1
    other.crops.context_margin = 0.5
    with pytest.raises(BuildError, match="--force"):
        build(other, out, models_dir=models, labels_path=man, run=QUIET, dry_run=True)
    assert json.loads((out / "manifest.json").read_text())["config_hash"] == cfg.hash()


def test_a_build_that_produces_no_samples_is_an_error_not_a_success(tmp_path, capsys):
    import shutil

    from scenegen import catalog, cli

    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models)
    sets = ["render.width=32", "render.height=24", "render.spp=1", "cameras.n_oblique=1",
            "cameras.n_overhead=0", "scene.objects_min=1", "scene.objects_max=1",
            "labels.depth_view_size=16", "crops.min_px_visib=100000"]  # nothing is that big
    argv = ["build", "--models", str(models), "--scenes", "1", "--preset", "preview",
            "--workers", "1", "--out", str(tmp_path / "out")]
    for s in sets:
        argv += ["--set", s]
    assert cli.main(argv) == 1
    captured = capsys.readouterr()
    assert "0 samples" in captured.out and "produced no samples" in captured.err


def _sample_ids(args):
    ds, idx = args
    return [ds[i]["sample_id"] for i in idx]


def test_dataset_pickles_and_works_in_spawned_workers(built):
    import multiprocessing as mp
    import pickle

    _, out, *_ = built
    ds = dataset.open(out)
    ds[0]  # fill this process's caches: they must not travel
    blob = pickle.dumps(ds)
    assert len(blob) < 1_000_000
    back = pickle.loads(blob)
    assert back[0]["sample_id"] == ds[0]["sample_id"]
    halves = [range(0, len(ds) // 2), range(len(ds) // 2, len(ds))]
    with mp.get_context("spawn").Pool(2) as pool:
        got = pool.map(_sample_ids, [(ds, list(h)) for h in halves])
    assert got[0] + got[1] == [ds[i]["sample_id"] for i in range(len(ds))]


def test_batch_stacks_what_getitem_returns_and_depth_views_are_cached(built):
    _, out, *_ = built
    ds = dataset.open(out)
    idx = [len(ds) - 1, 0, 3]
    b = ds.batch(idx, threads=2)
    for k, i in enumerate(idx):
        s = ds[i]
        assert np.array_equal(b["rgb"][k], s["rgb"]) and np.array_equal(b["mask"][k], s["mask"])
        assert np.array_equal(b["depth"][k], s["depth"]) and b["sample_id"][k] == s["sample_id"]
        assert np.allclose(b["cam_R_m2c"][k], s["cam_R_m2c"]) and b["view_80"][k] == s["view_80"]
    mid = b["model_id"][0]
    first = ds.depth_views(mid, 80)
    assert ds.depth_views(mid, 80) is first and not first.flags.writeable


def test_schema_1_png_shards_still_read_the_same(built, tmp_path):
    """A copy of the dataset with its crops re-encoded as schema 1 wrote them (PNG):
    every sample and every batch decodes to the same arrays."""
    import cv2

    from scenegen.store import images

    _, out, *_ = built
    old = tmp_path / "v1"
    shutil.copytree(out, old)
    for f in sorted((old / "crops").glob("shard-*.parquet")):
        t = pq.read_table(f)
        rows = t.to_pylist()
        for r in rows:
            rgb = images.decode_rgb(r["rgb"])
            r["rgb"] = images.encode_png(cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), level=0)
            r["mask_visib"] = images.encode_png(images.decode_mask(r["mask_visib"]).astype(np.uint8) * 255)
            r["depth"] = images.encode_png(images.decode_array(r["depth"]), level=0)
        import pyarrow as pa

        pq.write_table(pa.Table.from_pylist(rows, schema=t.schema), f, compression="zstd")
    assert pq.read_table(f, columns=["rgb"]).column(0)[0].as_py()[:4] == b"\x89PNG"
    man = json.loads((old / "manifest.json").read_text())  # what a schema-1 build recorded
    for e in man["shards"]:
        f = old / "crops" / f"shard-{e['index']:05d}.parquet"
        e["files"]["crops"] = {"bytes": f.stat().st_size, "sha256": sha256_file(f)}
    (old / "manifest.json").write_text(json.dumps(man))
    new, v1 = dataset.open(out), dataset.open(old)
    idx = list(range(len(new)))[::-1]
    a, b = new.batch(idx), v1.batch(idx, threads=2)
    for key in ("rgb", "mask", "depth", "view_80", "cam_R_m2c"):
        assert np.array_equal(a[key], b[key]), key
    for i in (0, len(new) - 1):
        assert np.array_equal(new[i]["depth"], v1[i]["depth"])
        assert np.array_equal(new[i]["rgb"], v1[i]["rgb"])


def test_images_decode_with_numpy_alone_as_docs_say(built):
    """The decoder in store/images.py's docstring, without scenegen: what another tool does."""
    import struct

    _, out, *_ = built
    row = pq.read_table(out / "crops" / "shard-00000.parquet").slice(0, 1).to_pylist()[0]
    s = dataset.open(out)[0]
    for key, want in (("rgb", s["rgb"]), ("depth", None)):
        buf = row[key]
        dt, flt, c, h, w = struct.unpack_from("<4sccBxII", buf)[1:]
        a = np.frombuffer(buf, {b"B": np.uint8, b"H": "<u2"}[dt], offset=16)
        a = a.reshape(h, w, c) if c > 1 else a.reshape(h, w)
        if flt == b"u":
            a = np.cumsum(a, axis=0, dtype=a.dtype)
        if key == "rgb":
            assert np.array_equal(a, want)
        else:
            assert np.array_equal(a.astype(np.float32) * np.float32(row["depth_scale_mm"] / 1000.0),
                                  s["depth"])
    bits = row["mask_visib"]
    h, w = struct.unpack_from("<4sccBxII", bits)[4:]
    m = np.unpackbits(np.frombuffer(bits, np.uint8, offset=16), count=h * w).reshape(h, w)
    assert np.array_equal(m.astype(bool), s["mask"])


def test_shards_are_plain_parquet_filterable_without_decoding_images(built):
    import pyarrow.dataset as pads

    _, out, *_ = built
    crops = pads.dataset(out / "crops", format="parquet")
    mid = crops.to_table(columns=["model_id"]).column(0)[0].as_py()
    sel = crops.to_table(columns=["sample_id", "visib_fract"],
                         filter=(pads.field("model_id") == mid) & (pads.field("visib_fract") > 0.5))
    ds = dataset.open(out)
    want = {ds.row(i)["sample_id"] for i in range(len(ds))
            if ds.row(i)["model_id"] == mid and ds.row(i)["visib_fract"] > 0.5}
    assert set(sel.column("sample_id").to_pylist()) == want


def test_training_example_runs_or_says_torch_is_needed(built):
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    _, out, *_ = built
    script = Path(__file__).resolve().parents[1] / "examples" / "train_embedding.py"
    res = subprocess.run([sys.executable, str(script), str(out), "--minutes", "0.05", "--batch",
                          "4", "--workers", "2"], capture_output=True, text=True, timeout=300)
    if importlib.util.find_spec("torch") is None:
        assert res.returncode == 2 and "needs PyTorch" in res.stderr
    else:  # a torch DataLoader with spawned workers over the pickled Dataset
        assert res.returncode == 0, res.stderr[-2000:]
        assert "trained" in res.stdout and "loss" in res.stdout


def test_the_pose_training_example_runs_or_says_torch_is_needed(built, tmp_path):
    """examples/train_pose.py: the paper's network with both margins for 2 steps on an
    object-disjoint split, R@20 / R@40 printed (where torch is installed; it is not in CI)."""
    import importlib.util
    import subprocess
    import sys
    from pathlib import Path

    _, out, *_ = built
    ds = dataset.open(out)
    mids = sorted({ds.row(i)["model_id"] for i in range(len(ds))})
    split = tmp_path / "split.json"
    split.write_text(json.dumps({"train": mids[:-1], "test": mids[-1:]}))
    script = Path(__file__).resolve().parents[1] / "examples" / "train_pose.py"
    res = subprocess.run([sys.executable, str(script), str(out), "--steps", "2", "--batch", "4",
                          "--split-file", str(split)], capture_output=True,
                         text=True, timeout=600)
    if importlib.util.find_spec("torch") is None:
        assert res.returncode == 2 and "needs PyTorch" in res.stderr
    else:
        assert res.returncode == 0, res.stderr[-2000:]
        lines = res.stdout.splitlines()
        assert any(line.split()[:1] == ["symmetry-aware"] and line.count("%") == 2 for line in lines)
        assert any(line.split()[:1] == ["naive"] and line.count("%") == 2 for line in lines)
        assert any(line.split()[:1] == ["chance"] and line.count("%") == 2 for line in lines)


def test_duckdb_and_hugging_face_read_the_shards(built):
    """What the README shows for DuckDB and `datasets`, run where they are installed."""
    _, out, *_ = built
    ds = dataset.open(out)
    want: dict = {}
    for i in range(len(ds)):
        r = ds.row(i)
        want[r["model_id"]] = want.get(r["model_id"], 0) + 1
    try:
        import duckdb
    except ImportError:
        duckdb = None
    if duckdb is not None:
        got = dict(duckdb.sql(f"SELECT model_id, count(*) FROM '{out}/crops/*.parquet' "
                              f"GROUP BY 1").fetchall())
        assert got == want
    try:
        import datasets as hf
    except ImportError:
        hf = None
    if hf is not None:
        d = hf.load_dataset("parquet", data_files=f"{out}/crops/*.parquet", split="train")
        assert len(d) == len(ds) and set(d.column_names) >= {"rgb", "model_id", "view_80"}
    if duckdb is None and hf is None:
        pytest.skip("neither duckdb nor datasets is installed")


def test_no_column_of_a_real_build_holds_a_null(built):
    _, out, *_ = built
    for kind in (paths.CROPS, paths.SCENES):
        for f in sorted((out / kind).glob("shard-*.parquet")):
            t = pq.read_table(f)
            nulls = {n: t.column(n).null_count for n in t.column_names if t.column(n).null_count}
            assert not nulls, (f.name, nulls)


def test_a_row_missing_a_schema_column_is_an_error_when_written(tmp_path):
    from scenegen.store import parquet

    sch = parquet.schema(shards.SCENE_COLUMNS[:2])
    with pytest.raises(ValueError, match=r"row 1 does not match the schema \(missing \['scene_index'\]"):
        parquet.write(tmp_path / "x.parquet", [{"scene_id": "a", "scene_index": 0},
                                               {"scene_id": "b"}], schema=sch)


def test_a_crop_camera_build_passes_qa_and_its_crops_are_rendered_at_crop_size(
        tmp_path, small_config, three_demo_models):
    """`render.region=crop_cameras`: the same crops as whole-frame rendering (ids and BOP
    fields from the 1-sample ids pass equal the frame's), each rendered by its own camera:
    one render call per crop plus a half-size thumbnail per scene, every QA check passes, and
    each mask is the model reprojected through crop_K."""
    from scenegen.qa.report import run_qa
    from scenegen.store.images import decode_png

    models, labels = three_demo_models(tmp_path / "models")
    outs = {}
    for region in ("frame", "crop_cameras"):
        cfg = small_config()
        cfg.render.region = region
        cfg.dataset.scenes, cfg.dataset.shard_size = 1, 1
        outs[region] = tmp_path / region
        assert build(cfg, outs[region], models_dir=models, labels_path=labels, workers=1,
                     run=QUIET).ok
    a, b = dataset.open(outs["frame"]), dataset.open(outs["crop_cameras"])
    keys = ("sample_id", "crop_box", "crop_K", "bbox_obj", "bbox_visib", "px_count_all",
            "px_count_visib", "view_80")
    rows_a = [{k: a[i][k] for k in keys} for i in range(len(a))]
    rows_b = [{k: b[i][k] for k in keys} for i in range(len(b))]
    assert len(rows_b) > 3 and [r["sample_id"] for r in rows_a] == [r["sample_id"] for r in rows_b]
    for ra, rb in zip(rows_a, rows_b):
        for k in keys:
            assert np.array_equal(np.asarray(ra[k]), np.asarray(rb[k])), k
    rec = json.loads((outs["crop_cameras"] / "status" / "shard-00000.json").read_text())
    cameras = cfg.cameras.n_oblique + cfg.cameras.n_overhead
    assert rec["render_calls"]["calls"] == len(b) + 1  # the crops and the thumbnail
    assert rec["render_calls"]["id_calls"] == cameras
    assert rec["render_calls"]["pixels"] == len(b) * 64 * 64 + (96 // 2) * (72 // 2)
    scene = pq.read_table(outs["crop_cameras"] / "scenes" / "shard-00000.parquet").to_pylist()[0]
    assert decode_png(scene["thumbnail"]).shape == (36, 48, 3)
    meshes = {}
    for i in range(len(b)):
        s = b[i]
        mid = s["model_id"]
        meshes.setdefault(mid, trimesh.load(outs["crop_cameras"] / "models" / f"{mid}.ply"))
        r = qa_checks.reprojection(s, meshes[mid].vertices, meshes[mid].faces)
        assert r["outside"] == 0 and r["depth_ok"], s["sample_id"]
        if s["visib_fract"] > 0.95:
            assert r["iou"] >= 0.9, (s["sample_id"], r)
    _, doc, ok = run_qa(outs["crop_cameras"])
    assert ok, [c for c in doc["checks"] if not c["passed"]]


def test_each_worker_renders_on_its_own_cores_where_they_fill_the_machine(
        tmp_path, small_config, three_demo_models):
    """2 workers of one Cycles thread (preview), a shard each: on a machine whose cores
    they fill (this one and CI's have 2), each shard was built on a core of its own
    (render/cpus.py: no idle core for Blender's thread pool to spin on); elsewhere, or with
    SCENEGEN_PIN_CPUS=0, on every core. Each record says which. (Its own build: the shared
    tiny build's shards are rebuilt by other tests with one worker.)"""
    import os

    from scenegen.pipeline import records
    from scenegen.render.cpus import cpu_lanes, pin_from_env

    models, labels = three_demo_models(tmp_path / "models")
    cfg = small_config(width=48, height=36, spp=1)
    cfg.dataset.scenes, cfg.dataset.shard_size = 2, 1
    out = tmp_path / "out"
    assert build(cfg, out, models_dir=models, labels_path=labels, workers=2, run=QUIET).ok
    got = sorted(tuple(records.read_record(out, i)["cpus"]) for i in range(2))
    lanes = cpu_lanes(2, 1)
    every = tuple(sorted(os.sched_getaffinity(0)))
    if lanes is None:
        assert got == [every, every]
    else:
        assert got == sorted(tuple(int(c) for c in lane["SCENEGEN_CPUS"].split(","))
                             for lane in lanes)
        assert set(got[0]).isdisjoint(got[1])
    assert cpu_lanes(2, 1, {"SCENEGEN_PIN_CPUS": "0"}) is None
    assert cpu_lanes(1, 1) is None and cpu_lanes(2, 0) is None  # one worker, automatic threads
    assert cpu_lanes(len(every) + 1, 1) is None  # more threads than cores: left to the OS
    assert pin_from_env({}) is None
