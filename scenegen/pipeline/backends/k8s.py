"""Kubernetes: an Indexed Job manifest (one completion per task), for `kubectl apply -f`.

GPUs: the container asks for N of the device's resource (`nvidia.com/gpu`, `amd.com/gpu`,
`gpu.intel.com/i915`) and tolerates its taint. Every pod has a deadline
(`activeDeadlineSeconds`): --time if given, else the work's own bound (a build's: the shard
time limit run-shard enforces itself plus a grace for the pod to start, so a hung render
ends), else 4 hours."""

from __future__ import annotations

import json
import re
import shlex
import time
from pathlib import Path

from ...errors import EXIT_OK, UsageError
from ...store import paths
from . import common
from .base import DEFAULT_TIME_S, Backend, Tasks

GPU_RESOURCES = {"CUDA": "nvidia.com/gpu", "OPTIX": "nvidia.com/gpu", "HIP": "amd.com/gpu",
                 "ONEAPI": "gpu.intel.com/i915"}  # the device plugins' resource names
_QUANTITY = re.compile(r"(\d+(\.\d+)?|\.\d+)([eE]\d+|Ki|Mi|Gi|Ti|Pi|Ei|k|M|G|T|P|E)?")


class Kubernetes(Backend):
    name = "k8s"
    about = "a Kubernetes Indexed Job manifest"
    index_env = ("JOB_COMPLETION_INDEX",)
    job_env = {"JOB_COMPLETION_INDEX": "k8s_completion_index"}
    means = {"max-parallel": "parallelism", "gpus-per-task": "the device's GPU limit",
             "time": "each pod's deadline, default the shard time limit + 5 min"}

    def add_arguments(self, parser) -> None:
        parser.add_argument("--image", help="k8s: container image with scenegen installed")
        parser.add_argument("--pvc", help="k8s: PersistentVolumeClaim holding OUT (mounted at "
                                          "OUT's path)")
        parser.add_argument("--memory", default="8Gi", help="k8s: memory per pod (default 8Gi)")

    def check_arguments(self, args) -> None:
        """--memory: a Kubernetes quantity over 0 ("8Gi", "16G", "512Mi")."""
        memory = getattr(args, "memory", None)
        if memory is not None and (not _QUANTITY.fullmatch(str(memory).strip())
                                   or float(re.match(r"[\d.]+", memory.strip()).group()) <= 0):
            raise UsageError(f"--memory {memory}: a Kubernetes memory quantity over 0, e.g. 8Gi, "
                             f"16G or 512Mi")

    def job_ids(self, env=None) -> dict[str, str]:
        import os

        env = os.environ if env is None else env
        ids = super().job_ids(env)
        if "KUBERNETES_SERVICE_HOST" in env and env.get("HOSTNAME"):
            ids["pod"] = env["HOSTNAME"]
        return ids

    def time_limit_s(self, tasks: Tasks) -> float:
        if tasks.time_limit_s is not None:
            return tasks.time_limit_s
        return tasks.deadline_s if tasks.deadline_s is not None else DEFAULT_TIME_S

    def submit(self, tasks: Tasks, dry_run: bool) -> int:
        a = tasks.args
        if not getattr(a, "image", None):
            raise UsageError("--backend k8s needs --image (a container image with scenegen "
                             "installed at the same version as this one)")
        manifest = indexed_job(tasks, self.time_limit_s(tasks), image=a.image,
                               pvc=getattr(a, "pvc", None),
                               memory=getattr(a, "memory", None) or "8Gi")
        if dry_run:
            print(to_yaml(manifest), end="")
            return EXIT_OK
        path = write(tasks.out, manifest)
        print(f"k8s: Indexed Job for {len(tasks.indices)} {tasks.what}s: {path}\n"
              f"next: kubectl apply -f {path}")
        return EXIT_OK


def indexed_job(tasks: Tasks, limit_s: float, *, image: str, pvc: str | None = None,
                memory: str = "8Gi", name: str | None = None,
                backoff_limit_per_index: int = 1) -> dict:
    """An Indexed Job: one completion per task, OUT mounted at the same path in every pod,
    each pod's activeDeadlineSeconds `limit_s` (none where it is infinite).

    With a chosen list of indices (a retry), SCENEGEN_TASK_LIST maps completion index k to
    the k-th index of the list."""
    if not tasks.indices:
        raise UsageError(f"no {tasks.what} to submit")
    tag = f"-{tasks.tag}" if tasks.tag else ""
    name = name or f"scenegen{tag}-{time.strftime('%Y%m%d%H%M%S')}"
    pod = _pod(tasks, limit_s, image, pvc, memory)
    n = len(tasks.indices)
    return {
        "apiVersion": "batch/v1", "kind": "Job",
        "metadata": {"name": name, "labels": {"app": "scenegen", **tasks.labels}},
        "spec": {"completionMode": "Indexed", "completions": n,
                 "parallelism": min(tasks.max_parallel or n, n),
                 "backoffLimitPerIndex": backoff_limit_per_index, "maxFailedIndexes": n,
                 "template": {"metadata": {"labels": {"app": "scenegen"}}, "spec": pod}},
    }


def _pod(tasks: Tasks, limit_s: float, image: str, pvc: str | None, memory: str) -> dict:
    """The Job's pod template: one container of the task's command with its threads,
    CPUs, memory and GPUs, OUT mounted from `pvc` at its own path."""
    cpus = str(int(tasks.cpus_per_task))
    env = [{"name": "SCENEGEN_THREADS", "value": cpus}, {"name": "OMP_NUM_THREADS", "value": cpus},
           *({"name": k, "value": v} for k, v in tasks.env.items())]
    if not tasks.every():
        env.append({"name": common.TASK_LIST_ENV,
                    "value": ",".join(map(str, sorted(tasks.indices)))})
    container = {
        "name": tasks.what, "image": image,
        "command": [*shlex.split(tasks.scenegen or "scenegen"), *map(str, tasks.argv)],
        "env": env,
        "resources": {"requests": {"cpu": cpus, "memory": memory},
                      "limits": {"cpu": cpus, "memory": memory}},
    }
    pod = {"restartPolicy": "Never", "containers": [container]}
    if limit_s != float("inf"):
        pod["activeDeadlineSeconds"] = int(limit_s)
    if tasks.gpus_per_task:
        resource = gpu_resource(tasks.device)
        container["resources"]["limits"][resource] = str(int(tasks.gpus_per_task))
        pod["tolerations"] = [{"key": resource, "operator": "Exists", "effect": "NoSchedule"}]
    if pvc:
        container["volumeMounts"] = [{"name": "dataset", "mountPath": str(tasks.out.resolve())}]
        pod["volumes"] = [{"name": "dataset", "persistentVolumeClaim": {"claimName": pvc}}]
    return pod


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
    common.log_submission(out, {"backend": "k8s", "manifest": str(path)})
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
