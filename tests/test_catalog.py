"""The catalog on real files of every format, real bad input, units and caching."""

import os
from pathlib import Path

import numpy as np
import pytest
import trimesh

from scenegen import catalog, cli
from scenegen.config import CatalogConfig


def ingest(src, out, **cfg):
    return catalog.ingest(src, out, CatalogConfig(**cfg), progress=False)


def by_name(res):
    return {Path(r.source_path).name: r for r in res.records}


@pytest.mark.slow
def test_every_format_loads_into_one_normalised_mesh(tmp_path, gmsh_box):
    src = tmp_path / "models"
    src.mkdir()
    box = trimesh.creation.box((20, 10, 5))
    box.export(src / "box.stl")
    box.export(src / "box.ply")
    box.export(src / "box.off")
    scene = trimesh.Scene([trimesh.creation.box((10, 10, 10)),
                           trimesh.creation.icosphere(radius=4).apply_translation((20, 0, 0))])
    scene.export(src / "two_bodies.obj")
    trimesh.creation.cylinder(radius=0.01, height=0.04).export(src / "pin.glb")
    gmsh_box(src / "cube.step")
    gmsh_box(src / "cube.igs")
    res = ingest(src, tmp_path / "cat")
    recs = by_name(res)
    assert all(r.status == "ok" for r in recs.values()), {k: r.reason for k, r in recs.items()}
    for r in recs.values():
        diag = np.linalg.norm(r.extents)
        assert diag == pytest.approx(0.2, rel=1e-6)  # default policy: fit to 20 cm < 30 cm
        mesh = trimesh.load(tmp_path / "cat" / r.mesh_path)
        assert np.allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-9)
        assert (tmp_path / "cat" / r.collision_path).exists()
    assert "2 bodies merged" in recs["two_bodies.obj"].reason
    assert recs["cube.step"].units == "mm" and recs["cube.step"].units_source == "declared"
    assert recs["cube.igs"].units == "mm" and recs["cube.igs"].units_source == "declared"
    assert recs["box.stl"].units_source == "default"
    assert recs["pin.glb"].units == "m"
    # glTF is Y up: the cylinder written along the file's Z axis lies along -Y after the
    # loader's Y-up -> Z-up turn (x, y, z) -> (x, -z, y), so its longest extent is Y; ingest
    # then puts its axis of revolution on model Z (the symmetry frame)
    from scenegen.catalog import cad

    ext = cad.load(src / "pin.glb").mesh.extents
    assert np.argmax(ext) == 1 and ext[1] == pytest.approx(2 * ext[0], rel=0.02)
    assert np.argmax(recs["pin.glb"].extents) == 2 and recs["pin.glb"].sym_orders == [2, 2, 0]
    assert recs["box.stl"].n_faces_source == 12


@pytest.mark.slow
def test_10mm_step_cube_in_mm_equals_the_same_cube_in_metres(tmp_path, gmsh_box):
    src = tmp_path / "models"
    src.mkdir()
    gmsh_box(src / "cube_mm.step", size_mm=10.0)
    gmsh_box(src / "cube_m.step", size_mm=0.01, units_m=True)
    trimesh.creation.box((10, 10, 10)).export(src / "cube_mm.stl")
    res = ingest(src, tmp_path / "cat", scale_policy="none")
    recs = by_name(res)
    for name in ("cube_mm.step", "cube_m.step", "cube_mm.stl"):
        assert recs[name].status == "ok", recs[name].reason
        assert np.allclose(recs[name].extents, [0.01] * 3, atol=1e-7), name
        assert recs[name].scale == 1.0
    assert recs["cube_m.step"].units == "m"
    a = trimesh.load(tmp_path / "cat" / recs["cube_mm.step"].mesh_path)
    b = trimesh.load(tmp_path / "cat" / recs["cube_m.step"].mesh_path)
    assert np.allclose(np.sort(a.vertices, axis=0), np.sort(b.vertices, axis=0), atol=1e-9)


def test_inch_iges_is_converted_to_metres(tmp_path, gmsh_box):
    src = tmp_path / "models"
    src.mkdir()
    gmsh_box(src / "cube.igs", size_mm=1.0)
    text = (src / "cube.igs").read_text()
    assert ",2,2HMM," in text
    (src / "cube.igs").write_text(text.replace(",2,2HMM,", ",1,2HIN,"))
    rec = by_name(ingest(src, tmp_path / "cat", scale_policy="none"))["cube.igs"]
    assert rec.units == "inch"
    assert np.allclose(rec.extents, [0.0254] * 3, atol=1e-6)


@pytest.mark.slow
def test_bad_input_is_rejected_or_repaired_and_never_stops_the_run(tmp_path):
    src = tmp_path / "models"
    src.mkdir()
    trimesh.creation.box((10, 10, 10)).export(src / "good.stl")
    full = trimesh.creation.icosphere(subdivisions=3).export(file_type="stl")
    (src / "truncated.stl").write_bytes(full[: len(full) // 3])
    (src / "empty.obj").write_text("# nothing here\n")
    (src / "drawing.step").write_text("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\n"
                                      "END-ISO-10303-21;\n")
    (src / "flat.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    nan = trimesh.creation.box((10, 10, 10))
    v = nan.vertices.copy()
    (src / "all_nan.obj").write_text("v nan nan nan\nv nan 0 0\nv 0 nan 0\nf 1 2 3\n")
    with_nan = "\n".join([f"v {a} {b} {c}" for a, b, c in v] + ["v nan nan nan"]
                         + [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in nan.faces]
                         + ["f 1 2 9"]) + "\n"
    (src / "some_nan.obj").write_text(with_nan)
    (src / "model.blend").write_bytes(b"BLENDER-v300 not really")
    (src / "notes.xyz").write_text("hello")
    outside = tmp_path / "outside.stl"
    trimesh.creation.box((5, 5, 5)).export(outside)
    os.symlink(outside, src / "link_out.stl")
    res = ingest(src, tmp_path / "cat")
    recs = by_name(res)
    assert recs["good.stl"].status == "ok" and not recs["good.stl"].repaired
    for name in ("truncated.stl", "empty.obj", "drawing.step", "flat.obj", "all_nan.obj",
                 "model.blend", "notes.xyz", "link_out.stl"):
        assert recs[name].status == "rejected", (name, recs[name].reason)
        assert recs[name].reason and "\n" not in recs[name].reason
    assert "drawing export" in recs["drawing.step"].reason
    assert "zero extent" in recs["flat.obj"].reason
    assert "code" in recs["model.blend"].reason
    assert "outside" in recs["link_out.stl"].reason
    assert recs["some_nan.obj"].status == "ok" and recs["some_nan.obj"].repaired
    summary = res.summary()
    assert "rejected" in summary and "truncated.stl" in summary


def test_huge_mesh_is_decimated_and_kept(tmp_path):
    src = tmp_path / "models"
    src.mkdir()
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=20.0)  # 81,920 faces
    sphere.export(src / "dense.ply")
    rec = by_name(ingest(src, tmp_path / "cat", face_budget=5000))["dense.ply"]
    assert rec.status == "ok" and rec.repaired
    assert rec.n_faces_source == 81920
    assert 2000 < rec.n_faces_render <= 5000
    assert "decimated" in rec.reason


def test_second_ingest_is_cached_and_ids_are_stable(tmp_path):
    src = tmp_path / "models"
    src.mkdir()
    for i in range(3):
        trimesh.creation.annulus(r_min=3, r_max=8, height=2 + i).export(src / f"washer{i}.stl")
    first = ingest(src, tmp_path / "cat")
    written = {p: p.stat().st_mtime_ns for p in (tmp_path / "cat" / "models").iterdir()}
    second = ingest(src, tmp_path / "cat")
    assert second.cached == 3 and first.cached == 0
    assert [r.model_id for r in first.records] == [r.model_id for r in second.records]
    # a cache hit reads no model file and writes no mesh
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "cat" / "models").iterdir()} == written
    assert catalog.model_id_for("a/b.step", "00ff") == catalog.model_id_for("a/b.step", "00ff")
    assert catalog.model_id_for("a/b.step", "00ff") != catalog.model_id_for("a/c.step", "00ff")
    (src / "washer0.stl").write_bytes(trimesh.creation.box((1, 2, 3)).export(file_type="stl"))
    third = ingest(src, tmp_path / "cat")
    assert third.cached == 2
    assert by_name(third)["washer0.stl"].model_id != by_name(first)["washer0.stl"].model_id


def test_an_unchanged_replan_hashes_no_source_file_and_a_same_stat_rewrite_is_caught(
        tmp_path, monkeypatch):
    """The source files' stat cache (OUT/status/sources.hashed): a second ingest of the same
    folder hashes none of its files; a rewrite of one with the same size and mtime (set
    back with utime) is hashed again (its ctime moved) and ingested as new bytes."""
    from scenegen.store import hashing

    src = tmp_path / "models"
    src.mkdir()
    for i in range(3):
        trimesh.creation.annulus(r_min=3, r_max=8, height=2 + i).export(src / f"washer{i}.stl")
    first = ingest(src, tmp_path / "cat")
    hashed = []
    real = hashing.sha256_file
    monkeypatch.setattr(hashing, "sha256_file", lambda p: hashed.append(Path(p).name) or real(p))
    again = ingest(src, tmp_path / "cat")
    assert again.cached == 3 and not [n for n in hashed if n.endswith(".stl")]
    # same size, same mtime, other bytes: a binary STL's 80-byte header changed in place
    f = src / "washer1.stl"
    st = f.stat()
    data = bytearray(f.read_bytes())
    data[:5] = b"OTHER"
    f.write_bytes(bytes(data))
    os.utime(f, ns=(st.st_atime_ns, st.st_mtime_ns))
    assert (f.stat().st_size, f.stat().st_mtime_ns) == (st.st_size, st.st_mtime_ns)
    third = ingest(src, tmp_path / "cat")
    assert "washer1.stl" in hashed and third.cached == 2
    assert by_name(third)["washer1.stl"].sha256 != by_name(first)["washer1.stl"].sha256


@pytest.mark.slow
def test_demo_models_carry_their_hand_labelled_symmetry(demo_catalog):
    recs = {Path(r.source_path).stem: r for r in catalog.read_catalog(demo_catalog)}
    assert recs["hex_nut"].sym_orders == [2, 2, 6]
    assert recs["plain_washer"].sym_orders == [2, 2, 0]
    assert recs["hex_nut"].sym_source == "label"
    assert all(r.status == "ok" for r in recs.values())
    assert all(np.linalg.norm(r.extents) < 0.3 for r in recs.values())


def test_ingest_command_exits_nonzero_while_any_file_is_rejected(tmp_path, capsys):
    src = tmp_path / "models"
    src.mkdir()
    (src / "broken.stl").write_bytes(b"solid x\nfacet nonsense\n")
    assert cli.main(["models", "ingest", str(src), "--out", str(tmp_path / "cat")]) == 1
    trimesh.creation.box((3, 3, 3)).export(src / "ok.stl")
    assert cli.main(["models", "ingest", str(src), "--out", str(tmp_path / "cat")]) == 1
    out = capsys.readouterr().out
    assert "broken.stl" in out and "rejected" in out
    (src / "broken.stl").unlink()
    assert cli.main(["models", "ingest", str(src), "--out", str(tmp_path / "cat")]) == 0


def test_bytecode_caches_and_hidden_folders_are_not_models(tmp_path):
    src = tmp_path / "models"
    for sub in ("__pycache__", ".git"):
        (src / sub).mkdir(parents=True)
        (src / sub / "junk.pyc").write_bytes(b"\x00" * 16)
    trimesh.creation.box((10, 10, 10)).export(src / "box.stl")
    assert [r[0] for r in catalog.discover(src)] == ["box.stl"]


@pytest.mark.slow  # ray casts the depth views of the demo parts, twice
def test_depth_views_run_in_the_worker_pool_and_a_failing_model_costs_that_model(
        tmp_path, demo_catalog):
    """Depth views on 2 workers are byte for byte those of 1 worker; a model whose mesh the
    worker cannot read (its file damaged after ingest) fails alone with its reason, and
    reject_models takes it out of models.parquet and models_info.json, its obj_id kept."""
    import hashlib
    import json
    import shutil

    from scenegen.crops.depth_views import write_depth_views
    from scenegen.store import paths

    outs = {}
    for w in (1, 2):
        out = tmp_path / f"w{w}"
        shutil.copytree(demo_catalog, out, ignore=shutil.ignore_patterns("depth_views"))
        outs[w] = out
    records = [r for r in catalog.read_catalog(outs[1]) if r.status == "ok"][:4]
    bad = records[1]
    (outs[2] / bad.mesh_path).write_bytes(b"ply\nformat nonsense\n")
    assert write_depth_views(outs[1], records, 16, progress=False, workers=1) == {}
    failed = write_depth_views(outs[2], records, 16, progress=False, workers=2)
    assert list(failed) == [bad.model_id] and "its depth views failed" in failed[bad.model_id]
    for r in records:
        one, two = (paths.depth_view_path(o, r.model_id) for o in (outs[1], outs[2]))
        if r is bad:
            assert not two.exists()  # nothing half-written
            continue
        assert hashlib.sha256(one.read_bytes()).digest() == hashlib.sha256(two.read_bytes()).digest()
    first = paths.depth_view_path(outs[1], records[0].model_id)
    stamp = first.stat().st_mtime_ns
    assert write_depth_views(outs[1], records, 16, progress=False) == {}  # done: nothing to do
    assert first.stat().st_mtime_ns == stamp
    # another view size (a folder re-planned with another labels.depth_view_size): written
    # again at that size, never served at the old one
    from scenegen.store import parquet
    from scenegen.store.images import decode_unit_depth

    assert write_depth_views(outs[1], records[:1], 24, progress=False) == {}
    assert decode_unit_depth(parquet.read_rows(first, [0])[0]["depth"]).shape == (24, 24)
    result = catalog.IngestResult(records=catalog.read_catalog(outs[2]), seconds=0.0,
                                  catalog_dir=outs[2])
    after = catalog.reject_models(result, failed)
    rec = {r.model_id: r for r in catalog.read_catalog(outs[2])}
    assert rec[bad.model_id].status == "rejected" and rec[bad.model_id].obj_id == bad.obj_id
    assert len(after.ok) == len(result.ok) - 1
    info = json.loads((outs[2] / "models_info.json").read_text())
    assert str(bad.obj_id) not in info and len(info) == len(after.ok)


def test_a_shard_draws_from_two_columns_and_reads_only_the_models_it_drew(demo_catalog):
    """A shard's start (pipeline/shard.py): the pool from models.parquet's model_id and
    status columns, the records of only the drawn models; the same scenes as drawing from
    every record, and the same catalog stamp as the whole catalog's state gives."""
    import dataclasses

    from scenegen.catalog import read_catalog, read_records, usable_pool
    from scenegen.config import Config
    from scenegen.scene.sample import Pool, sample_scene
    from scenegen.store.built_from import CatalogState, model_fingerprint, stamp

    recs = read_catalog(demo_catalog)
    pool = usable_pool(demo_catalog)
    assert pool == sorted(r.model_id for r in recs if r.status == "ok")
    cfg = Config()
    specs = [sample_scene(cfg, Pool(pool), 3, s) for s in range(6)]
    assert specs == [sample_scene(cfg, recs, 3, s) for s in range(6)]
    drawn = {o["model_id"] for sp in specs for o in sp["objects"]}
    got = read_records(demo_catalog, drawn)
    assert set(got) == drawn and len(drawn) < len(pool)
    assert all(got[r.model_id] == r for r in recs if r.model_id in drawn)
    prints = {m: model_fingerprint(dataclasses.asdict(r)) for m, r in got.items()}
    assert stamp(pool, drawn, prints.__getitem__) == CatalogState(
        dataclasses.asdict(r) for r in recs).stamp(drawn)
