"""Nothing stale, nothing mixed: a shard is complete only for the config and catalog it was
built from; --dry-run and --force are safe; inputs are checked before work; every damaged
or wrong-shaped input is one line; the reader never serves a damaged or replaced row."""

import dataclasses
import hashlib
import json
import multiprocessing
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from scenegen import catalog, dataset
from scenegen.config import Config
from scenegen.errors import DamagedFileError, ModelLoadError, ScenegenError, StaleShardError
from scenegen.pipeline import records
from scenegen.pipeline.plan import read_plan
from scenegen.pipeline.runner import run_planned_shard
from scenegen.pipeline.status import finalize, status
from scenegen.stopping import reclaim_temp_dirs
from scenegen.store import parquet, paths, schema
from scenegen.store.built_from import CatalogState, model_fingerprint

SCENEGEN = [sys.executable, "-m", "scenegen"]


def _cli(*args, timeout=300, env=None, cwd=None):
    return subprocess.run([*SCENEGEN, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env, cwd=cwd)


def _tree(root: Path) -> dict[str, str]:
    """Every file under root with its sha256 (status/*.hashed, a stat cache, and *.lock, whose
    holder writes its pid, aside)."""
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file() and p.suffix not in (".hashed", ".lock")}


@pytest.fixture
def tiny_copy(tiny_build, tmp_path):
    cfg, out, models, labels, _ = tiny_build
    dst = tmp_path / "ds"
    shutil.copytree(out, dst)
    mdst = tmp_path / "models"
    shutil.copytree(models, mdst)
    ldst = tmp_path / "labels.json"
    shutil.copy(labels, ldst)
    toml = tmp_path / "config.toml"
    toml.write_text(cfg.to_toml())
    args = ["build", "--config", toml, "--models", mdst, "--labels", ldst, "--out", dst,
            "--workers", 2]
    return cfg, dst, mdst, ldst, args


# ---- what the config hash covers --------------------------------------------------------

def test_config_hash_covers_exactly_what_makes_the_data():
    base = Config()
    same = Config()
    same.render.spp = 32  # default's own value, written out
    same.render.threads = 7  # pixels do not depend on it
    same.catalog.reader_timeout_s, same.catalog.reader_memory_mb = 10.0, 512
    same.dataset.scenes, same.dataset.shard_timeout_s = 3, 99.0
    assert same.hash() == base.hash()
    for field, value in (("render.spp", 33), ("catalog.units", "inch"), ("dataset.seed", 1),
                         ("render.preset", "final"), ("crops.size", 64)):
        other = Config()
        other.set(field, value)
        assert other.hash() != base.hash(), field
    # a preset and the same values written over another preset are the same data
    final = Config()
    final.render.preset = "final"
    spelled = Config()
    spelled.render.preset = "default"
    for k, v in dataclasses.asdict(final.render.resolved()).items():
        setattr(spelled.render, k, v)
    assert spelled.hash() == final.hash()


# ---- the catalog stamp -------------------------------------------------------------------

def _rows(n: int) -> list[dict]:
    return [{"model_id": f"m{i:02d}-x", "status": "ok", "sha256": f"{i}", "scale": 1.0,
             "extents": [0.1, 0.1, 0.1], "sym_orders": [1, 1, 1],
             "source_to_model": [1.0] + [0.0] * 15, "obj_id": i + 1,
             "mesh_path": f"models/m{i}.ply", "source_path": f"part{i}.stl"} for i in range(n)]


def test_a_catalog_change_makes_stale_exactly_the_shards_whose_scenes_drew_it():
    rows = _rows(5)
    stamp = CatalogState(rows).stamp(["m01-x", "m03-x"])
    assert CatalogState(rows).stale_why(stamp) is None
    untouched = [dict(r) for r in rows]
    untouched[2]["sym_orders"] = [2, 2, 6]  # a model the shard did not draw
    untouched[4]["obj_id"] = 77
    assert CatalogState(untouched).stale_why(stamp) is None
    for field, value in (("sym_orders", [1, 1, 2]), ("obj_id", 9), ("scale", 0.5),
                         ("sha256", "other bytes")):
        changed = [dict(r) for r in rows]
        changed[3][field] = value
        why = CatalogState(changed).stale_why(stamp)
        assert why is not None and "part3.stl" in why and "1 of the 2" in why, (field, why)
    grown = rows + _rows(6)[5:]  # another model: every scene draws from a larger pool
    assert "6" in CatalogState(grown).stale_why(stamp)
    assert CatalogState(rows).stale_why(None) is None  # written before stamps: as it is
    assert "damaged" in CatalogState(rows).stale_why({"models": 5, "used": {"x": "y"}})
    # the fingerprint is the same from JSON and from Parquet floats
    assert model_fingerprint({**rows[0], "scale": np.float64(1.0)}) == model_fingerprint(rows[0])


# ---- inputs checked before work ----------------------------------------------------------

def _one_model(tmp_path: Path, name: str = "hex_nut.ply") -> Path:
    d = tmp_path / "m"
    d.mkdir(exist_ok=True)
    shutil.copy(catalog.DEMO_DIR / name, d / name)
    return d


def _fast_catalog_config():
    cfg = Config().catalog
    cfg.estimate_symmetry = False
    return cfg


def test_labels_are_checked_before_any_work(tmp_path):
    models = _one_model(tmp_path)
    bad = {"missing.json": None, "text.json": "not json {", "list.json": "[1, 2]",
           "entry.json": json.dumps({"models": {"hex_nut.ply": [2, 2, 6]}}),
           "orders.json": json.dumps({"models": {"hex_nut.ply": {"sym_orders": [4, 2, 1]}}}),
           "three.json": json.dumps({"models": {"hex_nut.ply": {"sym_orders": [6]}}}),
           "frame.json": json.dumps({"models": {"hex_nut.ply": {"sym_orders": [1, 1, 6],
                                                                "source_to_symmetry": [1, 0]}}}),
           "none.json": json.dumps({"models": {"hex_nuts.ply": {"sym_orders": [2, 2, 6]}}})}
    words = {"missing.json": "no such labels file", "text.json": "not valid JSON",
             "list.json": "not a labels file", "entry.json": "not an object",
             "orders.json": "not closed", "three.json": "three orders",
             "frame.json": "16 finite numbers", "none.json": "closest: hex_nut.ply"}
    for name, text in bad.items():
        p = tmp_path / name
        if text is not None:
            p.write_text(text)
        with pytest.raises(ModelLoadError, match=words[name]):
            catalog.ingest(models, tmp_path / f"cat-{name}", _fast_catalog_config(), labels=p,
                           progress=False)
        assert not (tmp_path / f"cat-{name}" / "models.parquet").exists()
    # a labels file for a larger catalog: the entries of other folders are listed, not fatal
    both = tmp_path / "both.json"
    both.write_text(json.dumps({"models": {"hex_nut.ply": {"sym_orders": [2, 2, 6]},
                                           "plain_washr.ply": {"sym_orders": [2, 2, 0]}}}))
    res = catalog.ingest(models, tmp_path / "cat", _fast_catalog_config(), labels=both,
                         progress=False)
    assert res.ok[0].sym_orders == [2, 2, 6] and res.ok[0].sym_source == "label"
    assert res.labels_unmatched == ["plain_washr.ply"]
    assert "1 label(s) match no file here" in res.summary()
    cli = _cli("models", "ingest", models, "--out", tmp_path / "c2", "--labels",
               tmp_path / "orders.json")
    assert cli.returncode == 2 and "Traceback" not in cli.stderr, cli.stderr
    assert "label 'hex_nut.ply'" in cli.stderr.strip().splitlines()[-1]


def test_the_obj_id_registry_is_validated(tmp_path):
    models = _one_model(tmp_path)
    out = tmp_path / "cat"
    catalog.ingest(models, out, _fast_catalog_config(), progress=False)
    reg = out / "obj_ids.json"
    (mid, oid), = json.loads(reg.read_text())["ids"].items()
    assert oid == 1
    for text, words in (('{"ids": {"a": 1, "b": 1}}', "given to both"),
                        ('{"ids": {"a": 0}}', "not a positive integer"),
                        ('{"ids": {"a": -3}}', "not a positive integer"),
                        ('{"ids": {"a": true}}', "not a positive integer"),
                        ('{"ids": {"a": 1', "not valid JSON"), ('[1]', "not an obj_id registry"),
                        ('{"ids": [1]}', "not an obj_id registry")):
        reg.write_text(text)
        with pytest.raises(ModelLoadError, match=words):
            catalog.ingest(models, out, _fast_catalog_config(), progress=False)


def test_a_part_in_the_wrong_units_is_named_with_the_likely_unit(tmp_path):
    import trimesh

    d = tmp_path / "m"
    d.mkdir()
    nut = trimesh.load(catalog.DEMO_DIR / "hex_nut.ply", process=False)  # mm numbers
    nut.apply_scale(0.001)  # now metres numbers, read as mm: 1000x too small
    nut.export(d / "tiny_nut.ply")
    cfg = _fast_catalog_config()
    cfg.scale_policy = "none"
    res = catalog.ingest(d, tmp_path / "cat", cfg, progress=False)
    rec, = res.records
    assert rec.status == "ok" and "wrong units?" in rec.units_note, rec
    assert "--units m" in rec.units_note and "units" in res.summary()
    assert catalog.cad.units_hint(0.02, "mm", "default") == ""  # a 20 mm part is plausible


# ---- one line, never a traceback ---------------------------------------------------------

@pytest.mark.blender
def test_wrong_shaped_records_and_bad_arguments_are_one_line(tiny_copy, tmp_path, read_only):
    _, out, *_ = tiny_copy
    plan_text = (out / "plan.json").read_text()
    for text in ("{}", "[1]"):
        (out / "plan.json").write_text(text)
        res = _cli("status", out)
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        assert "plan.json: the build plan is damaged" in res.stderr
    (out / "plan.json").write_text(plan_text)
    paths.record_path(out, 1).write_text("[1]")
    res = _cli("status", out)
    assert res.returncode == 1 and "damaged status record" in res.stdout, res.stdout + res.stderr
    (out / "manifest.json").write_text('{"shards": 3}')
    res = _cli("qa", out)
    assert res.returncode == 2 and "manifest.json: the dataset manifest is damaged" in res.stderr
    binary = tmp_path / "bin.toml"
    binary.write_bytes(bytes(range(256)))
    env = {**os.environ}
    for args, extra_env, words in (
            (["build", "--config", binary, "--out", tmp_path / "x"], {}, "not a text file"),
            (["run-shard", out], {"SLURM_ARRAY_TASK_ID": "abc"}, "not a shard index"),
            (["run-shard", out], {"JOB_COMPLETION_INDEX": "1.5"}, "not a shard index"),
            (["submit", out, "--backend", "slurm", "--dry-run", "--template", tmp_path / "no"],
             {}, "--template"),
            (["qa", tiny_copy[1], "--sample", "-5"], {}, "--sample -5"),
            (["materials", "preview", "--size", "0", "--out", tmp_path / "s.png"], {}, "--size 0"),
            (["materials", "preview", "--out", tmp_path / "s.xyz"], {}, "end the name in"),
            (["finalize", tmp_path / "nothing"], {}, "no plan.json")):
        res = _cli(*args, env={**env, **extra_env})
        assert res.returncode == 2 and "Traceback" not in res.stderr, (args, res.stderr)
        assert words in res.stderr.strip().splitlines()[-1], (args, res.stderr)
    assert not (tmp_path / "nothing").exists()
    ro = read_only(_one_model(tmp_path))
    res = _cli("materials", "preview", "--out", ro / "sheet.png")
    assert res.returncode == 2 and "cannot write" in res.stderr, res.stdout + res.stderr
    assert "material sheet" not in res.stdout


def test_a_closed_stdout_is_not_a_traceback(tmp_path):
    res = subprocess.run(f"{sys.executable} -m scenegen build --print-config | head -c 10",
                         shell=True, capture_output=True, text=True)
    assert "Traceback" not in res.stderr and "BrokenPipe" not in res.stderr, res.stderr


def test_the_run_folder_of_a_killed_run_is_reclaimed(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    left = tmp_path / f"scenegen-run-{dead.pid}-abc"
    (left / "blender").mkdir(parents=True)
    alive = tmp_path / f"scenegen-run-{os.getppid()}-def"
    alive.mkdir()
    assert reclaim_temp_dirs(tmp_path) == [left]
    assert not left.exists() and alive.exists()


# ---- --dry-run and --force ---------------------------------------------------------------

@pytest.mark.blender
def test_dry_run_force_writes_nothing_and_force_refuses_while_a_shard_is_held(tiny_copy):
    cfg, out, models, labels, args = tiny_copy
    before = _tree(out)
    res = _cli(*args, "--seed", 5, "--dry-run", "--force")
    assert res.returncode == 0, res.stdout + res.stderr
    assert "2 of them stale" in res.stdout, res.stdout
    assert _tree(out) == before  # not a byte written or removed
    (out / paths.FRAMES).mkdir()
    (out / paths.FRAMES / "shard-00000.parquet").write_bytes(b"frames of the old config")
    with records.shard_lock(out, 1):  # another build of this folder is at work on shard 1
        res = _cli(*args, "--seed", 5, "--force")
        assert res.returncode == 2 and "--force refused" in res.stderr, res.stderr
        assert "shards 1" in res.stderr and "Traceback" not in res.stderr
    assert _tree(out) == {**before, "frames/shard-00000.parquet": hashlib.sha256(
        b"frames of the old config").hexdigest()}
    from scenegen.pipeline.plan import make_plan

    cfg5 = Config.from_dict(cfg.to_dict())
    cfg5.dataset.seed = 5
    make_plan(cfg5, out, models, labels, force=True, progress=False)
    for kind in (paths.CROPS, paths.SCENES, paths.FRAMES):
        assert not (out / kind).exists(), kind
    assert status(out)["counts"]["missing"] == 2


# ---- stale shards ------------------------------------------------------------------------

@pytest.mark.blender
def test_a_shard_of_another_config_is_stale_everywhere_and_rebuilt(tiny_copy, tmp_path):
    cfg, out, models, labels, args = tiny_copy
    other = tmp_path / "other"
    assert _cli(*[a if a != out else other for a in args], "--seed", 9).returncode == 0
    # a build of the old config that finished shard 1 after the folder was re-planned
    for kind in paths.SHARD_KINDS:
        shutil.copy(paths.shard_path(other, kind, 1), paths.shard_path(out, kind, 1))
    shutil.copy(paths.record_path(other, 1), paths.record_path(out, 1))
    st = status(out)
    assert st["shards_by_state"]["stale"] == [1] and not st["finished"], st
    assert "built with config" in st["failed"][0]["error"]
    assert records.shards_to_do(out, read_plan(out)) == [1]
    with pytest.raises(StaleShardError, match="shard-00001.parquet: built with config"):
        dataset.open(out)
    ds = dataset.open(out, on_error="skip")
    assert ds.stale == [paths.shard_path(out, paths.CROPS, 1)]
    assert not finalize(out, run_qa=False, progress=False).ok
    rec = run_planned_shard(out, 1)
    assert rec["status"] == "complete" and not rec.get("skipped")
    assert status(out)["finished"] and len(dataset.open(out)) > len(ds)


@pytest.mark.blender
def test_a_catalog_change_rebuilds_the_shards_that_used_it_and_nothing_else(tiny_copy):
    cfg, out, models, labels, args = tiny_copy
    recs = {i: records.read_record(out, i) for i in (0, 1)}
    washer = next(r for r in parquet.read(out / paths.MODELS)
                  if r["source_path"] == "plain_washer.ply")
    users = {i for i, r in recs.items() if washer["model_id"] in r["model_samples"]}
    assert users  # the tiny build's scenes draw the washer
    doc = json.loads(labels.read_text())
    doc["models"]["plain_washer.ply"]["sym_orders"] = [1, 1, 2]  # a hand label fixed
    labels.write_text(json.dumps(doc))
    res = _cli(*args)
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"{len(users)} shards built ({len(users)} of them stale" in res.stdout, res.stdout
    for i in (0, 1):
        rebuilt = records.read_record(out, i)["ended"] != recs[i]["ended"]
        assert rebuilt == (i in users), i
    ds = dataset.open(out)
    sym = {r["model_id"]: list(r["sym_orders"]) for r in parquet.read(out / paths.MODELS)}
    b = ds.batch(np.arange(len(ds)))
    assert all(list(o) == sym[m] for o, m in zip(b["sym_orders"], b["model_id"]))
    # swap two obj ids: every row's obj_id stays the one models.parquet gives its model
    reg = out / "obj_ids.json"
    ids = json.loads(reg.read_text())["ids"]
    a, c = sorted(ids)[:2]
    ids[a], ids[c] = ids[c], ids[a]
    reg.write_text(json.dumps({"ids": ids}))
    assert _cli(*args).returncode == 0
    ds = dataset.open(out)
    obj = {r["model_id"]: r["obj_id"] for r in parquet.read(out / paths.MODELS)}
    b = ds.batch(np.arange(len(ds)))
    assert all(o == obj[m] for o, m in zip(b["obj_id"], b["model_id"]))
    # replace a part's file by another part: no sample of the old one is left, finalize passes
    shutil.copy(catalog.DEMO_DIR / "square_nut.ply", models / "hex_nut.ply")
    res = _cli(*args)
    assert res.returncode == 0, res.stdout + res.stderr
    rep = finalize(out, run_qa=False, progress=False)
    assert rep.ok, rep.problems
    known = {r["model_id"] for r in parquet.read(out / paths.MODELS) if r["status"] == "ok"}
    assert set(dataset.open(out).batch(np.arange(rep.samples))["model_id"]) <= known


@pytest.mark.blender
def test_a_dataset_of_another_hash_of_the_same_data_resumes_without_a_rebuild(tiny_copy):
    cfg, out, models, labels, args = tiny_copy
    # a plan whose stored hash was computed another way from the same data (as a hash
    # version's normalisation changes), records without catalog stamps (older records)
    d = cfg.to_dict()
    d["dataset"] = {k: v for k, v in d["dataset"].items() if k not in ("scenes", "shard_timeout_s")}
    old = hashlib.sha256(json.dumps(d, sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]
    assert old != cfg.hash()
    plan = json.loads((out / "plan.json").read_text())
    plan["config_hash"] = old
    (out / "plan.json").write_text(json.dumps(plan))
    for i in (0, 1):
        rec = records.read_record(out, i)
        rec["config_hash"] = old
        del rec["catalog"]
        records.write_record(out, i, rec)
    ended = [records.read_record(out, i)["ended"] for i in (0, 1)]
    res = _cli(*args)
    assert res.returncode == 0 and "0 shards built" in res.stdout, res.stdout + res.stderr
    assert "migrated" in res.stderr
    for i in (0, 1):
        rec = records.read_record(out, i)
        assert rec["config_hash"] == cfg.hash() and rec["file_config_hash"] == old
        assert rec["ended"] == ended[i] and rec["catalog"]["models"] == 3
    assert status(out)["finished"]
    # a plan of hash version 2 was built by code whose physics settle other poses: refused,
    # saying why, and --force rebuilds every shard
    plan = json.loads((out / "plan.json").read_text())
    plan["config_hash_version"] = 2
    (out / "plan.json").write_text(json.dumps(plan))
    res = _cli(*args)
    assert res.returncode != 0 and "physics settle scenes into other poses" in res.stderr, res.stderr
    assert len(res.stderr.strip().splitlines()) == 1
    res = _cli(*args, "--force")
    assert res.returncode == 0 and "2 shards built" in res.stdout, res.stdout + res.stderr


# ---- the reader --------------------------------------------------------------------------

def _all_rows(ds) -> dict:
    return ds.batch(np.arange(len(ds)))


@pytest.mark.blender
def test_no_single_bit_flip_of_a_shard_is_served_silently(tiny_copy):
    _, out, *_ = tiny_copy
    shard = paths.shard_path(out, paths.CROPS, 0)
    good = shard.read_bytes()
    ref = _all_rows(dataset.open(out))
    ref_rows = dataset.open(out).rows_sampled(range(len(ref["rgb"])))
    rng = np.random.default_rng(0)
    n_bits = len(good) * 8
    # every bit of the footer's last 4 KB and of the file's first page headers, then random
    bits = np.concatenate([np.arange(n_bits - 4096 * 8, n_bits, 61), np.arange(0, 4096 * 8, 61),
                           rng.integers(0, n_bits, 300)])
    caught = 0
    for b in bits:
        data = bytearray(good)
        data[b // 8] ^= 1 << (b % 8)
        shard.write_bytes(bytes(data))
        try:
            ds = dataset.open(out)
            got = _all_rows(ds)
            rows = ds.rows_sampled(range(len(ds)))
        except ScenegenError:
            caught += 1
            continue
        for k, v in ref.items():  # served: it must be the original data
            assert np.array_equal(np.asarray(got[k]), np.asarray(v)), (int(b), k)
        assert rows == ref_rows, int(b)
    shard.write_bytes(good)
    assert caught == len(bits)  # every flip changes the sha256 the manifest holds


def _read_in_spawned_worker(ds, q):
    try:
        q.put(("ok", int(ds[0]["scene_index"])))
    except DamagedFileError as exc:
        q.put(("refused", str(exc)))


@pytest.mark.blender
def test_a_pickled_dataset_refuses_a_shard_replaced_after_it_was_opened(tiny_copy, tmp_path):
    cfg, out, models, labels, args = tiny_copy
    ds = dataset.open(out)
    other = tmp_path / "other"
    assert _cli(*[a if a != out else other for a in args], "--seed", 9).returncode == 0
    shutil.copy(paths.shard_path(other, paths.CROPS, 0), paths.shard_path(out, paths.CROPS, 0))
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_read_in_spawned_worker, args=(ds, q))
    p.start()
    kind, what = q.get(timeout=120)
    p.join(60)
    assert kind == "refused" and "replaced since this dataset was opened" in what, what


# ---- one writer at a time: real processes, paused at named points ------------------------

def _popen(*args, env=None):
    return subprocess.Popen([*SCENEGEN, *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, **(env or {})})


def _pause(tmp_path: Path, point: str, seconds: float) -> dict:
    (tmp_path / "flags").mkdir(exist_ok=True)
    return {"SCENEGEN_PAUSE_AT": f"{point}={seconds}", "SCENEGEN_PAUSE_DIR": str(tmp_path / "flags")}


def _reached(proc, tmp_path: Path, point: str, limit: float = 180) -> None:
    t0 = time.perf_counter()
    while not list((tmp_path / "flags").glob(f"{point}.{proc.pid}")):
        if proc.poll() is not None:
            pytest.fail(f"ended before {point}: {proc.communicate()}")
        assert time.perf_counter() - t0 < limit, f"never reached {point}"
        time.sleep(0.05)


@pytest.mark.blender
@pytest.mark.slow
def test_force_in_the_window_before_the_first_shard_lock_is_refused_naming_the_build(tiny_copy,
                                                                                     tmp_path):
    """Build A has planned and holds no shard lock yet; B (--seed 7 --force) and an ingest
    into the folder are refused in one line naming A, and A builds its own data."""
    cfg, out, models, labels, args = tiny_copy
    for kind in paths.SHARD_KINDS:
        paths.shard_path(out, kind, 1).unlink()  # A has a shard to build
    a = _popen(*args, env=_pause(tmp_path, "planned", 6))
    _reached(a, tmp_path, "planned")
    for other in ([*args, "--seed", 7, "--force"],
                  ["models", "ingest", models, "--out", out, "--labels", labels]):
        res = _cli(*other)
        assert res.returncode == 2, res.stdout + res.stderr
        line, = res.stderr.strip().splitlines()
        assert f"scenegen build (host {socket.gethostname()}, pid {a.pid}" in line, line
        assert "is writing this folder now" in line and "--wait" in line, line
    stdout, stderr = a.communicate(timeout=600)
    assert a.returncode == 0, stdout + stderr
    assert "1 shards built, 1 already complete" in stdout, stdout
    assert read_plan(out)["config_hash"] == cfg.hash() and status(out)["finished"]
    assert len(dataset.open(out)) > 0


@pytest.mark.blender
@pytest.mark.slow
def test_a_build_whose_plan_changed_under_it_stops_with_exit_1_and_says_so(tiny_copy, tmp_path):
    """Something that ignores the lock (an older scenegen, a hand edit) writes another
    config's plan.json while build A's workers start: A builds nothing of it, exits 1."""
    cfg, out, models, labels, args = tiny_copy
    for kind in paths.SHARD_KINDS:
        paths.shard_path(out, kind, 1).unlink()
    a = _popen(*args, env=_pause(tmp_path, "planned", 3))
    _reached(a, tmp_path, "planned")
    plan = json.loads((out / paths.PLAN).read_text())
    plan["config_hash"] = "feedfacefeedface"
    (out / paths.PLAN).write_text(json.dumps(plan))
    stdout, stderr = a.communicate(timeout=600)
    assert a.returncode == 1, stdout + stderr
    assert "its plan changed under this run" in stderr and "Traceback" not in stderr, stderr
    assert "feedfacefeedface" in stderr and "1 shards built" not in stdout, stdout + stderr
    assert not paths.shard_path(out, paths.CROPS, 1).exists()  # nothing of it was built


@pytest.mark.blender
def test_the_files_shards_share_are_verified_too_and_damage_names_them(tiny_copy):
    """Bit flips in models.parquet, views.parquet and a depth-view file: DamagedFileError
    naming the file (against the manifest's digests), never a KeyError or a column gone;
    without digests (an older manifest) a lost column still names the file."""
    _, out, *_ = tiny_copy
    ds = dataset.open(out)
    mid = next(iter(ds.models))
    ref_views, ref_depth = ds.views(80), ds.depth_views(mid, 80)
    man = json.loads((out / paths.MANIFEST).read_text())
    assert {paths.MODELS, paths.VIEWS, f"{paths.DEPTH_VIEWS}/{mid}.parquet"} <= set(man["assets"])
    files = {paths.MODELS: lambda: dataset.open(out),
             paths.VIEWS: lambda: dataset.open(out).views(80),
             f"{paths.DEPTH_VIEWS}/{mid}.parquet": lambda: dataset.open(out).depth_views(mid, 80)}
    for rel, read in files.items():
        f = out / rel
        good = f.read_bytes()
        n = len(good) * 8
        for b in [*range(n - 2048 * 8, n, 257), *range(0, 2048 * 8, 257)]:
            data = bytearray(good)
            data[b // 8] ^= 1 << (b % 8)
            f.write_bytes(bytes(data))
            with pytest.raises(DamagedFileError, match=str(f)):
                read()
        f.write_bytes(good)
    assert np.array_equal(dataset.open(out).views(80)["quat_m2c"], ref_views["quat_m2c"])
    assert np.array_equal(dataset.open(out).depth_views(mid, 80), ref_depth)
    # a manifest of an older scenegen records no digests: the columns are still checked
    del man["assets"]
    (out / paths.MANIFEST).write_text(json.dumps(man))
    import pyarrow.parquet as pq

    t = pq.read_table(out / paths.MODELS)
    pq.write_table(t.drop(["n_hulls", "sym_note"]), out / paths.MODELS)
    with pytest.raises(DamagedFileError, match="models.parquet: has no column n_hulls, sym_note"):
        dataset.open(out)


@pytest.mark.blender
def test_a_plan_that_shrank_moves_the_shards_it_no_longer_has_out_of_crops(tiny_copy):
    import pyarrow.dataset as pads

    cfg, out, models, labels, args = tiny_copy
    res = _cli(*args, "--scenes", 1)  # 2 scenes in shards of 1 -> 1 scene: shard 1 retired
    assert res.returncode == 0, res.stdout + res.stderr
    assert "moved to" in res.stderr and "retired" in res.stderr, res.stderr
    assert not paths.shard_path(out, paths.CROPS, 1).exists()
    assert (out / paths.RETIRED / paths.CROPS / "shard-00001.parquet").exists()
    rows = pads.dataset(out / paths.CROPS, format="parquet").count_rows()
    assert rows == len(dataset.open(out)) > 0
    res = _cli(*args)  # grown again: shard 1 is built again, nothing is read from retired/
    assert res.returncode == 0 and "1 shards built" in res.stdout, res.stdout + res.stderr


@pytest.mark.parametrize("after_s", [0.4, 0.9, 1.4])
def test_a_sigint_at_any_moment_ends_the_command_with_130(tmp_path, after_s):
    """Ctrl-C while trimesh imports (its optional imports catch everything), or later."""
    import signal

    proc = _popen("models", "ingest", catalog.DEMO_DIR, "--out", tmp_path / "cat", "--workers", 1)
    time.sleep(after_s)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 130, (stdout, stderr)
    assert "stopped by SIGINT" in stderr and "Traceback" not in stderr, stderr


def test_submit_local_dry_run_builds_nothing(tmp_path):
    from scenegen.pipeline.plan import make_plan

    cfg = Config()
    cfg.dataset.scenes, cfg.dataset.shard_size = 2, 1
    cfg.catalog.estimate_symmetry = False
    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models)
    out = tmp_path / "ds"
    make_plan(cfg, out, models, progress=False, workers=1)
    before = _tree(out)
    res = _cli("submit", out, "--backend", "local", "--dry-run")
    assert res.returncode == 0 and "would run 2 shard(s)" in res.stdout, res.stdout + res.stderr
    assert _tree(out) == before and not (out / paths.CROPS).exists()


@pytest.mark.blender
def test_a_shard_of_another_schema_is_stale_and_a_resumed_build_rewrites_it(tiny_copy):
    cfg, out, models, labels, args = tiny_copy
    rec = records.read_record(out, 1)
    assert rec["schema_version"] == schema.SCHEMA_VERSION
    records.write_record(out, 1, {**rec, "schema_version": "2"})  # written by an older scenegen
    st = status(out)
    assert st["shards_by_state"]["stale"] == [1], st
    assert "written in schema 2, this scenegen writes schema" in st["failed"][0]["error"]
    res = _cli(*args)
    assert res.returncode == 0 and "1 shards built (1 of them stale" in res.stdout, res.stdout
    assert records.read_record(out, 1)["schema_version"] == schema.SCHEMA_VERSION
