"""Cluster runs: plan, run-shard, status, finalize, submit; a real single-node SLURM; faults.

The CLI runs in subprocesses (what a scheduler task runs); shards are real Blender renders at
a tiny preview so that the faults are real: a SIGKILL in the middle of a render, a filesystem
error while writing, two processes on one shard.
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from scenegen import catalog
from scenegen.pipeline import records
from scenegen.pipeline.backends import common, k8s, task_index, task_threads
from scenegen.pipeline.backends import slurm as slurm_backend
from scenegen.pipeline.jobs import submit
from scenegen.store import paths

ROOT = Path(__file__).resolve().parents[1]
SCENEGEN = [sys.executable, "-m", "scenegen"]
TINY = ["render.width=96", "render.height=72", "cameras.n_oblique=2", "cameras.n_overhead=0",
        "scene.objects_min=1", "scene.objects_max=2", "labels.depth_view_size=16",
        "crops.size=64", "crops.min_px_visib=10"]


def _cli(*args, timeout=300, env=None, check=None):
    res = subprocess.run([*SCENEGEN, *map(str, args)], capture_output=True, text=True,
                         timeout=timeout, env=env)
    if check is not None:
        assert res.returncode == check, res.stdout + res.stderr
    return res


def _plan(tmp_path, scenes=4, spp=4, extra=()):
    models = tmp_path / "models"
    models.mkdir()
    for n in ("hex_nut.ply", "plain_washer.ply"):
        shutil.copy(catalog.DEMO_DIR / n, models)
    out = tmp_path / "out"
    sets = [a for s in [*TINY, f"render.spp={spp}", *extra] for a in ("--set", s)]
    _cli("plan", "--models", models, "--scenes", scenes, "--shard-size", 1, "--preset", "preview",
         "--out", out, *sets, check=0)
    return out


def _status(out) -> dict:
    return json.loads(_cli("status", out, "--json").stdout)


def _all_ids(out, plan) -> list[str]:
    return [i for s in plan["shards"] for i in pq.read_table(
        paths.shard_path(out, paths.CROPS, s["index"]), columns=["sample_id"]).column(0).to_pylist()]


def _assert_finished_dataset(out, n_scenes):
    """Exactly the planned scenes, no duplicate sample_id, every file verified."""
    plan = json.loads((out / "plan.json").read_text())
    fin = _cli("finalize", out, "--no-qa", check=0)
    assert "verified" in fin.stdout
    man = json.loads((out / "manifest.json").read_text())
    assert man["verified"] and [e["status"] for e in man["shards"]] == ["complete"] * n_scenes
    scenes = [i for s in plan["shards"] for i in pq.read_table(
        paths.shard_path(out, paths.SCENES, s["index"])).column("scene_index").to_pylist()]
    assert scenes == list(range(n_scenes))
    ids = _all_ids(out, plan)
    assert len(ids) == len(set(ids)) == man["samples"] > 0
    assert not [p for k in paths.SHARD_KINDS for p in (out / k).iterdir() if p.name.startswith(".")]


# --- pure parts ----------------------------------------------------------------------------

def test_array_spec_and_scheduler_indices():
    assert common.array_spec([0, 1, 2, 3]) == "0-3"
    assert common.array_spec([9, 0, 1, 3, 7, 8], 4) == "0-1,3,7-9%4"
    assert task_index({"SLURM_ARRAY_TASK_ID": "7"}) == 7
    assert task_index({"JOB_COMPLETION_INDEX": "1", "SCENEGEN_TASK_LIST": "3,8,9"}) == 8
    assert task_index({"JOB_COMPLETION_INDEX": "1", "SCENEGEN_SHARD_LIST": "3,8,9"}) == 8
    assert task_threads({"SLURM_CPUS_PER_TASK": "4"}) == 4
    assert task_threads({"SCENEGEN_THREADS": "3", "SLURM_CPUS_PER_TASK": "4"}) == 3
    with pytest.raises(Exception, match="--index"):
        task_index({})
    # a limit in seconds, written in SLURM's form and read back by its one parser
    for text in ("1:00:00", "30", "1-02:30", "UNLIMITED"):
        seconds = common.time_limit_s(text)
        assert common.slurm_seconds(common.slurm_time(seconds)) == seconds


def test_lock_is_exclusive_and_released_when_its_holder_is_killed(tmp_path):
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys,time; from scenegen.pipeline import records\n"
        f"with records.shard_lock({str(tmp_path)!r}, 3):\n"
        "    print('held', flush=True); time.sleep(60)")], stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    assert records.is_locked(tmp_path, 3)
    with pytest.raises(records.ShardBusy, match="another process"):
        with records.shard_lock(tmp_path, 3):
            pass
    holder.send_signal(signal.SIGKILL)
    holder.wait()
    assert not records.is_locked(tmp_path, 3)  # the kernel dropped it with the process
    with records.shard_lock(tmp_path, 3):
        pass


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    return _plan(tmp_path_factory.mktemp("planned"), scenes=5)


@pytest.mark.slow  # a real plan (catalog ingest) and CLI subprocesses
def test_plan_writes_the_plan_and_refuses_another_config(planned, tmp_path):
    plan = json.loads((planned / "plan.json").read_text())
    assert [s["scenes"] for s in plan["shards"]] == [[i, i + 1] for i in range(5)]
    assert plan["config"]["render"]["preset"] == "preview" and plan["models"] == 2
    assert (planned / "models.parquet").exists() and (planned / "manifest.json").exists()
    st = _status(planned)
    assert st["counts"]["missing"] == 5 and not st["finished"]
    res = _cli("plan", "--scenes", 5, "--shard-size", 2, "--out", planned)
    assert res.returncode == 2 and "--force" in res.stderr
    fin = _cli("finalize", planned)
    assert fin.returncode == 1 and "shard 0 (scenes 0..0): missing" in fin.stderr
    assert "--retry-failed" in fin.stderr
    assert not json.loads((planned / "manifest.json").read_text()).get("verified")
    res = _cli("run-shard", planned, "--index", 9)
    assert res.returncode == 2 and "shards 0..4" in res.stderr
    res = _cli("run-shard", planned, env={k: v for k, v in os.environ.items()
                                          if k not in ("SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX")})
    assert res.returncode == 2 and "SLURM_ARRAY_TASK_ID" in res.stderr


@pytest.mark.slow  # a real plan (catalog ingest) and CLI subprocesses
def test_slurm_script_from_the_template(planned):
    res = _cli("submit", planned, "--backend", "slurm", "--dry-run", "--partition", "cpu",
               "--max-parallel", 3, "--cpus-per-task", 4, "--time", "1:00:00",
               "--sbatch-arg=--account=lab", "--scenegen", "/opt/sg/bin/scenegen", check=0)
    s = res.stdout
    assert s.startswith("#!/bin/bash") and "@" not in s.replace("%A_%a", "")
    for line in ("#SBATCH --array=0-4%3", "#SBATCH --cpus-per-task=4", "#SBATCH --time=1:00:00",
                 "#SBATCH --partition=cpu", "#SBATCH --account=lab",
                 f"exec /opt/sg/bin/scenegen run-shard {planned.resolve()}",
                 f"#SBATCH --output={(planned / 'logs').resolve()}/slurm-%A_%a.out"):
        assert line in s, line
    assert _cli("submit", planned, "--backend", "slurm", "--time", "soon").returncode == 2


@pytest.mark.slow  # a real plan (catalog ingest) and CLI subprocesses
def test_k8s_indexed_job_manifest(planned):
    yaml = pytest.importorskip("yaml")
    res = _cli("submit", planned, "--backend", "k8s", "--image", "reg.example/scenegen:0.1",
               "--pvc", "datasets", "--max-parallel", 2, "--cpus-per-task", 3, check=0)
    path = Path(res.stdout.split("Indexed Job for 5 shards: ")[1].split()[0])
    job = yaml.safe_load(path.read_text())
    assert job["apiVersion"] == "batch/v1" and job["kind"] == "Job"
    spec = job["spec"]
    assert spec["completionMode"] == "Indexed" and spec["completions"] == 5
    assert spec["parallelism"] == 2
    pod = spec["template"]["spec"]
    assert pod["restartPolicy"] == "Never"
    (c,) = pod["containers"]
    assert c["image"] == "reg.example/scenegen:0.1"
    assert c["command"] == ["scenegen", "run-shard", str(planned.resolve())]
    assert {"name": "SCENEGEN_THREADS", "value": "3"} in c["env"]
    assert c["resources"]["requests"]["cpu"] == "3"
    assert c["volumeMounts"][0]["mountPath"] == str(planned.resolve())
    assert pod["volumes"][0]["persistentVolumeClaim"]["claimName"] == "datasets"
    assert _cli("submit", planned, "--backend", "k8s").returncode == 2  # no --image
    # a retry of chosen shards maps completion index -> shard through SCENEGEN_TASK_LIST
    from scenegen.pipeline.backends import BACKENDS

    args = argparse.Namespace(time=None, cpus_per_task=2, gpus_per_task=0, max_parallel=None,
                              scenegen=None)
    tasks = submit.shard_tasks(planned, json.loads((planned / "plan.json").read_text()), [1, 4],
                               args)
    job = k8s.indexed_job(tasks, BACKENDS["k8s"].time_limit_s(tasks), image="x")
    env = {e["name"]: e["value"] for e in job["spec"]["template"]["spec"]["containers"][0]["env"]}
    assert job["spec"]["completions"] == 2 and env["SCENEGEN_TASK_LIST"] == "1,4"
    assert yaml.safe_load(k8s.to_yaml(job)) == job
    # every pod has a deadline past the shard time limit run-shard enforces itself, and the
    # plan's config hash, which a task checks the plan against
    from scenegen.pipeline.plan import plan_config, read_plan, shard_timeout

    plan = read_plan(planned)
    assert job["spec"]["template"]["spec"]["activeDeadlineSeconds"] == \
        int(shard_timeout(plan_config(plan))) + submit.GRACE_S
    assert env["SCENEGEN_PLAN_CONFIG"] == plan["config_hash"]
    script = slurm_backend.script(tasks, BACKENDS["slurm"].time_limit_s(tasks))
    assert f"export SCENEGEN_PLAN_CONFIG={plan['config_hash']}" in script.splitlines()


@pytest.mark.slow  # a real plan (catalog ingest) and CLI subprocesses
def test_every_backend_dry_runs_what_it_would_submit_and_writes_nothing(planned):
    """--dry-run for each backend: slurm prints its script, k8s its manifest (a pod deadline
    from --time), local the shards it would build; OUT is left byte for byte as it was. Each
    backend's task-index variable is one run-shard reads."""
    import hashlib

    from scenegen.pipeline.backends import BACKENDS, index_env

    yaml = pytest.importorskip("yaml")

    def tree():
        return {str(p.relative_to(planned)): hashlib.sha256(p.read_bytes()).hexdigest()
                for p in sorted(planned.rglob("*")) if p.is_file() and p.suffix != ".lock"}

    before = tree()
    printed = {}
    for name, extra in (("slurm", []), ("k8s", ["--image", "x", "--time", "2:00:00"]),
                        ("ray", []), ("local", [])):
        res = _cli("submit", planned, "--backend", name, "--dry-run", *extra, check=0)
        printed[name] = res.stdout
        assert tree() == before, name
    assert set(printed) == set(BACKENDS)
    assert printed["ray"].startswith("ray: would run 5 shard(s) (0-4)"), printed["ray"]
    assert printed["slurm"].startswith("#!/bin/bash") and "#SBATCH --array=0-4" in printed["slurm"]
    job = yaml.safe_load(printed["k8s"])
    assert job["kind"] == "Job" and job["spec"]["completions"] == 5
    assert job["spec"]["template"]["spec"]["activeDeadlineSeconds"] == 7200
    assert "would run 5 shard(s) (0-4)" in printed["local"]
    for backend in BACKENDS.values():
        assert set(backend.index_env) <= set(index_env())
        for v in backend.index_env:
            assert task_index({v: "3"}) == 3


@pytest.mark.slow
@pytest.mark.blender
def test_run_shard_enforces_the_shard_time_limit_itself(tmp_path):
    """A render that runs past dataset.shard_timeout_s (here 1 s: Blender alone takes longer
    to load) fails its shard with a record that says so, and the task exits 1."""
    out = _plan(tmp_path, scenes=1, extra=["dataset.shard_timeout_s=1"])
    res = _cli("run-shard", out, "--index", 0, check=1)
    rec = records.read_record(out, 0)
    assert rec["status"] == "failed" and "timed out after 1 s" in rec["error"], rec
    assert "dataset.shard_timeout_s" in rec["error"] and "timed out" in res.stderr
    # a task whose plan was replaced since its job was submitted builds nothing
    env = {**os.environ, "SCENEGEN_PLAN_CONFIG": "0123456789abcdef"}
    res = subprocess.run([*SCENEGEN, "run-shard", str(out), "--index", "0"], capture_output=True,
                         text=True, env=env, timeout=300)
    assert res.returncode == 1 and "its plan changed under this run" in res.stderr, res.stderr


@pytest.mark.slow  # a real plan (catalog ingest) and CLI subprocesses
def test_gpu_tasks_ask_the_scheduler_for_their_own_gpus(tmp_path, planned):
    """A plan that renders on OPTIX: the SLURM script asks for N GPUs per task and the
    Kubernetes container for N nvidia.com/gpu (read back); without --gpus-per-task it warns,
    and a CPU plan refuses it. (The single-node SLURM here defines no GPUs: no GPU job can run
    here, so what is checked is what would be submitted.)"""
    yaml = pytest.importorskip("yaml")
    gpu = _plan(tmp_path, scenes=3, extra=["render.device=OPTIX"])
    res = _cli("submit", gpu, "--backend", "slurm", "--dry-run", "--gpus-per-task", 2, check=0)
    lines = res.stdout.splitlines()
    assert "#SBATCH --ntasks=1" in lines and "#SBATCH --gpus-per-task=2" in lines
    assert lines.index("#SBATCH --gpus-per-task=2") < lines.index("set -euo pipefail")
    assert "no rate was measured on a GPU (render.device=OPTIX)" in res.stderr
    res = _cli("submit", gpu, "--backend", "k8s", "--image", "x", "--gpus-per-task", 1, check=0)
    path = Path(res.stdout.split("Indexed Job for 3 shards: ")[1].split()[0])
    pod = yaml.safe_load(path.read_text())["spec"]["template"]["spec"]
    assert pod["containers"][0]["resources"]["limits"]["nvidia.com/gpu"] == "1"
    assert {"key": "nvidia.com/gpu", "operator": "Exists",
            "effect": "NoSchedule"} in pod["tolerations"]
    res = _cli("submit", gpu, "--backend", "slurm", "--dry-run", check=0)
    assert "no --gpus-per-task was given" in res.stderr and "#SBATCH --gpus" not in res.stdout
    res = _cli("submit", planned, "--backend", "slurm", "--dry-run", "--gpus-per-task", 1)
    assert res.returncode == 2 and "the plan renders on the CPU" in res.stderr
    res = _cli("run-shard", planned, "--index", 0, "--gpus", "0")
    assert res.returncode == 2 and "render.device is CPU" in res.stderr
    res = _cli("submit", planned, "--backend", "k8s", "--image", "x")
    assert "nvidia.com/gpu" not in Path(res.stdout.split("shards: ")[1].split()[0]).read_text()


# --- real SLURM ----------------------------------------------------------------------------

@pytest.fixture
def slurm(tmp_path):
    """A real single-node SLURM cluster (render_jobs/local_slurm.sh), stopped by PID after."""
    if os.geteuid() != 0:
        pytest.skip("a local SLURM cluster needs root (slurmd runs jobs as root here)")
    script = ROOT / "render_jobs" / "local_slurm.sh"
    missing = [c for c in ("slurmctld", "slurmd", "sbatch", "munged") if shutil.which(c) is None]
    assert not missing, (f"SLURM is not installed ({', '.join(missing)}): `make install-slurm` "
                         f"(a step of `make test`) installs it")
    d = tmp_path / "slurm"
    up = subprocess.run([str(script), "start", str(d)], capture_output=True, text=True, timeout=120)
    assert up.returncode == 0, up.stdout + up.stderr
    env = {**os.environ, "SLURM_CONF": str(d / "slurm.conf")}
    try:
        yield env
    finally:
        subprocess.run([str(script), "stop", str(d)], timeout=60)


def _wait_slurm(env, job_id, timeout=400):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        q = subprocess.run(["squeue", "-h", "-j", job_id], capture_output=True, text=True, env=env)
        if q.returncode == 0 and not q.stdout.strip():
            return
        time.sleep(1)
    raise AssertionError(f"SLURM job {job_id} still queued after {timeout} s")


@pytest.mark.slow
@pytest.mark.blender
def test_a_real_slurm_array_builds_a_complete_verified_dataset(tmp_path, slurm):
    out = _plan(tmp_path, scenes=4)
    res = subprocess.run([*SCENEGEN, "submit", str(out), "--backend", "slurm",
                          "--cpus-per-task", "1", "--time", "20"],
                         capture_output=True, text=True, env=slurm, timeout=60)
    assert res.returncode == 0, res.stdout + res.stderr
    job_id = res.stdout.split("submitted job ")[1].split()[0]
    _wait_slurm(slurm, job_id)
    st = _status(out)
    assert st["counts"]["complete"] == 4 and st["finished"], st
    rec = records.read_record(out, 2)
    assert rec["slurm_array_job_id"] == job_id and rec["slurm_array_task_id"] == "2"
    assert set(rec["stage_seconds"]) >= {"physics", "render", "crop", "write"}
    assert (out / "logs" / f"slurm-{job_id}_3.out").exists()
    _assert_finished_dataset(out, 4)
    fin = _cli("finalize", out, check=None)  # with the QA report this time
    assert (out / "qa" / "report.html").exists(), fin.stdout + fin.stderr
    from scenegen import dataset

    ds = dataset.open(out)
    assert len(ds) == json.loads((out / "manifest.json").read_text())["samples"]
    # nothing left to do: a retry submits nothing
    again = subprocess.run([*SCENEGEN, "submit", str(out), "--backend", "slurm", "--retry-failed"],
                           capture_output=True, text=True, env=slurm, timeout=60)
    assert again.returncode == 0 and "nothing to submit" in again.stdout


# --- faults --------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.blender
def test_sigkill_mid_shard_is_partial_and_a_retry_completes_it(tmp_path):
    out = _plan(tmp_path, scenes=2, spp=64)  # a frame renders for seconds: killed mid-render
    log0 = paths.log_path(out, 0)
    p = subprocess.Popen([*SCENEGEN, "run-shard", str(out), "--index", "0"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    t0 = time.monotonic()
    while not (log0.exists() and "rendering" in log0.read_text()):
        assert p.poll() is None and time.monotonic() - t0 < 120, p.communicate()
        time.sleep(0.05)
    p.send_signal(signal.SIGKILL)
    p.wait()
    st = _status(out)
    assert st["shards_by_state"]["partial"] == [0] and st["shards_by_state"]["missing"] == [1]
    (f,) = st["failed"]
    assert "stopped" in f["error"] and f["log"].endswith("shard-00000.log")
    assert not paths.shard_path(out, paths.CROPS, 0).exists()  # nothing half-written is visible
    assert _cli("finalize", out).returncode == 1
    res = _cli("submit", out, "--backend", "local", "--retry-failed", check=0)
    assert "2 shards built" in res.stdout
    assert records.read_record(out, 0)["attempt"] == 2
    _assert_finished_dataset(out, 2)


@pytest.mark.slow
@pytest.mark.blender
def test_a_raising_task_is_recorded_failed_and_the_others_finish(tmp_path):
    out = _plan(tmp_path, scenes=3)
    blocker = paths.shard_path(out, paths.CROPS, 1)
    blocker.mkdir(parents=True)  # a real filesystem error when shard 1 is written
    res = _cli("submit", out, "--backend", "local", "--max-parallel", 2)
    assert res.returncode == 1 and "2 shards built, 1 failed" in res.stdout, res.stdout + res.stderr
    st = _status(out)
    assert st["shards_by_state"]["complete"] == [0, 2] and st["shards_by_state"]["failed"] == [1]
    (f,) = st["failed"]
    assert "IsADirectoryError" in f["error"] and f["log"].endswith("shard-00001.log")
    assert "Traceback" in records.read_record(out, 1)["traceback"]
    assert "IsADirectoryError" in Path(f["log"]).read_text()
    text = _cli("status", out).stdout
    assert "shard 1 failed: IsADirectoryError" in text and "shard-00001.log" in text
    fin = _cli("finalize", out)
    assert fin.returncode == 1 and "shard 1 (scenes 1..1): failed: IsADirectoryError" in fin.stderr
    blocker.rmdir()
    res = _cli("submit", out, "--backend", "local", "--retry-failed", check=0)
    assert "1 shards built" in res.stdout
    _assert_finished_dataset(out, 3)


@pytest.mark.slow
@pytest.mark.blender
def test_two_workers_on_one_shard_give_one_complete_shard(tmp_path):
    out = _plan(tmp_path, scenes=1, spp=64)  # rendering outlasts the second one's start
    procs = [subprocess.Popen([*SCENEGEN, "run-shard", str(out), "--index", "0"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    said = sorted(o for o, _ in outs)
    assert sum("built in" in s for s in said) == 1, said
    other = [s for s in said if "built in" not in s][0]
    assert "being built by another process" in other or "already complete" in other
    assert records.read_record(out, 0)["attempt"] == 1
    _assert_finished_dataset(out, 1)


def _catalog_files(root: Path) -> dict[str, str]:
    """Every file a catalog's ingest writes (meshes, collision shapes, cache records, depth
    views, the records and registries), with its sha256."""
    import hashlib

    keep = ("models", "collision", "cache", "depth_views")
    return {str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(root.rglob("*")) if p.is_file()
            and (p.relative_to(root).parts[0] in keep
                 or p.name in ("models.parquet", "obj_ids.json", "models_info.json"))}


@pytest.mark.slow
def test_a_cluster_ingest_on_a_slurm_array_is_the_local_ingest_byte_for_byte(tmp_path, slurm):
    """`models ingest --backend slurm`: 3 files in 2 chunk tasks (reading, symmetry,
    collision shapes, depth views), the merge, then `plan`: the catalog and depth views equal
    a local plan's, file for file; a chunk that lost a file's work is run again for it alone."""
    models = tmp_path / "models"
    models.mkdir()
    for n in ("hex_nut.ply", "plain_washer.ply", "l_bracket.ply"):
        shutil.copy(catalog.DEMO_DIR / n, models)
    sets = [a for s in TINY for a in ("--set", s)]
    plan_args = ["--models", models, "--scenes", 1, "--preset", "preview", *sets]
    local, cluster = tmp_path / "local", tmp_path / "cluster"
    _cli("plan", "--out", local, *plan_args, check=0)
    res = subprocess.run([*SCENEGEN, "models", "ingest", str(models), "--out", str(cluster),
                          *map(str, sets), "--backend", "slurm", "--chunk-size", "2",
                          "--cpus-per-task", "1", "--time", "20"],
                         capture_output=True, text=True, env=slurm, timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "3 to read in 2 chunk(s)" in res.stdout, res.stdout
    job_id = res.stdout.split("submitted job ")[1].split()[0]
    st = _cli("status", cluster)
    assert st.returncode in (0, 1) and "chunks complete" in st.stdout, st.stdout + st.stderr
    _wait_slurm(slurm, job_id)
    st = _cli("status", cluster, check=0)
    assert "2/2 chunks complete" in st.stdout and "3/3 files read" in st.stdout, st.stdout
    for i in (0, 1):
        rec = json.loads((cluster / "ingest" / f"chunk-{i:05d}.json").read_text())
        assert rec["status"] == "complete" and rec["slurm_array_job_id"] == job_id, rec
    assert (cluster / "logs" / f"slurm-ingest-{job_id}_1.out").exists()
    # a chunk whose work on a file was lost: submitted again, that file alone is read
    lost = sorted((cluster / "cache").glob("*.json"))[0]
    lost.unlink()
    res = subprocess.run([*SCENEGEN, "models", "ingest", str(models), "--out", str(cluster),
                          *map(str, sets), "--backend", "slurm", "--cpus-per-task", "1",
                          "--time", "20"], capture_output=True, text=True, env=slurm, timeout=120)
    assert res.returncode == 0 and "2 in the cache already, 1 to read in 1 chunk(s)" in res.stdout, \
        res.stdout + res.stderr
    _wait_slurm(slurm, res.stdout.split("submitted job ")[1].split()[0])
    rec = json.loads((cluster / "ingest" / "chunk-00000.json").read_text())
    assert rec["read"] == 1 and rec["files"] == 1, rec
    # the merge, then the plan: every file a cache hit, every depth views file current
    _cli("models", "ingest", models, "--out", cluster, *sets, check=0)
    plan = _cli("plan", "--out", cluster, *plan_args, check=0)
    assert "depth views" not in plan.stderr
    a, b = _catalog_files(local), _catalog_files(cluster)
    assert len(a) >= 3 * 4 + 3 and a == b
