"""The Ray backend against a real Ray head on this machine (`ray start --head`, a cluster of
one node): a build's shards and a catalog's chunks as Ray tasks give the local backend's
files byte for byte, and a task whose process is killed mid-shard is run again by Ray."""

import hashlib
import json
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from scenegen import catalog
from scenegen.pipeline import records
from scenegen.store import paths

ray = pytest.importorskip("ray", reason="`make test` installs Ray (the ray extra)")

pytestmark = [pytest.mark.slow, pytest.mark.blender]

SCENEGEN = [sys.executable, "-m", "scenegen"]
TINY = ["render.width=96", "render.height=72", "render.spp=4", "cameras.n_oblique=2",
        "cameras.n_overhead=0", "scene.objects_min=1", "scene.objects_max=2",
        "labels.depth_view_size=16", "crops.size=32", "crops.min_px_visib=5"]
SETS = [a for s in TINY for a in ("--set", s)]
RAY = Path(sys.executable).with_name("ray")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def head(tmp_path_factory):
    """A Ray head of 2 CPUs on a free port (its temporary files in a short folder of its
    own: Ray's sockets live there), with a token of its own (Ray 2.61 authenticates every
    client: the submitting process gets it in RAY_AUTH_TOKEN, as a user's would), stopped
    after the module's tests. Yields (address, the variables a client needs)."""
    temp = Path(f"/tmp/ray-sg-{os.getpid()}")
    port = _free_port()
    client = {"RAY_AUTH_MODE": "token", "RAY_AUTH_TOKEN": secrets.token_hex(32)}
    env = {**os.environ, "RAY_USAGE_STATS_ENABLED": "0", **client}
    up = subprocess.run([str(RAY), "start", "--head", f"--port={port}", "--num-cpus=2",
                         "--num-gpus=0", "--include-dashboard=false", f"--temp-dir={temp}",
                         "--object-store-memory=100000000",
                         "--disable-usage-stats"], capture_output=True, text=True, env=env,
                        timeout=180)
    assert up.returncode == 0, up.stdout + up.stderr
    try:
        yield f"127.0.0.1:{port}", client
    finally:
        subprocess.run([str(RAY), "stop", "--force"], capture_output=True, timeout=120)
        shutil.rmtree(temp, ignore_errors=True)


def _run(*args, timeout=600, env=None):
    return subprocess.run([*SCENEGEN, *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env={**os.environ, **(env or {})})


def _models(tmp_path: Path, names=("hex_nut.ply", "plain_washer.ply")) -> Path:
    models = tmp_path / "models"
    models.mkdir(exist_ok=True)
    for n in names:
        shutil.copy(catalog.DEMO_DIR / n, models)
    return models


def _plan(tmp_path: Path, name: str, scenes: int) -> Path:
    out = tmp_path / name
    res = _run("plan", "--models", _models(tmp_path), "--scenes", scenes, "--shard-size", 1,
               "--preset", "preview", "--out", out, *SETS)
    assert res.returncode == 0, res.stdout + res.stderr
    return out


def _shards(out: Path) -> dict[str, object]:
    """The crop shards of OUT with their sha256 (their bytes), and the scenes shards' rows
    without what a clock measured (`render_s`, `crop_s`, physics' `wall_s`: other in any two
    builds, the local backend's twice included)."""
    import pyarrow.parquet as pq

    def clockless(x):
        if isinstance(x, dict):
            return {k: clockless(v) for k, v in x.items() if k != "wall_s"}
        return [clockless(v) for v in x] if isinstance(x, list) else x

    got: dict[str, object] = {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
                              for p in sorted((out / paths.CROPS).glob("shard-*.parquet"))}
    for p in sorted((out / paths.SCENES).glob("shard-*.parquet")):
        rows = pq.read_table(p).drop_columns(["render_s", "crop_s"]).to_pylist()
        got[str(p.relative_to(out))] = [
            {k: clockless(json.loads(v)) if k in ("spec", "physics") else v for k, v in r.items()}
            for r in rows]
    return got


def _task_process(out: Path, k: int) -> int | None:
    """The pid of the `scenegen run-shard OUT` that Ray task k runs (its index in its
    environment), or None."""
    for pid in map(int, filter(str.isdigit, os.listdir("/proc"))):
        try:
            cmd = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            env = Path(f"/proc/{pid}/environ").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"run-shard" in cmd and str(out.resolve()).encode() in cmd \
                and f"SCENEGEN_RAY_TASK_INDEX={k}".encode() in env:
            return pid
    return None


def test_four_shards_on_ray_are_the_local_builds_byte_for_byte_and_a_killed_one_is_retried(
        tmp_path, head):
    address, client = head
    local, on_ray = _plan(tmp_path, "local", 4), _plan(tmp_path, "ray", 4)
    res = _run("submit", local, "--backend", "local", "--max-parallel", 2)
    assert res.returncode == 0, res.stdout + res.stderr
    proc = subprocess.Popen([*SCENEGEN, "submit", str(on_ray), "--backend", "ray",
                             "--ray-address", address, "--cpus-per-task", "1", "--max-parallel",
                             "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **client})
    log1 = paths.log_path(on_ray, 1)
    killed, t0 = None, time.monotonic()
    while killed is None and proc.poll() is None and time.monotonic() - t0 < 300:
        if log1.exists() and "rendering" in log1.read_text():  # shard 1 is rendering: kill it
            killed = _task_process(on_ray, 1)
            if killed is not None:
                os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    out, err = proc.communicate(timeout=600)
    assert killed is not None, (out, err)
    assert proc.returncode == 0, out + err
    assert "4 shard(s) done, 0 failed" in out and "ray: job " in out, out
    task_log = (on_ray / "logs" / "ray-1.log").read_text()
    assert task_log.count("--- ") >= 2, task_log  # run twice: killed, then again
    rec = records.read_record(on_ray, 1)
    assert rec["status"] == "complete" and rec["ray_task_index"] == "1" and rec["ray_job_id"], rec
    assert rec["attempt"] == 2, rec
    assert _shards(on_ray) == _shards(local) and len(_shards(local)) >= 8
    fin = _run("finalize", on_ray, "--no-qa")
    assert fin.returncode == 0 and "verified" in fin.stdout, fin.stdout + fin.stderr
    assert json.loads((on_ray / "jobs" / "submissions.json").read_text())[-1]["backend"] == "ray"


def _catalog_files(root: Path) -> dict[str, str]:
    keep = ("models", "collision", "cache", "depth_views")
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()
            and (p.relative_to(root).parts[0] in keep
                 or p.name in ("models.parquet", "obj_ids.json", "models_info.json"))}


def test_an_ingest_in_chunks_on_ray_is_the_local_ingest(tmp_path, head):
    address, client = head
    models = _models(tmp_path, ("hex_nut.ply", "plain_washer.ply", "l_bracket.ply"))
    plan_args = ["--models", models, "--scenes", 1, "--preset", "preview", *SETS]
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    res = _run("plan", "--out", local, *plan_args)
    assert res.returncode == 0, res.stdout + res.stderr
    res = _run("models", "ingest", models, "--out", cluster, *SETS, "--backend", "ray",
               "--ray-address", address, "--chunk-size", 2, "--cpus-per-task", 1, env=client)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 to read in 2 chunk(s)" in res.stdout and "2 chunk(s) done, 0 failed" in res.stdout, \
        res.stdout
    for i in (0, 1):
        rec = json.loads((cluster / "ingest" / f"chunk-{i:05d}.json").read_text())
        assert rec["status"] == "complete" and rec["ray_task_index"] == str(i), rec
    res = _run("models", "ingest", models, "--out", cluster, *SETS)  # the merge
    assert res.returncode == 0, res.stdout + res.stderr
    res = _run("plan", "--out", cluster, *plan_args)
    assert res.returncode == 0, res.stdout + res.stderr
    assert _catalog_files(cluster) == _catalog_files(local)


def test_no_ray_cluster_is_one_line_naming_the_fix(tmp_path):
    out = _plan(tmp_path, "none", 1)
    res = _run("submit", out, "--backend", "ray", "--ray-address", f"127.0.0.1:{_free_port()}",
               timeout=300)
    assert res.returncode == 2, res.stdout + res.stderr
    line, = res.stderr.strip().splitlines()
    assert "no Ray cluster at" in line and "ray start --head" in line, line
    dry = _run("submit", out, "--backend", "ray", "--dry-run")
    assert dry.returncode == 0 and "ray: would run 1 shard(s)" in dry.stdout, dry.stdout + dry.stderr
