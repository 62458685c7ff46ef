"""A cluster ingest's chunks read a file only as its plan hashed it, never cache what a
missing or changed file gave, and the merge needs no option retyped (issue 54). Run through
`--backend local` and `models ingest-chunk`, the commands a SLURM or Kubernetes task runs
(tests/test_jobs.py runs them through a real SLURM array)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from scenegen import catalog

SCENEGEN = [sys.executable, "-m", "scenegen"]
FAST = ["--set", "catalog.vhacd_resolution=10000", "--workers", "1"]


def _cli(*args, timeout=300):
    return subprocess.run([*SCENEGEN, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout)


def _models(tmp_path: Path, names=("hex_nut.ply", "plain_washer.ply")) -> Path:
    models = tmp_path / "models"
    models.mkdir()
    for n in names:
        shutil.copy(catalog.DEMO_DIR / n, models)
    return models


def _planned(models: Path, out: Path, *extra) -> subprocess.CompletedProcess:
    """The chunk plan written and nothing run (--dry-run): what a cluster task later reads."""
    res = _cli("models", "ingest", models, "--out", out, *FAST, *extra, "--backend", "local",
               "--dry-run", "--chunk-size", "5")
    assert res.returncode == 0, res.stdout + res.stderr
    return res


def _catalog(out: Path) -> dict:
    return {r["source_path"]: r for r in pq.read_table(out / "models.parquet").to_pylist()}


@pytest.mark.slow
def test_a_file_edited_after_planning_is_never_catalogued_under_the_planned_bytes(tmp_path):
    models = _models(tmp_path)
    out = tmp_path / "cat"
    _planned(models, out)
    nut = models / "hex_nut.ply"
    original = nut.read_bytes()
    nut.write_bytes((catalog.DEMO_DIR / "square_nut.ply").read_bytes())  # edited after planning
    res = _cli("models", "ingest-chunk", out, "--index", "0", "--workers", "1")
    assert res.returncode == 1, res.stdout + res.stderr
    line, = [ln for ln in res.stderr.splitlines() if "skipped" in ln]
    assert "hex_nut.ply" in line and "bytes changed after the ingest was planned" in line, line
    assert "1 skipped" in res.stdout, res.stdout
    rec = json.loads((out / "ingest" / "chunk-00000.json").read_text())
    assert rec["status"] == "partial" and [s[0] for s in rec["skipped"]] == ["hex_nut.ply"]
    # the merge reads the file as it is now (its own digest); restored, it is itself again
    res = _cli("models", "ingest", models, "--out", out, *FAST)
    assert res.returncode == 0, res.stdout + res.stderr
    assert _catalog(out)["hex_nut.ply"]["sym_orders"][2] == 4  # the square nut's bytes
    nut.write_bytes(original)
    res = _cli("models", "ingest", models, "--out", out, *FAST)
    assert res.returncode == 0, res.stdout + res.stderr
    got = _catalog(out)["hex_nut.ply"]
    import hashlib

    assert got["sha256"] == hashlib.sha256(original).hexdigest()
    assert got["sym_orders"][2] == 6, got["sym_orders"]


@pytest.mark.slow
def test_a_file_missing_while_its_chunk_runs_is_not_cached_and_is_read_once_restored(tmp_path):
    models = _models(tmp_path)
    out = tmp_path / "cat"
    _planned(models, out)
    washer = models / "plain_washer.ply"
    kept = tmp_path / "kept.ply"
    washer.rename(kept)
    res = _cli("models", "ingest-chunk", out, "--index", "0", "--workers", "1")
    assert res.returncode == 1 and "plain_washer.ply: could not be read" in res.stderr, \
        res.stdout + res.stderr
    n_cached = len(list((out / "cache").glob("*.json")))
    assert n_cached == 1  # the hex nut's record alone
    kept.rename(washer)
    res = _cli("models", "ingest-chunk", out, "--index", "0", "--workers", "1")
    assert res.returncode == 0 and "1 of 2 files read" in res.stdout, res.stdout + res.stderr
    assert len(list((out / "cache").glob("*.json"))) == 2


@pytest.mark.slow
def test_the_merge_command_carries_the_plans_options_and_a_plain_ingest_with_others_is_refused(
        tmp_path):
    models = _models(tmp_path, ("hex_nut.ply",))
    out = tmp_path / "cat"
    res = _cli("models", "ingest", models, "--out", out, *FAST, "--set",
               "catalog.scale_policy=none", "--backend", "local")
    assert res.returncode == 0, res.stdout + res.stderr
    merge = res.stdout.split("next, the merge: ")[1].strip()
    assert "--set catalog.scale_policy=none" in merge and "catalog.vhacd_resolution=10000" in merge
    refused = _cli("models", "ingest", models, "--out", out, *FAST)  # scale_policy=fit
    assert refused.returncode == 2, refused.stdout + refused.stderr
    line, = refused.stderr.strip().splitlines()
    assert "catalog.scale_policy = 'none' planned, 'fit' given" in line and merge in line, line
    import shlex

    done = subprocess.run([*SCENEGEN, *shlex.split(merge)[1:]], capture_output=True, text=True,
                          timeout=300)  # as printed: every file a cache hit
    assert done.returncode == 0 and "(1 from cache)" in done.stdout, done.stdout + done.stderr
    assert _catalog(out)["hex_nut.ply"]["scale_policy"] == "none"
    st = _cli("status", out)
    assert "merged into the catalog" in st.stdout, st.stdout + st.stderr
    again = _cli("models", "ingest", models, "--out", out, *FAST)  # merged: any options again
    assert again.returncode == 0, again.stdout + again.stderr


def test_a_fifo_in_the_models_folder_is_rejected_without_being_opened(tmp_path):
    models = _models(tmp_path, ("hex_nut.ply",))
    os.mkfifo(models / "stuck.stl")
    res = _cli("models", "ingest", models, "--out", tmp_path / "cat", *FAST, timeout=120)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "stuck.stl: not a regular file (a FIFO)" in res.stdout, res.stdout


def test_a_planned_file_replaced_by_a_fifo_is_skipped_at_once_and_never_cached(tmp_path):
    """A file of the chunk plan replaced by a FIFO before its chunk runs: the chunk does not
    block on it (it is not opened for reading; a reader timeout of 60 s is never reached),
    it is skipped with a line and not cached, and once the file is back it is read."""
    import time

    models = _models(tmp_path)
    out = tmp_path / "cat"
    _planned(models, out, "--set", "catalog.reader_timeout_s=60")
    washer = models / "plain_washer.ply"
    kept = tmp_path / "kept.ply"
    washer.rename(kept)
    os.mkfifo(washer)
    t0 = time.monotonic()
    res = _cli("models", "ingest-chunk", out, "--index", "0", "--workers", "1", timeout=120)
    assert time.monotonic() - t0 < 45, "the chunk waited on the FIFO"
    assert res.returncode == 1, res.stdout + res.stderr
    line, = [ln for ln in res.stderr.splitlines() if "plain_washer.ply" in ln]
    assert "not a regular file" in line and "not cached" in line, line
    assert len(list((out / "cache").glob("*.json"))) == 1  # the hex nut's record alone
    washer.unlink()
    kept.rename(washer)
    res = _cli("models", "ingest-chunk", out, "--index", "0", "--workers", "1")
    assert res.returncode == 0 and "1 of 2 files read" in res.stdout, res.stdout + res.stderr
    records = [json.loads(p.read_text()) for p in (out / "cache").glob("*.json")]
    assert sorted(r["status"] for r in records) == ["ok", "ok"]


def test_a_reader_timeout_is_never_cached_as_the_files_verdict(tmp_path, monkeypatch):
    """A reader past its time limit rejects the file for this run, and is not cached: the
    next ingest (with more time, or a quieter machine) reads it. The reader is slowed in
    the worker by a sitecustomize on its path (spawned workers import it)."""
    models = _models(tmp_path, ("hex_nut.ply",))
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(
        "import os, time\n"
        "if os.environ.get('SLOW_READER'):\n"
        "    import scenegen.catalog.cad as cad\n"
        "    real = cad.load\n"
        "    def slow(*a, **k):\n"
        "        time.sleep(30)\n"
        "        return real(*a, **k)\n"
        "    cad.load = slow\n")
    monkeypatch.setenv("PYTHONPATH", f"{hook}{os.pathsep}{os.environ.get('PYTHONPATH', '')}")
    monkeypatch.setenv("SLOW_READER", "1")
    out = tmp_path / "cat"
    res = _cli("models", "ingest", models, "--out", out, *FAST, "--set",
               "catalog.reader_timeout_s=3", timeout=120)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "timed out after 3 s" in res.stdout and "not cached" in res.stdout, res.stdout
    assert not list((out / "cache").glob("*.json"))
    monkeypatch.delenv("SLOW_READER")
    res = _cli("models", "ingest", models, "--out", out, *FAST)
    assert res.returncode == 0 and "(0 from cache)" in res.stdout, res.stdout + res.stderr
