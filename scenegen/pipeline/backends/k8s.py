"""Kubernetes: an Indexed Job manifest (one completion per shard), for `kubectl apply -f`.

GPUs: the container asks for N of the device's resource (`nvidia.com/gpu`, `amd.com/gpu`,
`gpu.intel.com/i915`) and tolerates its taint. Every pod has a deadline
(`activeDeadlineSeconds`): --time if given, else the shard time limit run-shard enforces
itself (`dataset.shard_timeout_s`) plus a grace for the pod to start, so a hung render ends."""

from __future__ import annotations

import json
import shlex
import time
from pathlib import Path

from ...errors import EXIT_OK, UsageError
from ...store import paths
from .. import records
from .. import submit as common
from ..plan import read_plan
from ..records import PLAN_CONFIG_ENV
from .base import Backend, Job

GRACE_S = 300  # past the shard limit, for the pod to start and run-shard to record a timeout
GPU_RESOURCES = {"CUDA": "nvidia.com/gpu", "OPTIX": "nvidia.com/gpu", "HIP": "amd.com/gpu",
                 "ONEAPI": "gpu.intel.com/i915"}  # the device plugins' resource names


class Kubernetes(Backend):
    name = "k8s"
    about = "a Kubernetes Indexed Job manifest"
    index_env = ("JOB_COMPLETION_INDEX",)

    def add_arguments(self, parser) -> None:
        parser.add_argument("--image", help="k8s: container image with scenegen installed")
        parser.add_argument("--pvc", help="k8s: PersistentVolumeClaim holding OUT (mounted at "
                                          "OUT's path)")
        parser.add_argument("--memory", default="8Gi", help="k8s: memory per pod (default 8Gi)")

    def submit(self, job: Job, dry_run: bool) -> int:
        a = job.args
        if not a.image:
            raise UsageError("--backend k8s needs --image (a container image with scenegen "
                             "installed at the same version as this one)")
        deadline = None
        if job.time_limit is not None:
            seconds = common.time_limit_s(job.time_limit)
            deadline = None if seconds == float("inf") else int(seconds)
        manifest = indexed_job(job.out, job.indices, image=a.image, pvc=a.pvc,
                               max_parallel=job.max_parallel, cpus_per_task=job.cpus_per_task,
                               memory=a.memory, scenegen=job.scenegen or "scenegen",
                               gpus_per_task=job.gpus_per_task, deadline_s=deadline)
        if dry_run:
            print(to_yaml(manifest), end="")
            return EXIT_OK
        path = write(job.out, manifest)
        print(f"k8s: Indexed Job for {len(job.indices)} shards: {path}\n"
              f"next: kubectl apply -f {path}; then scenegen status {job.out}")
        return EXIT_OK


def indexed_job(out: Path, indices: list[int], *, image: str, pvc: str | None = None,
                max_parallel: int | None = None, cpus_per_task: int = 2, memory: str = "8Gi",
                name: str | None = None, scenegen: str = "scenegen",
                backoff_limit_per_index: int = 1, gpus_per_task: int = 0,
                deadline_s: int | None = None) -> dict:
    """An Indexed Job: one completion per shard, OUT mounted at the same path in every pod.

    With a chosen list of shards (a retry), SCENEGEN_SHARD_LIST maps completion index k to
    the k-th shard of the list. `deadline_s`: each pod's activeDeadlineSeconds (None: the
    plan's shard time limit plus GRACE_S)."""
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
    from ..plan import plan_config, shard_timeout

    if deadline_s is None:  # run-shard fails a shard at its limit and records why
        deadline_s = int(shard_timeout(plan_config(plan))) + GRACE_S
    pod = {"restartPolicy": "Never", "containers": [container],
           "activeDeadlineSeconds": int(deadline_s)}
    if gpus_per_task:
        resource = gpu_resource(common.plan_device(plan))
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


def gpu_resource(device: str) -> str:
    if device not in GPU_RESOURCES:
        raise UsageError(f"--gpus-per-task with render.device={device}: Kubernetes has no GPU "
                         f"resource for it (CUDA, OPTIX, HIP and ONEAPI do)")
    return GPU_RESOURCES[device]


def write(out: Path, manifest: dict) -> Path:
    jobs = out / paths.JOBS
    jobs.mkdir(parents=True, exist_ok=True)
    path = jobs / f"{manifest['metadata']['name']}.yaml"
    path.write_text("# scenegen: kubectl apply -f " + str(path) + "\n" + to_yaml(manifest))
    common.log_submission(out, {"backend": "k8s", "manifest": str(path),
                                "written": records.now()})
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
