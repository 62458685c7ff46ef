"""Nothing wrong is served or called done: checksums that are checked, signals that end a run
cleanly, a plan that is bounded, one line (never a traceback) for every damaged input."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from helpers import descendants

from scenegen import dataset
from scenegen.config import Config
from scenegen.errors import ConfigError, DamagedFileError
from scenegen.pipeline import records
from scenegen.pipeline.plan import read_plan
from scenegen.pipeline.runner import run_planned_shard
from scenegen.pipeline.status import status
from scenegen.store import parquet, paths
from scenegen.store.hashing import sha256_file

SCENEGEN = [sys.executable, "-m", "scenegen"]


def _cli(*args, timeout=300, env=None):
    return subprocess.run([*SCENEGEN, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


def _flip_byte(path: Path, where: float = 0.5) -> None:
    data = bytearray(path.read_bytes())
    data[int(len(data) * where)] ^= 0x40
    with open(path, "r+b") as f:  # same size, written in place
        f.write(data)


@pytest.fixture
def copy_of_tiny(tiny_build, tmp_path):
    cfg, out, models, labels, _ = tiny_build
    dst = tmp_path / "ds"
    shutil.copytree(out, dst)
    return cfg, dst, models, labels, out


def _build_args(cfg: Config, out: Path, models: Path, labels: Path, tmp: Path) -> list:
    """The CLI arguments that rebuild tiny_build's config into `out`."""
    toml = tmp / "config.toml"
    toml.write_text(cfg.to_toml())
    return ["build", "--config", toml, "--models", models, "--labels", labels, "--out", out,
            "--workers", 2]


@pytest.mark.blender
def test_flipped_byte_is_corrupt_everywhere_and_a_resume_rebuilds_it(copy_of_tiny):
    cfg, out, _, _, original = copy_of_tiny
    shard = paths.shard_path(out, paths.CROPS, 1)
    _flip_byte(shard)
    plan = read_plan(out)
    st = status(out)
    assert st["counts"]["corrupt"] == 1 and st["shards_by_state"]["corrupt"] == [1], st
    assert "checksum differs" in st["failed"][0]["error"]
    assert not st["finished"]
    assert records.shards_to_do(out, plan) == [1]  # what build, submit --retry-failed run
    ds = dataset.open(out)
    with pytest.raises(DamagedFileError, match=r"shard-00001\.parquet checksum differs"):
        ds.batch(np.arange(len(ds)))  # the whole file's sha256, on first use in a process
    with pytest.raises(DamagedFileError, match=r"shard-00001\.parquet: row group \d+ \(rows"):
        parquet.columns(shard)  # below the reader, every page's CRC
    with pytest.raises(DamagedFileError, match="checksum differs"):
        dataset.open(out, verify=True)
    res = _cli("status", out)
    assert res.returncode == 1 and "1 corrupt" in res.stdout, res.stdout + res.stderr
    rec = run_planned_shard(out, 1)  # run-shard: rebuilds it, does not skip it
    assert rec["status"] == "complete" and not rec.get("skipped"), rec
    _assert_same_data(out, original)
    assert status(out)["finished"]
    assert len(dataset.open(out, verify=True)) == len(dataset.open(original))


@pytest.mark.blender
def test_a_truncated_or_deleted_shard_is_corrupt_not_a_killed_worker(copy_of_tiny):
    _, out, *_ = copy_of_tiny
    f0 = paths.shard_path(out, paths.SCENES, 0)
    f0.write_bytes(f0.read_bytes()[:100])
    paths.shard_path(out, paths.CROPS, 1).unlink()
    st = status(out)
    why = {f["index"]: f["error"] for f in st["failed"]}
    assert st["counts"]["corrupt"] == 2, st
    assert "truncated" in why[0] and "missing (deleted after it was built)" in why[1], why


def test_an_unchanged_file_is_not_hashed_again_but_an_edited_one_is(tmp_path):
    from scenegen.store.manifest import remember_hashes, shard_files_problem

    out = tmp_path
    entry = {"index": 0, "files": {}}
    for kind in paths.SHARD_KINDS:
        p = paths.shard_path(out, kind, 0)
        p.parent.mkdir(parents=True)
        p.write_bytes(os.urandom(1000))
        entry["files"][kind] = {"bytes": 1000, "sha256": sha256_file(p)}
    remember_hashes(out, 0, entry["files"])
    assert shard_files_problem(out, entry) is None
    p = paths.shard_path(out, paths.CROPS, 0)
    st = p.stat()
    _flip_byte(p)
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))  # mtime put back: ctime still moved
    assert "checksum differs" in shard_files_problem(out, entry)


def _wait_for(pred, timeout=120.0, step=0.1):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if pred():
            return True
        time.sleep(step)
    return False


@pytest.fixture(scope="module")
def slow_reference(tiny_build, tmp_path_factory):
    """tiny_build's config at 64 spp (a shard renders for seconds, long enough to be stopped
    in the middle), built once without interruption: (argv for an OUT, the reference OUT)."""
    cfg, _, models, labels, _ = tiny_build
    cfg = Config.from_dict(cfg.to_dict())
    cfg.render.spp = 64
    root = tmp_path_factory.mktemp("slow_reference")

    def argv(out: Path) -> list[str]:
        return [*SCENEGEN, *map(str, _build_args(cfg, out, models, labels, root))]

    ref = root / "ref"
    res = subprocess.run(argv(ref), capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stdout + res.stderr
    return argv, ref


@pytest.mark.slow
@pytest.mark.blender
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_the_build_cleanly_and_a_rerun_is_identical(sig, slow_reference, tmp_path):
    argv, original = slow_reference
    out = tmp_path / "ds"
    shutil.copytree(original, out)  # the catalog (cached), then every shard gone
    for d in (paths.CROPS, paths.SCENES, paths.STATUS, paths.LOGS):
        shutil.rmtree(out / d)
    (out / paths.MANIFEST).unlink()
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    env = {**os.environ, "TMPDIR": str(tmp)}
    # its own session: SIGINT goes to the whole group, as a terminal's Ctrl-C does
    proc = subprocess.Popen(argv(out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True)

    def rendering():
        if proc.poll() is not None:
            pytest.fail(f"the build ended before it was stopped: {proc.communicate()}")
        return any("rendering" in p.read_text() for p in (out / paths.LOGS).glob("shard-*.log"))

    assert _wait_for(rendering), "no shard started rendering"
    tree = descendants(proc.pid)
    assert tree, "the build runs its shards in worker processes"
    if sig == signal.SIGINT:
        os.killpg(proc.pid, sig)
    else:
        proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    name = signal.Signals(sig).name
    assert proc.returncode == 128 + sig, stdout + stderr
    last = stderr.strip().splitlines()[-1]
    assert last.startswith(f"stopped by {name}: ") and "re-run the same command" in last, stderr
    assert "Traceback" not in stderr, stderr
    assert _wait_for(lambda: not [p for p in tree if os.path.exists(f"/proc/{p}")], 15), \
        [open(f"/proc/{p}/cmdline").read() for p in tree if os.path.exists(f"/proc/{p}")]
    assert not list(tmp.iterdir()), list(tmp.iterdir())  # no blender_* / scenegen-* left
    man = json.loads((out / paths.MANIFEST).read_text())
    assert man["shards"] and not all(s["status"] == "complete" for s in man["shards"])
    stopped = [records.read_record(out, s["index"]) for s in man["shards"]
               if s["status"] != "complete"]
    assert stopped and all(r is None or (r["status"] == "failed" and r["error"].startswith(
        ("SIGTERM", "SIGINT"))) for r in stopped), stopped  # never left "running"
    rerun = subprocess.run(argv(out), capture_output=True, text=True, timeout=600, env=env)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    _assert_same_data(out, original)


def _assert_same_data(out: Path, original: Path) -> None:
    """Crop shards byte-identical; scene tables equal but for their wall-clock timings."""
    import pyarrow.parquet as pq

    for i in (0, 1):
        assert sha256_file(paths.shard_path(out, paths.CROPS, i)) == sha256_file(
            paths.shard_path(original, paths.CROPS, i)), i
        a, b = (pq.read_table(paths.shard_path(d, paths.SCENES, i)).to_pylist()
                for d in (out, original))
        for rows in (a, b):
            for r in rows:
                r.pop("render_s"), r.pop("crop_s")
                r["physics"] = {k: v for k, v in json.loads(r["physics"]).items() if k != "wall_s"}
                r["spec"] = json.loads(r["spec"])
                r["spec"]["physics"].pop("wall_s")
        assert a == b, i


@pytest.mark.slow
@pytest.mark.blender
def test_shards_held_by_another_process_are_not_called_built(copy_of_tiny, tmp_path):
    cfg, out, models, labels, _ = copy_of_tiny
    for kind in paths.SHARD_KINDS:
        paths.shard_path(out, kind, 0).unlink()
    argv = _build_args(cfg, out, models, labels, tmp_path)
    with records.shard_lock(out, 0):  # "another process" builds shard 0
        res = _cli(*argv)
        assert res.returncode == 1, res.stdout + res.stderr
        assert "1 shard(s) are being built by another process" in res.stderr, res.stderr
        waiting = subprocess.Popen([*SCENEGEN, *map(str, argv), "--wait"],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        time.sleep(3)
        assert waiting.poll() is None, waiting.communicate()
    stdout, stderr = waiting.communicate(timeout=300)  # the lock is free: it builds shard 0
    assert waiting.returncode == 0, stdout + stderr
    assert status(out)["finished"]


@pytest.mark.slow
def test_damaged_plan_and_manifest_are_one_line_and_a_build_repairs_them(copy_of_tiny, tmp_path):
    cfg, out, models, labels, _ = copy_of_tiny
    build = _build_args(cfg, out, models, labels, tmp_path)
    (out / paths.PLAN).write_text('{"shards": [')
    for cmd in (["status", out], ["finalize", out, "--no-qa"], ["run-shard", out, "--index", 0]):
        res = _cli(*cmd)
        assert res.returncode == 2, (cmd, res.stdout, res.stderr)
        line, = res.stderr.strip().splitlines()
        assert "plan.json: the build plan is damaged" in line and "--force" in line, line
    res = _cli(*build)  # the manifest vouches for this config: the plan is written again
    assert res.returncode == 0 and "0 shards built, 2 already complete" in res.stdout, res.stderr
    (out / paths.MANIFEST).write_text("{")
    res = _cli("qa", out)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    line, = res.stderr.strip().splitlines()
    assert "manifest.json: the dataset manifest is damaged" in line and "finalize" in line, line
    with pytest.raises(DamagedFileError, match="manifest.json: the dataset manifest is damaged"):
        dataset.open(out)
    res = _cli("finalize", out, "--no-qa")  # as the message says: written again from records
    assert res.returncode == 0, res.stdout + res.stderr
    assert len(dataset.open(out)) > 0
    (out / paths.MANIFEST).write_text("{")
    res = _cli(*build)  # the plan vouches for the config: the manifest is written again
    assert res.returncode == 0 and "2 already complete" in res.stdout, res.stderr
    assert len(dataset.open(out)) > 0
    (out / paths.PLAN).write_text("[")
    (out / paths.MANIFEST).unlink()  # nothing vouches for the config: refused, --force named
    res = _cli(*build)
    assert res.returncode == 2 and "--force" in res.stderr, res.stderr
    res = _cli(*build, "--force")  # the same options: the plan again, every shard kept
    assert res.returncode == 0 and "0 shards built, 2 already complete" in res.stdout, res.stderr
    assert read_plan(out)["config_hash"] == cfg.hash()


@pytest.mark.slow
def test_read_only_dataset_qa_writes_elsewhere_and_finalize_says_why(copy_of_tiny, read_only,
                                                                      tmp_path):
    _, out, *_ = copy_of_tiny
    ro = read_only(out)
    for cmd, words in ((["qa", ro], "--out DIR"), (["finalize", ro], "writable")):
        res = _cli(*cmd)
        assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
        line, = res.stderr.strip().splitlines()
        assert "Read-only file system" in line and words in line, line
    res = _cli("qa", ro, "--out", tmp_path / "report")
    assert res.returncode == 0, res.stdout + res.stderr
    assert (tmp_path / "report" / "report.html").exists()
    assert _cli("status", ro).returncode == 0


def test_plans_past_the_limits_are_refused_before_any_work(tmp_path):
    t0 = time.perf_counter()
    res = _cli("build", "--dry-run", "--scenes", 10**6, "--shard-size", 1, "--out", tmp_path / "x")
    assert res.returncode == 2, res.stdout + res.stderr
    assert "100,000 shards" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    res = _cli("build", "--scenes", 10**9, "--out", tmp_path / "x")
    assert res.returncode == 2 and "<= 100,000,000" in res.stderr, res.stderr
    assert not (tmp_path / "x").exists() and time.perf_counter() - t0 < 30
    cfg = Config()
    with pytest.raises(ConfigError, match="render.spp"):
        cfg.set("render.spp", 1e20)
    for section, f in ((s, f) for s in ("dataset", "catalog", "scene", "physics", "cameras",
                                        "light", "render", "crops", "labels")
                       for f in __import__("dataclasses").fields(getattr(cfg, s))):
        r = f.metadata.get("rule")
        if r is not None and r.choices is None:
            assert r.le is not None or r.lt is not None, f"{section}.{f.name} has no upper bound"


@pytest.mark.slow
def test_duplicate_and_rejected_model_files(tmp_path):
    from scenegen import catalog

    models = tmp_path / "models"
    models.mkdir()
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models / "nut.ply")
    shutil.copy(catalog.DEMO_DIR / "hex_nut.ply", models / "same_nut_again.ply")
    shutil.copy(catalog.DEMO_DIR / "plain_washer.ply", models / "washer.ply")
    (models / "broken.stl").write_bytes(b"solid x\nfacet normal 0 0 1\n")
    res = _cli("models", "ingest", models, "--out", tmp_path / "cat", "--workers", 1)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "duplicate same_nut_again.ply: byte-identical to nut.ply" in res.stdout, res.stdout
    assert "rejected  broken.stl" in res.stdout and "1 of 4 files rejected" in res.stderr
    recs = {r.source_path: r for r in catalog.read_catalog(tmp_path / "cat")}
    assert [p for p, r in recs.items() if r.status == "ok"] == ["nut.ply", "washer.ply"]
    info = json.loads((tmp_path / "cat" / "models_info.json").read_text())
    assert len(info) == 2
