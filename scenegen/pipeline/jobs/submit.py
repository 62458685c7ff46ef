"""`scenegen submit`: a planned build's shards as `Tasks` (backends/base.py), handed to the
backend asked for (pipeline/backends/ holds the schedulers).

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

import sys
from pathlib import Path

from ...errors import EXIT_OK, EXIT_PARTIAL, UsageError
from .. import records
from ..backends import Backend, Tasks
from ..backends.common import slurm_time, time_limit_s

GRACE_S = 300  # past the shard time limit, for a pod to start and run-shard to record a timeout


def select_shards(out: Path, plan: dict, retry_failed: bool) -> list[int]:
    """Every shard, or with retry_failed the ones missing, partial, failed or corrupt."""
    if not retry_failed:
        return [s["index"] for s in plan["shards"]]
    return records.shards_to_do(out, plan)




def check_task_options(args) -> None:
    """The options every scheduler task takes, refused before anything is written or sent
    when they cannot work (UsageError naming the flag): --max-parallel and --cpus-per-task
    at least 1, --time one of SLURM's forms and more than 0 (SLURM reads 0 as no limit:
    say UNLIMITED), then each backend's own flags (its check_arguments)."""
    from ..backends import BACKENDS

    if getattr(args, "max_parallel", None) is not None and args.max_parallel < 1:
        raise UsageError(f"--max-parallel {args.max_parallel}: must be at least 1")
    if getattr(args, "cpus_per_task", 1) < 1:
        raise UsageError(f"--cpus-per-task {args.cpus_per_task}: must be at least 1")
    if getattr(args, "time", None) is not None and time_limit_s(args.time) <= 0:
        raise UsageError(f"--time {args.time}: must be more than 0 (UNLIMITED for no limit)")
    for backend in BACKENDS.values():
        backend.check_arguments(args)


def plan_device(plan: dict) -> str:
    """The render.device a plan's shards render on."""
    from ..plan import plan_config

    return plan_config(plan).render.resolved().device


def check_gpus(plan: dict, gpus_per_task: int, backend: Backend) -> str | None:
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


def shard_tasks(out: Path, plan: dict, indices: list[int], args) -> Tasks:
    """The shards `indices` of OUT's plan as scheduler tasks, each `scenegen run-shard OUT`
    (its shard from the task index), under the plan's config hash (a task finding OUT
    re-planned since builds nothing), with the shard time limit plus GRACE_S as the work's
    own bound."""
    from ..plan import plan_config, shard_timeout
    from ..records import PLAN_CONFIG_ENV

    return Tasks(out=out, what="shard", argv=["run-shard", str(Path(out).resolve())],
                 indices=indices, total=len(plan["shards"]),
                 time_limit_s=time_limit_s(args.time) if args.time else None,
                 deadline_s=shard_timeout(plan_config(plan)) + GRACE_S,
                 cpus_per_task=args.cpus_per_task, gpus_per_task=args.gpus_per_task,
                 max_parallel=args.max_parallel, scenegen=args.scenegen,
                 env={PLAN_CONFIG_ENV: plan["config_hash"]},
                 labels={"scenegen/config-hash": plan["config_hash"]},
                 device=plan_device(plan), run_here=_build_here, args=args)


def _build_here(tasks: Tasks) -> int:
    """The local backend's way: the shards in a process pool (what `scenegen build` does)."""
    from ..local import run_local
    from ..plan import read_plan

    rep = run_local(tasks.out, read_plan(tasks.out), workers=tasks.max_parallel,
                    indices=tasks.indices)
    print(f"local: {rep.shards_built} shards built, {rep.shards_failed} failed; "
          f"{rep.samples} samples; {rep.seconds:.1f} s")
    return EXIT_OK if rep.shards_failed == 0 else EXIT_PARTIAL


def submit_shards(out: Path, plan: dict, indices: list[int], args, backend: Backend) -> int:
    """Hand the shards to `backend` (after the warnings a time limit or a GPU plan calls
    for); prints what it did and the next command."""
    from ..cost import no_estimate, shard_over_limit
    from ..plan import plan_config

    check_task_options(args)
    warning = check_gpus(plan, args.gpus_per_task, backend)
    if warning:
        print(f"warning: {warning}", file=sys.stderr)
    tasks = shard_tasks(out, plan, indices, args)
    if backend.queued:
        cfg = plan_config(plan)
        limit = slurm_time(backend.time_limit_s(tasks))
        longest = max(s["scenes"][1] - s["scenes"][0] for s in plan["shards"])
        # a shard's time on what each task gets: its GPUs if it asks for them, else its CPUs
        warning = shard_over_limit(cfg, longest, args.gpus_per_task or args.cpus_per_task, limit)
        if warning:
            print(f"warning: {warning}", file=sys.stderr)
        why = no_estimate(cfg) if cfg.render.resolved().device != "CPU" else None
        if why:
            print(f"note: --time {limit} is not checked against an estimate: {why}",
                  file=sys.stderr)
    code = backend.submit(tasks, dry_run=args.dry_run)
    if not args.dry_run:
        print(f"next: scenegen status {out}; when every shard is complete, scenegen finalize "
              f"{out}")
    return code
