"""Ray: each task a Ray task on a running Ray cluster (`ray start --head` on this machine is a
cluster of one node; RAY_ADDRESS or --ray-address names another), with the CPUs and GPUs
it asks for as Ray resources. `scenegen submit --backend ray` is the driver: it sends the
tasks, at most --max-parallel in flight, and waits for them, one line a task as it ends.

A task runs the task's scenegen command in a subprocess on whichever node Ray places it
(OUT must be on storage every node sees, as for SLURM), its index in SCENEGEN_RAY_TASK_INDEX,
its CPUs in SCENEGEN_RAY_CPUS (Cycles' threads), Ray's GPUs in CUDA_VISIBLE_DEVICES, and
its output appended to OUT/logs/ray[-TAG]-INDEX.log. A task whose process is killed (a
signal: the OOM killer, a node going away) or whose worker is lost is retried, up to
--ray-retries times (default 3); one that exits 1 (some scenes failed, recorded) or fails
otherwise is not. Each task runs under the time limit (--time, else the work's own bound),
killed past it. The outputs are the local backend's, byte for byte: a task is the same
`scenegen run-shard` (or `models ingest-chunk`) a SLURM array runs.

Needs `pip install "scenegen[ray]"` on the submitting machine and the same scenegen on every
node.
"""

from __future__ import annotations

import os
import shlex
import signal
import socket
import subprocess
import time
from pathlib import Path

from ...errors import EXIT_OK, EXIT_PARTIAL, UsageError
from ...store import paths
from . import common
from .base import DEFAULT_TIME_S, Backend, Tasks

INDEX_ENV = "SCENEGEN_RAY_TASK_INDEX"
CPUS_ENV = "SCENEGEN_RAY_CPUS"
JOB_ENV = "SCENEGEN_RAY_JOB_ID"
RETRIES = 3


class TaskLost(RuntimeError):
    """A task's process was killed by a signal: Ray runs it again (its retries)."""


class Ray(Backend):
    name = "ray"
    about = "tasks on a running Ray cluster (ray start --head; RAY_ADDRESS)"
    index_env = (INDEX_ENV,)
    threads_env = (CPUS_ENV,)
    job_env = {JOB_ENV: "ray_job_id", INDEX_ENV: "ray_task_index"}
    means = {"max-parallel": "tasks in flight", "gpus-per-task": "num_gpus",
             "time": "each task killed past it, default the work's own bound"}

    def add_arguments(self, parser) -> None:
        parser.add_argument("--ray-address", metavar="HOST:PORT",
                            help="ray: the cluster (default: RAY_ADDRESS, else the one "
                                 "`ray start` started here)")
        parser.add_argument("--ray-retries", type=int, default=RETRIES, metavar="N",
                            help=f"ray: runs again of a task whose process or worker is lost "
                                 f"(default {RETRIES})")

    def check_arguments(self, args) -> None:
        if getattr(args, "ray_retries", 0) < 0:
            raise UsageError(f"--ray-retries {args.ray_retries}: must be 0 or more")

    def time_limit_s(self, tasks: Tasks) -> float:
        if tasks.time_limit_s is not None:
            return tasks.time_limit_s
        return tasks.deadline_s if tasks.deadline_s is not None else DEFAULT_TIME_S

    def submit(self, tasks: Tasks, dry_run: bool) -> int:
        if not tasks.indices:
            raise UsageError(f"no {tasks.what} to submit")
        a = tasks.args
        address = getattr(a, "ray_address", None) or os.environ.get("RAY_ADDRESS") or "auto"
        retries = getattr(a, "ray_retries", RETRIES)
        limit = self.time_limit_s(tasks)
        what = (f"{len(tasks.indices)} {tasks.what}(s) ({common.array_spec(tasks.indices)}) "
                f"on the Ray cluster at {address}, {tasks.cpus_per_task} CPU(s)"
                f"{f' and {tasks.gpus_per_task} GPU(s)' if tasks.gpus_per_task else ''} each, "
                f"{tasks.max_parallel or 'all'} at a time, {retries} retries a lost task, "
                f"{common.slurm_time(limit)} each at most")
        if dry_run:
            print(f"ray: would run {what}; nothing was run (--dry-run)")
            return EXIT_OK
        ray = _connect(address)
        try:
            return _drive(ray, tasks, retries, limit, what)
        finally:
            ray.shutdown()


def _connect(address: str):
    """The `ray` module, connected to the cluster at `address` (UsageError: none there, or
    Ray not installed)."""
    try:
        import ray
    except ImportError:
        raise UsageError('--backend ray needs Ray on this machine: pip install "scenegen[ray]" '
                         '(and the same scenegen on every node)') from None
    host, _, port = address.rpartition(":")
    if address != "auto" and port.isdigit():  # nobody there: said at once, not after Ray's wait
        try:
            socket.create_connection((host.removeprefix("ray://") or "127.0.0.1", int(port)),
                                     timeout=5).close()
        except OSError as exc:
            raise UsageError(f"--backend ray: no Ray cluster at {address} ({exc.strerror or exc}); "
                             f"start one (ray start --head) or give --ray-address HOST:PORT") \
                from None
    try:
        ray.init(address=address, log_to_driver=False, configure_logging=False,
                 logging_level="ERROR")
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise UsageError(f"--backend ray: no Ray cluster at {address} ({str(exc).strip()[:160]}); "
                         f"start one (ray start --head) or give --ray-address HOST:PORT") from None
    return ray


def _drive(ray, tasks: Tasks, retries: int, limit_s: float, what: str) -> int:
    """Send every task (at most max_parallel in flight), wait for each; one line a task."""
    job = ray.get_runtime_context().get_job_id()
    command = [*shlex.split(tasks.scenegen or common.scenegen_command()),
               *map(str, tasks.argv)]
    listed = "" if tasks.every() else ",".join(map(str, tasks.indices))
    logs = (tasks.out / paths.LOGS).resolve()
    logs.mkdir(parents=True, exist_ok=True)
    tag = f"-{tasks.tag}" if tasks.tag else ""
    run = ray.remote(_run_task).options(
        num_cpus=tasks.cpus_per_task, num_gpus=tasks.gpus_per_task or 0,
        max_retries=retries, retry_exceptions=[TaskLost], name=f"scenegen{tag}")
    (tasks.out / paths.JOBS).mkdir(parents=True, exist_ok=True)
    common.log_submission(tasks.out, {"backend": "ray", "job_id": job, "what": tasks.what,
                                      "indices": list(tasks.indices)})
    print(f"ray: job {job}: {what}", flush=True)
    todo = list(enumerate(tasks.indices))
    flight: dict = {}
    done, failed = 0, []
    while todo or flight:
        while todo and (not tasks.max_parallel or len(flight) < tasks.max_parallel):
            k, index = todo.pop(0)
            env = {**tasks.env, INDEX_ENV: str(k), JOB_ENV: job,
                   CPUS_ENV: str(tasks.cpus_per_task),
                   **({common.TASK_LIST_ENV: listed} if listed else {})}
            log = logs / f"ray{tag}-{index}.log"
            flight[run.remote(command, env, str(log), limit_s)] = index
        ready, _ = ray.wait(list(flight), num_returns=1)
        index = flight.pop(ready[0])
        done += 1
        if not _said(ray, ready[0], tasks, index, f"({done}/{len(tasks.indices)})",
                     logs / f"ray{tag}-{index}.log"):
            failed.append(index)
    print(f"ray: {len(tasks.indices) - len(failed)} {tasks.what}(s) done, {len(failed)} failed"
          + (f" ({common.array_spec(failed)})" if failed else ""), flush=True)
    return EXIT_OK if not failed else EXIT_PARTIAL


def _said(ray, ref, tasks: Tasks, index: int, count: str, log: Path) -> bool:
    """Whether the finished task `ref` exited 0, said in one line either way."""
    try:
        code, host = ray.get(ref)
    except ray.exceptions.RayError as exc:  # lost past its retries, or killed past its time
        code, host = None, str(exc).strip().splitlines()[0][:160]
    if code == 0:
        print(f"ray: {tasks.what} {index} done on {host} {count}", flush=True)
        return True
    why = f"exit {code}" if code is not None else host
    print(f"ray: {tasks.what} {index} failed ({why}; {log}) {count}", flush=True)
    return False


def _run_task(command: list[str], env: dict, log: str, limit_s: float) -> tuple[int, str]:
    """In a Ray worker: the task's command, its output appended to `log`; (exit code, host).
    TaskLost (retried) when a signal killed it."""
    host = socket.gethostname()
    with open(log, "a") as f:
        f.write(f"--- {time.strftime('%Y-%m-%dT%H:%M:%S%z')} on {host}: "
                f"{shlex.join(command)}\n")
        f.flush()
        proc = subprocess.Popen(command, env={**os.environ, **env}, stdout=f,
                                stderr=subprocess.STDOUT, start_new_session=True)
        try:
            code = proc.wait(timeout=None if limit_s == float("inf") else limit_s)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGTERM)  # a clean stop first (it records why)
            try:
                code = proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                os.killpg(proc.pid, signal.SIGKILL)
                code = proc.wait()
            f.write(f"--- killed past its time limit ({limit_s:.0f} s)\n")
            return code, host
        except BaseException:  # the worker is being stopped (Ray cancels it): the task too
            os.killpg(proc.pid, signal.SIGKILL)
            raise
    if code < 0:
        raise TaskLost(f"{Path(command[0]).name} {' '.join(command[1:3])}: killed by "
                       f"{signal.Signals(-code).name} on {host}")
    return code, host


__all__ = ["Ray"]
