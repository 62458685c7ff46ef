"""GPU nodes: one worker per GPU, each with exactly one device; the scheduler's GPU requests.

No GPU exists here, so the device assignment is checked against a fake of Cycles' device
preferences that behaves as the cycles add-on's does on a node with three NVIDIA GPUs (its
device list grows with every backend asked for, the CPU is listed too), and the workers'
lanes with real spawned processes. What runs on a GPU is not claimed here.
"""

import os
import subprocess
import sys
from types import SimpleNamespace

import pytest

from scenegen.errors import ConfigError, UsageError
from scenegen.pipeline import cost
from scenegen.render import devices
from scenegen.render.cycles_setup import available_devices
from scenegen.render.cycles_setup import setup_device as _setup_device
from scenegen.workers import Failure, run_isolated

GPUS = ["NVIDIA H100 80GB HBM3", "NVIDIA H100 80GB HBM3", "NVIDIA L40S"]


class FakeCyclesPrefs:
    """The cycles add-on's preferences as Blender 5.0 has them on a node with GPUS: setting a
    backend this Blender was not built with raises TypeError, get_devices() adds the entries
    of the current backend (and the CPU) to `devices`, which keeps what earlier calls added."""

    BUILT = ("CUDA", "OPTIX")

    def __init__(self):
        self._type = "NONE"
        self.devices = []

    @property
    def compute_device_type(self):
        return self._type

    @compute_device_type.setter
    def compute_device_type(self, kind):
        if kind not in self.BUILT:
            raise TypeError(f"bpy_struct: item.attr = val: enum \"{kind}\" not found")
        self._type = kind

    def get_devices(self):
        have = {(d.type, d.id) for d in self.devices}
        entries = [("CPU", "CPU", "CPU")] + [(self._type, f"{self._type}_{i}", n)
                                              for i, n in enumerate(GPUS)]
        for kind, dev_id, name in entries:
            if (kind, dev_id) not in have:
                self.devices.append(SimpleNamespace(type=kind, id=dev_id, name=name, use=True))


def fake_bpy():
    prefs = FakeCyclesPrefs()
    return SimpleNamespace(context=SimpleNamespace(preferences=SimpleNamespace(
        addons={"cycles": SimpleNamespace(preferences=prefs)}))), prefs


def _used(prefs):
    return [(d.type, d.id) for d in prefs.devices if d.use]


def test_cycles_device_list_is_read_per_backend():
    bpy, _ = fake_bpy()
    assert available_devices(bpy) == {"CPU": ["CPU"], "CUDA": GPUS, "OPTIX": GPUS}


def test_a_worker_enables_exactly_its_gpu_and_not_the_cpu():
    bpy, prefs = fake_bpy()
    assert _setup_device(bpy, "OPTIX", (1,)) == "GPU"
    assert prefs.compute_device_type == "OPTIX"
    assert _used(prefs) == [("OPTIX", "OPTIX_1")]  # not the CUDA entries, not the CPU
    bpy, prefs = fake_bpy()
    _setup_device(bpy, "CUDA", None)  # none given: every one of the backend (a SLURM task's)
    assert _used(prefs) == [("CUDA", f"CUDA_{i}") for i in range(3)]
    assert _setup_device(bpy, "CPU", (0,)) == "CPU"


def test_an_absent_backend_or_index_is_refused_with_what_is_there():
    bpy, _ = fake_bpy()
    with pytest.raises(ConfigError, match=r"render.device=HIP: Cycles finds no HIP device .*"
                                          r"it has: CPU, CUDA, OPTIX"):
        _setup_device(bpy, "HIP", None)
    with pytest.raises(ConfigError, match=r"GPU 3 of render.device=OPTIX: Cycles lists 3 OPTIX "
                                          r"device\(s\) here \(0: NVIDIA H100 80GB HBM3, 1: "
                                          r"NVIDIA H100 80GB HBM3, 2: NVIDIA L40S\)"):
        _setup_device(bpy, "OPTIX", (0, 3))


def test_one_worker_per_gpu_by_default_and_workers_dealt_over_the_chosen_ones():
    assert devices.worker_devices("OPTIX", GPUS, None, None) == [(0,), (1,), (2,)]
    assert devices.worker_devices("OPTIX", GPUS, (0, 2), None) == [(0,), (2,)]
    assert devices.worker_devices("OPTIX", GPUS, (0, 2), 5) == [(0,), (2,), (0,), (2,), (0,)]
    assert devices.worker_devices("OPTIX", GPUS, None, 1) == [(0,)]
    assert devices.worker_devices("CPU", [], None, 4) == []
    with pytest.raises(UsageError, match="render.device is CPU"):
        devices.worker_devices("CPU", [], (0,), None)
    with pytest.raises(ConfigError, match="GPU 5 of render.device=CUDA"):
        devices.worker_devices("CUDA", GPUS, (0, 5), None)
    assert devices.parse_gpus("0,2, 3") == (0, 2, 3)
    for bad in ("a", "1,1", "-1", ","):
        with pytest.raises(UsageError, match="--gpus"):
            devices.parse_gpus(bad)
    assert devices.gpus_from_env({"SCENEGEN_GPUS": "2"}) == (2,)
    assert devices.gpus_from_env({}) is None


def _lane_job(k):
    """What a worker sees: its lane's SCENEGEN_GPUS, its pid; job 1 crashes its worker once."""
    import signal
    import time

    marker = os.environ["LANE_TEST_DIR"] + "/crashed"
    if k == 1 and not os.path.exists(marker):
        open(marker, "w").close()
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(0.3)  # long enough that both workers hold a job at once
    return os.environ.get(devices.GPUS_ENV), os.getpid()


def test_each_worker_keeps_its_lane_and_a_replacement_takes_the_lane_it_replaces(tmp_path,
                                                                                monkeypatch):
    monkeypatch.setenv("LANE_TEST_DIR", str(tmp_path))
    lanes = [{devices.GPUS_ENV: "0"}, {devices.GPUS_ENV: "2"}]
    got = dict(run_isolated(_lane_job, list(range(8)), workers=99, worker_env=lanes, retries=1))
    assert not any(isinstance(v, Failure) for v in got.values()), got
    by_pid: dict[int, set] = {}
    for gpu, pid in got.values():
        by_pid.setdefault(pid, set()).add(gpu)
    assert all(len(g) == 1 for g in by_pid.values())  # a worker never changes GPU
    # the worker that crashed returned nothing; its replacement holds its lane: two workers
    # answered, one on each GPU
    assert len(by_pid) == 2 and sorted(g for (g,) in by_pid.values()) == ["0", "2"]
    # max_tasks=1 replaces every worker after each job: the lanes still hold one GPU each
    got = dict(run_isolated(_lane_job, [0, 2, 3, 4], worker_env=lanes, max_tasks=1))
    assert sorted(gpu for gpu, _ in got.values()) == ["0", "0", "2", "2"]


def test_build_refuses_gpus_on_the_cpu_and_an_absent_gpu_before_any_work(tmp_path):
    res = subprocess.run([sys.executable, "-m", "scenegen", "build", "--scenes", "1", "--out",
                          str(tmp_path / "o"), "--gpus", "0"], capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and "render.device is CPU" in res.stderr, res.stderr
    from scenegen.render.blender import available_devices as here

    found = here()
    missing = next((d for d in ("CUDA", "OPTIX", "HIP") if d not in found), None)
    if missing is None:
        pytest.skip(f"every GPU backend is present here: {found}")
    res = subprocess.run([sys.executable, "-m", "scenegen", "build", "--scenes", "1", "--out",
                          str(tmp_path / "o"), "--gpus", "0,1", "--set",
                          f"render.device={missing}"], capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and f"Cycles finds no {missing} device" in res.stderr
    assert not (tmp_path / "o").exists()


def test_no_cost_estimate_from_a_cpu_rate_for_a_gpu_build():
    from scenegen.config import Config

    cfg = Config()
    cfg.render.device = "OPTIX"
    table = cost.measured_table()
    assert "default" in table["presets"]  # a CPU rate exists, and is not used
    assert cost.estimate(cfg, 5000, table) is None
    why = cost.no_estimate(cfg, table)
    assert "no rate was measured on a GPU (render.device=OPTIX)" in why
    assert "benchmarks/render/build_cost.py --presets default:4 --set render.device=OPTIX" in why
    # a rate measured on a GPU (its own entry, in GPU-seconds) is used, in GPU-hours
    gpu = {**table["presets"]["default"], "render": {**table["presets"]["default"]["render"],
                                                      "device": "OPTIX"}}
    est = cost.estimate(cfg, 5000, {"presets": {"default@OPTIX": gpu}})
    assert est.unit == "GPU" and not est.differences
    assert any("GPU-hours" in line for line in est.lines(8))
    assert any("on 8 such GPUs" in line for line in est.lines(8))
    assert cost.no_estimate(Config(), table) is None
