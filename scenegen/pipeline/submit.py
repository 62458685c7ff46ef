"""`scenegen submit`: what every backend shares (pipeline/backends/ holds the schedulers).

`--retry-failed` sends only the shards not complete (missing, partial, failed) and never one
that is running now. Assumptions, documented in the README: OUT is on storage every node sees
at the same path (a shared filesystem with flock), one shard per task, and Cycles uses the
task's CPUs (SCENEGEN_THREADS, set from the backend's CPUs-per-task variable).

GPUs (`--gpus-per-task N`, for a plan with a GPU render.device): each backend asks its
scheduler for N GPUs per task; the scheduler hands each task its own GPUs
(CUDA_VISIBLE_DEVICES, ROCR_VISIBLE_DEVICES) and the task's Cycles renders on every GPU it
sees.
"""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
import sys
from pathlib import Path

from ..errors import UsageError
from ..store import paths
from . import records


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


def time_limit_s(limit: str) -> float:
    """--time in seconds (inf for UNLIMITED), or the UsageError every backend gives for a
    limit SLURM's forms do not parse."""
    seconds = slurm_seconds(limit)
    if seconds is None:
        raise UsageError(f"--time {limit}: use SLURM's forms, e.g. 04:00:00, 1-00:00:00, "
                         f"90 (minutes) or UNLIMITED")
    return seconds


_QUANTITY = re.compile(r"(\d+(\.\d+)?|\.\d+)([eE]\d+|Ki|Mi|Gi|Ti|Pi|Ei|k|M|G|T|P|E)?")


def check_task_options(args) -> None:
    """The options every scheduler task takes, refused before anything is written or sent
    when they cannot work (UsageError naming the flag): --max-parallel and --cpus-per-task
    at least 1, --time one of SLURM's forms and more than 0 (SLURM reads 0 as no limit:
    say UNLIMITED), --memory (k8s) a Kubernetes quantity over 0 ("8Gi", "16G", "512Mi")."""
    if getattr(args, "max_parallel", None) is not None and args.max_parallel < 1:
        raise UsageError(f"--max-parallel {args.max_parallel}: must be at least 1")
    if getattr(args, "cpus_per_task", 1) < 1:
        raise UsageError(f"--cpus-per-task {args.cpus_per_task}: must be at least 1")
    if getattr(args, "time", None) is not None and time_limit_s(args.time) <= 0:
        raise UsageError(f"--time {args.time}: must be more than 0 (UNLIMITED for no limit)")
    memory = getattr(args, "memory", None)
    if memory is not None and (not _QUANTITY.fullmatch(str(memory).strip())
                               or float(re.match(r"[\d.]+", memory.strip()).group()) <= 0):
        raise UsageError(f"--memory {memory}: a Kubernetes memory quantity over 0, e.g. 8Gi, "
                         f"16G or 512Mi")


def plan_device(plan: dict) -> str:
    """The render.device a plan's shards render on."""
    from .plan import plan_config

    return plan_config(plan).render.resolved().device


def check_gpus(plan: dict, gpus_per_task: int, backend) -> str | None:
    """Refuse --gpus-per-task that cannot work with the plan's device; a warning (or None)
    for a GPU plan submitted without GPUs."""
    device = plan_device(plan)
    if gpus_per_task < 0:
        raise UsageError(f"--gpus-per-task {gpus_per_task}: must be 0 (no GPU) or more")
    if gpus_per_task and not backend.gpus:
        raise UsageError(f"--gpus-per-task is not for --backend {backend.name}; a local run "
                         f"gives each worker one GPU (scenegen build --gpus 0,1,...)")
    if gpus_per_task and device == "CPU":
        raise UsageError(f"--gpus-per-task {gpus_per_task}: the plan renders on the CPU "
                         f"(render.device=CPU); plan it again with --set render.device=OPTIX "
                         f"(or CUDA, HIP, ONEAPI) to render on GPUs")
    if not gpus_per_task and device != "CPU" and backend.gpus:
        return (f"the plan renders on render.device={device} but no --gpus-per-task was "
                f"given: the scheduler gives its tasks no GPU, and a task that finds none "
                f"fails (add --gpus-per-task 1)")
    return None


def log_submission(out: Path, entry: dict) -> None:
    from ..store.manifest import atomic_write_text

    p = out / paths.JOBS / "submissions.json"
    doc = json.loads(p.read_text()) if p.exists() else []
    doc.append(entry)
    atomic_write_text(p, json.dumps(doc, indent=1))
