"""`scenegen submit`: hand a planned build's shards to a batch scheduler people already run.

    slurm  an sbatch array script from render_jobs/slurm_array.sbatch, one task per shard,
           submitted with `sbatch --parsable` (prints the job id)
    k8s    a Kubernetes Indexed Job manifest (completions = shards), for `kubectl apply -f`
    local  the shards in a local process pool (what `scenegen build` does)

Every backend runs the same `scenegen run-shard OUT` in each task; the scheduler only maps its
task index to a shard. `--retry-failed` sends only the shards not complete (missing, partial,
failed) and never one that is running now. Assumptions, documented in the README: OUT is on
storage every node sees at the same path (a shared filesystem with flock), one shard per task,
and Cycles uses the task's CPUs (SCENEGEN_THREADS, set from SLURM_CPUS_PER_TASK).

GPUs (`--gpus-per-task N`, for a plan with a GPU render.device): the SLURM script asks for N
GPUs per task (`--ntasks=1 --gpus-per-task=N`) and the Kubernetes container for N of the
device's resource (`nvidia.com/gpu`, `amd.com/gpu`, `gpu.intel.com/i915`) with the matching
taint tolerated; the scheduler hands each task its own GPUs (CUDA_VISIBLE_DEVICES,
ROCR_VISIBLE_DEVICES) and the task's Cycles renders on every GPU it sees.
"""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

from .. import resources
from ..errors import BuildError, UsageError
from ..store import paths
from . import records
from .plan import read_plan
from .records import PLAN_CONFIG_ENV


def scenegen_command() -> str:
    """The executable that runs this process, absolute, so tasks run the same install."""
    argv0 = Path(sys.argv[0])
    if argv0.name == "scenegen":
        exe = argv0 if argv0.exists() else shutil.which("scenegen")
        if exe is not None:
            return shlex.quote(str(Path(exe).resolve()))
    return f"{shlex.quote(sys.executable)} -m scenegen"


def select_shards(out: Path, plan: dict, retry_failed: bool) -> list[int]:
    """Every shard, or with retry_failed the ones missing, partial, failed or corrupt."""
    if not retry_failed:
        return [s["index"] for s in plan["shards"]]
    return records.shards_to_do(out, plan)


def array_spec(indices: list[int], max_parallel: int | None = None) -> str:
    """SLURM's --array value: ranges "0-3,7,9-11", throttled with "%M"."""
    parts, run = [], []
    for i in sorted(indices):
        if run and i == run[-1] + 1:
            run.append(i)
            continue
        if run:
            parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
        run = [i]
    if run:
        parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
    return ",".join(parts) + (f"%{max_parallel}" if max_parallel else "")


def slurm_seconds(limit: str) -> float | None:
    """SLURM's --time ("MM", "MM:SS", "HH:MM:SS", "D-HH", "D-HH:MM", "D-HH:MM:SS") in
    seconds; inf for UNLIMITED / INFINITE; None for what it is not (a typo). The one parser
    of it: `submit` checks --time with it, the cost model compares an estimate with it."""
    text = limit.strip()
    if text.upper() in ("UNLIMITED", "INFINITE"):
        return math.inf
    m = re.fullmatch(r"(?:(\d+)-)?(\d+(?::\d+){0,2})", text)
    if m is None:
        return None
    days = m.group(1)
    parts = [int(x) for x in m.group(2).split(":")]
    d = int(days) if days else 0
    if days:  # D-HH[:MM[:SS]]
        parts = (parts + [0, 0])[:3]
        return float(d * 86400 + parts[0] * 3600 + parts[1] * 60 + parts[2])
    if len(parts) == 1:
        return parts[0] * 60.0
    if len(parts) == 2:
        return parts[0] * 60.0 + parts[1]
    if len(parts) == 3:
        return parts[0] * 3600.0 + parts[1] * 60 + parts[2]
    return None


def slurm_script(out: Path, indices: list[int], *, partition: str | None = None,
                 max_parallel: int | None = None, time_limit: str = "04:00:00",
                 cpus_per_task: int = 2, scenegen: str | None = None,
                 job_name: str = "scenegen", extra: list[str] | None = None,
                 template: Path | None = None, gpus_per_task: int = 0) -> str:
    if not indices:
        raise UsageError("no shard to submit")
    if slurm_seconds(time_limit) is None:
        raise UsageError(f"--time {time_limit}: use SLURM's forms, e.g. 04:00:00, 1-00:00:00, "
                         f"90 (minutes) or UNLIMITED")
    if template is not None and not Path(template).is_file():
        raise UsageError(f"--template {template}: no such file (the default is "
                         f"render_jobs/slurm_array.sbatch; copy it to change it)")
    text = (Path(template).read_text() if template
            else resources.path(resources.RENDER_JOBS, "slurm_array.sbatch").read_text())
    lines = [f"#SBATCH --partition={partition}"] if partition else []
    if gpus_per_task:  # one task per array element, with its own GPUs (CUDA_VISIBLE_DEVICES)
        lines += ["#SBATCH --ntasks=1", f"#SBATCH --gpus-per-task={int(gpus_per_task)}"]
    lines += [f"#SBATCH {e}" for e in extra or []]
    fields = {"JOB_NAME": job_name, "ARRAY": array_spec(indices, max_parallel),
              "CPUS": str(int(cpus_per_task)), "TIME": time_limit,
              "LOGS": shlex.quote(str((out / paths.LOGS).resolve())),
              "EXTRA_SBATCH": "\n".join(lines), "SCENEGEN": scenegen or scenegen_command(),
              "OUT": shlex.quote(str(out.resolve())),
              "CONFIG_HASH": read_plan(out)["config_hash"]}
    for k, v in fields.items():
        text = text.replace(f"@{k}@", v)
    left = re.findall(r"@[A-Z_]+@", text)
    if left:
        raise UsageError(f"template {template}: unknown fields {sorted(set(left))}")
    return text


def submit_slurm(out: Path, script: str, sbatch: str = "sbatch") -> tuple[str, Path]:
    """Write the script to OUT/jobs/ and submit it; returns (job id, script path)."""
    exe = shutil.which(sbatch)
    if exe is None:
        raise UsageError(f"{sbatch}: not found on PATH; run submit on a SLURM login node, or "
                         f"give --backend k8s or local")
    jobs = out / paths.JOBS
    jobs.mkdir(parents=True, exist_ok=True)
    (out / paths.LOGS).mkdir(parents=True, exist_ok=True)
    path = jobs / f"slurm-{time.strftime('%Y%m%d-%H%M%S')}.sbatch"
    path.write_text(script)
    path.chmod(0o755)
    res = subprocess.run([exe, "--parsable", str(path)], capture_output=True, text=True)
    if res.returncode != 0:
        raise BuildError(f"sbatch {path} failed ({res.returncode}): "
                         f"{(res.stderr or res.stdout).strip()[:500]}")
    job_id = res.stdout.strip().split(";")[0]
    _log_submission(out, {"backend": "slurm", "job_id": job_id, "script": str(path),
                          "submitted": records.now()})
    return job_id, path


def k8s_job(out: Path, indices: list[int], *, image: str, pvc: str | None = None,
            max_parallel: int | None = None, cpus_per_task: int = 2, memory: str = "8Gi",
            name: str | None = None, scenegen: str = "scenegen",
            backoff_limit_per_index: int = 1, gpus_per_task: int = 0) -> dict:
    """An Indexed Job: one completion per shard, OUT mounted at the same path in every pod.

    With a chosen list of shards (a retry), SCENEGEN_SHARD_LIST maps completion index k to
    the k-th shard of the list."""
    if not indices:
        raise UsageError("no shard to submit")
    plan = read_plan(out)
    outp = str(out.resolve())
    name = name or f"scenegen-{plan['config_hash'][:8]}-{time.strftime('%Y%m%d%H%M%S')}"
    every = sorted(indices) == list(range(len(plan["shards"])))
    env = [{"name": "SCENEGEN_THREADS", "value": str(cpus_per_task)},
           {"name": "OMP_NUM_THREADS", "value": str(cpus_per_task)},
           {"name": PLAN_CONFIG_ENV, "value": plan["config_hash"]}]
    if not every:
        env.append({"name": "SCENEGEN_SHARD_LIST", "value": ",".join(map(str, sorted(indices)))})
    container = {
        "name": "shard", "image": image,
        "command": [*shlex.split(scenegen), "run-shard", outp],
        "env": env,
        "resources": {"requests": {"cpu": str(cpus_per_task), "memory": memory},
                      "limits": {"cpu": str(cpus_per_task), "memory": memory}},
    }
    from .plan import plan_config, shard_timeout

    # a pod whose run-shard hangs past its own limit is ended by Kubernetes a little later
    # (run-shard fails a shard at dataset.shard_timeout_s and records why)
    pod = {"restartPolicy": "Never", "containers": [container],
           "activeDeadlineSeconds": int(shard_timeout(plan_config(plan))) + K8S_GRACE_S}
    if gpus_per_task:
        resource = gpu_resource(plan_device(plan))
        container["resources"]["limits"][resource] = str(int(gpus_per_task))
        pod["tolerations"] = [{"key": resource, "operator": "Exists", "effect": "NoSchedule"}]
    if pvc:
        container["volumeMounts"] = [{"name": "dataset", "mountPath": outp}]
        pod["volumes"] = [{"name": "dataset", "persistentVolumeClaim": {"claimName": pvc}}]
    return {
        "apiVersion": "batch/v1", "kind": "Job",
        "metadata": {"name": name, "labels": {"app": "scenegen",
                                              "scenegen/config-hash": plan["config_hash"]}},
        "spec": {"completionMode": "Indexed", "completions": len(indices),
                 "parallelism": min(max_parallel or len(indices), len(indices)),
                 "backoffLimitPerIndex": backoff_limit_per_index,
                 "maxFailedIndexes": len(indices),
                 "template": {"metadata": {"labels": {"app": "scenegen"}}, "spec": pod}},
    }


K8S_GRACE_S = 300  # past the shard limit, for the pod to start and run-shard to record a timeout

K8S_GPU = {"CUDA": "nvidia.com/gpu", "OPTIX": "nvidia.com/gpu", "HIP": "amd.com/gpu",
           "ONEAPI": "gpu.intel.com/i915"}  # the device plugins' resource names


def gpu_resource(device: str) -> str:
    if device not in K8S_GPU:
        raise UsageError(f"--gpus-per-task with render.device={device}: Kubernetes has no GPU "
                         f"resource for it (CUDA, OPTIX, HIP and ONEAPI do)")
    return K8S_GPU[device]


def plan_device(plan: dict) -> str:
    """The render.device a plan's shards render on."""
    from .plan import plan_config

    return plan_config(plan).render.resolved().device


def check_gpus(plan: dict, gpus_per_task: int, backend: str) -> str | None:
    """Refuse --gpus-per-task that cannot work with the plan's device; a warning (or None)
    for a GPU plan submitted without GPUs."""
    device = plan_device(plan)
    if gpus_per_task < 0:
        raise UsageError(f"--gpus-per-task {gpus_per_task}: must be 0 (no GPU) or more")
    if gpus_per_task and backend == "local":
        raise UsageError("--gpus-per-task is for slurm and k8s; a local run gives each worker "
                         "one GPU (scenegen build --gpus 0,1,...)")
    if gpus_per_task and device == "CPU":
        raise UsageError(f"--gpus-per-task {gpus_per_task}: the plan renders on the CPU "
                         f"(render.device=CPU); plan it again with --set render.device=OPTIX "
                         f"(or CUDA, HIP, ONEAPI) to render on GPUs")
    if not gpus_per_task and device != "CPU" and backend != "local":
        return (f"the plan renders on render.device={device} but no --gpus-per-task was "
                f"given: the scheduler gives its tasks no GPU, and a task that finds none "
                f"fails (add --gpus-per-task 1)")
    return None


def write_k8s(out: Path, job: dict) -> Path:
    jobs = out / paths.JOBS
    jobs.mkdir(parents=True, exist_ok=True)
    path = jobs / f"{job['metadata']['name']}.yaml"
    path.write_text("# scenegen: kubectl apply -f " + str(path) + "\n" + to_yaml(job))
    _log_submission(out, {"backend": "k8s", "manifest": str(path), "written": records.now()})
    return path


def to_yaml(obj, indent: int = 0) -> str:
    """Block-style YAML of dicts, lists and scalars; strings JSON-quoted (valid YAML)."""
    pad = "  " * indent
    if isinstance(obj, dict):
        out = []
        for k, v in obj.items():
            if isinstance(v, (dict, list)) and v:
                out.append(f"{pad}{k}:\n{to_yaml(v, indent + 1)}")
            else:
                out.append(f"{pad}{k}: {_scalar(v)}")
        return "\n".join(out) + ("\n" if indent == 0 else "")
    if isinstance(obj, list):
        out = []
        for v in obj:
            if isinstance(v, dict) and v:
                body = to_yaml(v, indent + 1).split("\n")
                out.append(f"{pad}- {body[0].lstrip()}" + "".join(f"\n{line}" for line in body[1:]))
            elif isinstance(v, list) and v:
                out.append(f"{pad}-\n{to_yaml(v, indent + 1)}")
            else:
                out.append(f"{pad}- {_scalar(v)}")
        return "\n".join(out)
    return pad + _scalar(obj)


def _scalar(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if v is None:
        return "null"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, dict):
        return "{}"
    if isinstance(v, list):
        return "[]"
    return json.dumps(str(v))


def _log_submission(out: Path, entry: dict) -> None:
    from ..store.manifest import atomic_write_text

    p = out / paths.JOBS / "submissions.json"
    doc = json.loads(p.read_text()) if p.exists() else []
    doc.append(entry)
    atomic_write_text(p, json.dumps(doc, indent=1))
