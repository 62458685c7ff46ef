"""Crashes, hangs and memory blow-ups in worker processes cost one job, never the run."""

import os
import signal
import time

import pytest
from helpers import descendants

from scenegen.workers import Failure, run_isolated


def _job(kind):
    if kind == "segfault":
        os.kill(os.getpid(), signal.SIGSEGV)
    if kind == "hang":
        time.sleep(60)
    if kind == "memory":
        return len(bytearray(4 * 1024 ** 3))  # 4 GiB, over the limit
    if kind == "raise":
        raise ValueError("bad input")
    return kind * 2


def test_a_crash_a_hang_and_a_memory_blowup_each_cost_only_their_job():
    jobs = ["ok", "segfault", "ok2", "hang", "memory", "raise", "ok3"]
    t0 = time.monotonic()
    got = dict(run_isolated(_job, jobs, workers=2, timeout_s=3, memory_mb=1024))
    assert time.monotonic() - t0 < 60
    assert got[0] == "okok" and got[2] == "ok2ok2" and got[6] == "ok3ok3"
    assert isinstance(got[1], Failure) and "signal 11" in got[1].reason and got[1].crashed
    assert isinstance(got[3], Failure) and "timed out after 3 s" in got[3].reason
    assert isinstance(got[4], Failure) and "memory" in got[4].reason
    assert isinstance(got[5], Failure) and "ValueError: bad input" in got[5].reason
    assert not got[5].crashed


def test_a_crashed_job_is_retried_and_described():
    got = dict(run_isolated(_job, ["segfault"], retries=1, describe=lambda i: "last: x"))
    assert got[0].attempts == 2 and "last: x" in got[0].reason


@pytest.mark.parametrize("workers", [1, 3])
def test_results_cover_every_job_once(workers):
    out = list(run_isolated(_job, ["a", "b", "c", "d"], workers=workers))
    assert sorted(i for i, _ in out) == [0, 1, 2, 3]
    assert dict(out)[3] == "dd"


@pytest.mark.slow
def test_corrupt_copies_of_real_cad_files_cost_only_themselves(tmp_path, gmsh_box):
    """Byte-overwritten and truncated copies of real STEP, IGES, STL, OBJ and GLB files:
    ingest finishes, every good file is ok, every truncated one is rejected with a one-line
    reason, and nothing brings the test process down."""
    import numpy as np
    import trimesh

    from scenegen import catalog
    from scenegen.config import CatalogConfig

    src = tmp_path / "models"
    src.mkdir()
    gmsh_box(src / "good.step", n=2)
    gmsh_box(src / "good.igs", n=2)
    nut = trimesh.load(catalog.DEMO_DIR / "hex_nut.ply")
    nut.export(src / "good.stl")
    nut.export(src / "good.obj")
    nut.export(src / "good.glb")
    rng = np.random.default_rng(0)
    for good in sorted(src.iterdir()):
        data = bytearray(good.read_bytes())
        (src / f"truncated_{good.name}").write_bytes(bytes(data[: len(data) // 3]))
        for _ in range(3):  # a few hundred bytes overwritten at random places
            at = int(rng.integers(len(data) // 10, len(data) - 300))
            data[at:at + 100] = rng.integers(0, 256, 100, dtype=np.uint8).tobytes()
        (src / f"flipped_{good.name}").write_bytes(bytes(data))
    res = catalog.ingest(src, tmp_path / "cat", CatalogConfig(), progress=False, workers=2)
    recs = {r.source_path: r for r in res.records}
    assert len(recs) == 15
    for name, r in recs.items():
        if name.startswith("good"):
            assert r.status == "ok", (name, r.reason)
        if name.startswith("truncated"):
            assert r.status == "rejected" and r.reason and "\\n" not in r.reason, (name, r.reason)
        if r.status == "rejected":
            assert r.reason and "\\n" not in r.reason
    print({n: (r.status, r.reason[:80]) for n, r in recs.items() if not n.startswith("good")})


def _has_open(pid: int, name: str) -> bool:
    """Whether process pid holds a file called `name` open (a shard worker keeps its log)."""
    try:
        return any(os.readlink(f"/proc/{pid}/fd/{fd}").endswith(name)
                   for fd in os.listdir(f"/proc/{pid}/fd"))
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.blender
def test_worker_killed_mid_shard_fails_that_shard_and_a_rerun_completes_it(tmp_path):
    import json
    import shutil
    import subprocess
    import sys

    from scenegen import catalog

    models = tmp_path / "models"
    models.mkdir()
    for n in ("hex_nut.ply", "plain_washer.ply"):
        shutil.copy(catalog.DEMO_DIR / n, models)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "scenegen", "build", "--models", str(models), "--scenes", "2",
            "--shard-size", "1", "--workers", "1", "--preset", "preview", "--out", str(out)]
    for s in ("render.width=96", "render.height=72", "render.spp=256", "cameras.n_oblique=2",
              "cameras.n_overhead=0", "scene.objects_min=1", "scene.objects_max=2",
              "labels.depth_view_size=16", "crops.size=32", "crops.min_px_visib=5"):
        argv += ["--set", s]
    build = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log0 = out / "logs" / "shard-00000.log"
    kills, t0 = 0, time.monotonic()
    while kills < 2 and time.monotonic() - t0 < 240 and build.poll() is None:
        attempts = log0.read_text().count("rendering") if log0.exists() else 0
        if attempts > kills:  # shard 0 is rendering (first try, then its retry): kill it
            for pid in descendants(build.pid):
                if _has_open(pid, "shard-00000.log"):
                    os.kill(pid, signal.SIGKILL)
                    kills += 1
                    break
        time.sleep(0.1)
    stdout, stderr = build.communicate(timeout=300)
    assert kills == 2, (stdout, stderr)
    assert build.returncode == 1, (stdout, stderr)
    man = json.loads((out / "manifest.json").read_text())
    s0, s1 = man["shards"]
    assert s0["status"] == "failed" and "signal 9" in s0["reason"], s0
    assert "last logged" in s0["reason"] and "tried 2x" in s0["reason"]
    assert s1["status"] == "complete"
    assert "shard 0" in stdout
    assert not list((out / "crops").glob("shard-00000*"))  # nothing half-written is visible
    rerun = subprocess.run(argv, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stdout + rerun.stderr
    man = json.loads((out / "manifest.json").read_text())
    assert [s["status"] for s in man["shards"]] == ["complete", "complete"]
    import pyarrow.parquet as pq

    ids = [i for s in man["shards"] for i in pq.read_table(
        out / "crops" / f"shard-{s['index']:05d}.parquet", columns=["sample_id"]).column(0).to_pylist()]
    assert len(ids) == len(set(ids)) == sum(s["rows"] for s in man["shards"])


def test_the_command_ends_with_its_exit_code_not_in_native_teardown(tmp_path):
    """`scenegen` skips the interpreter's finalisation of native modules (pyarrow's thread
    pools torn down there abort a loaded machine's process now and then: exit -6 after a
    refusal's exit 2): Python's exit handlers and the streams still run and flush, objects
    alive at the end are never finalised."""
    import subprocess
    import sys

    script = f"""
import atexit, sys
import pyarrow as pa, pyarrow.parquet as pq
pq.write_table(pa.table({{"x": list(range(1000))}}), {str(tmp_path / "t.parquet")!r})
table = pq.read_table({str(tmp_path / "t.parquet")!r})  # arrow's pools started
atexit.register(lambda: print("exit handler ran", flush=True))
class Alive:
    def __del__(self):
        print("finalised", flush=True)
alive = Alive()
sys.stdout.write("buffered, unflushed")
sys.argv = ["scenegen", "status", {str(tmp_path / "none")!r}]
from scenegen.__main__ import main
main()
print("not reached")
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 2, done
    assert "no plan.json" in done.stderr and done.stderr.count("\n") == 1, done.stderr
    assert done.stdout == "buffered, unflushedexit handler ran\n", done.stdout
