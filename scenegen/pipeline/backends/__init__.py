"""Where a planned build's shards and a catalog's chunks run: one `Backend` per scheduler,
each owning everything scheduler-specific (its flags, its script or manifest and template
files, submission and dry-run, the environment variables that give a task its index, its
CPUs and its job ids, how it asks for time and GPUs). A backend is handed `Tasks` (base.py):
a command line, the indices to run, a time limit in seconds; it knows nothing of shards or
chunks. `scenegen submit` builds the shards' tasks (pipeline/jobs/submit.py) and `models ingest
--backend` the chunks' (pipeline/jobs/ingest.py), and both hand them to `BACKENDS[name]`.

    base.py    the interface: Tasks and Backend
    common.py  what backends share: the task's command, SLURM's array and time forms
    slurm.py   an sbatch array script from render_jobs/slurm_array.sbatch, `sbatch --parsable`
    k8s.py     a Kubernetes Indexed Job manifest (completions = tasks), `kubectl apply -f`
    ray.py     Ray tasks on a running Ray cluster, this process their driver (the `ray` extra)
    local.py   the tasks here (a build's shards in a local process pool, what `scenegen
               build` does)

A new scheduler (say PBS) is at most four files: its module here (a `Backend` subclass: its
name, `index_env` / `threads_env` / `job_env`, `add_arguments`, `submit`), its template in
render_jobs/ (shipped in the wheel whatever its extension), its line in `BACKENDS` below, and
its test.
"""

from __future__ import annotations

import os

from ...errors import UsageError
from .base import Backend, Tasks
from .common import SHARD_LIST_ENV, TASK_LIST_ENV
from .k8s import Kubernetes
from .local import Local
from .ray import Ray
from .slurm import Slurm

BACKENDS: dict[str, Backend] = {b.name: b for b in (Slurm(), Kubernetes(), Ray(), Local())}


def index_env() -> tuple[str, ...]:
    """Every backend's task-index variables, in BACKENDS' order (a task reads the first set)."""
    return tuple(v for b in BACKENDS.values() for v in b.index_env)


def threads_env() -> tuple[str, ...]:
    """SCENEGEN_THREADS, then every backend's CPUs-per-task variables."""
    return ("SCENEGEN_THREADS", *(v for b in BACKENDS.values() for v in b.threads_env))


def task_index(env: dict | None = None, what: str = "shard") -> int:
    """The index this task does: its scheduler's task-index variable, mapped through
    SCENEGEN_TASK_LIST when the job runs a chosen list (UsageError naming the variables
    otherwise). `what` names the index in messages."""
    env = os.environ if env is None else env
    for key in index_env():
        if env.get(key, "").strip():
            k = _env_int(env, key, what)
            lst = TASK_LIST_ENV if env.get(TASK_LIST_ENV, "").strip() else SHARD_LIST_ENV
            try:
                listed = [int(x) for x in env.get(lst, "").split(",") if x.strip()]
            except ValueError:
                raise UsageError(f"{lst}={env[lst]!r}: expected {what} indices separated by "
                                 f"commas (3,7,9)") from None
            if listed:
                if not 0 <= k < len(listed):
                    raise UsageError(f"{key}={k} but {lst} lists {len(listed)} {what}s")
                return listed[k]
            return k
    named = ", ".join(f"{b.name}: {v}" for b in BACKENDS.values() for v in b.index_env)
    raise UsageError(f"no {what} index: give --index I, or run inside a scheduler's array "
                     f"task ({named})")


def _env_int(env, key: str, what: str) -> int:
    value = env[key].strip()
    if not value.isdigit():
        raise UsageError(f"{key}={env[key]!r}: not a {what} index (a whole number >= 0); is "
                         f"this task an array task of a scenegen job?")
    return int(value)


def task_threads(env: dict | None = None) -> int | None:
    """The CPUs this task has: SCENEGEN_THREADS, else the scheduler's CPUs per task."""
    env = os.environ if env is None else env
    for key in threads_env():
        if env.get(key, "").strip().isdigit() and int(env[key]) > 0:
            return int(env[key])
    return None


def job_ids(env: dict | None = None) -> dict[str, str]:
    """The scheduler job ids of the task this process runs in (every backend's)."""
    out: dict[str, str] = {}
    for b in BACKENDS.values():
        out.update(b.job_ids(env))
    return out


def flag_help(flag: str, what: str, then: str = "") -> str:
    """The help of `scenegen submit`'s shared --FLAG: `what`, what each backend makes of it
    (its `means`), then `then`; argparse's % escaped."""
    said = "; ".join(f"{b.name}: {b.means[flag]}" for b in BACKENDS.values() if flag in b.means)
    return (f"{what} ({said}){then}" if said else f"{what}{then}").replace("%", "%%")


def index_help(what: str = "shard") -> str:
    """The help of a task command's --index: the variables it is read from otherwise."""
    return f"{what} index (default: {' or '.join(index_env())})"


__all__ = ["BACKENDS", "Backend", "Tasks", "flag_help", "index_env", "job_ids", "task_index",
           "task_threads", "threads_env"]
