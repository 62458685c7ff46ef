"""Where a planned build's shards run: one `Backend` per scheduler, each owning everything
scheduler-specific (its flags, its script or manifest and template files, submission and
dry-run, the environment variables that give a task its shard index and its CPUs, its job
ids, how it asks for time and GPUs). Every task runs the same `scenegen run-shard OUT`; a
backend only maps its task index to a shard.

    slurm  an sbatch array script from render_jobs/slurm_array.sbatch, `sbatch --parsable`
    k8s    a Kubernetes Indexed Job manifest (completions = shards), for `kubectl apply -f`
    local  the shards in a local process pool (what `scenegen build` does)

A new scheduler (say PBS) is three files: its module here (a `Backend` subclass: its name,
`index_env` / `threads_env`, `add_arguments`, `submit`), its template in render_jobs/
(shipped in the wheel whatever its extension), and its line in `BACKENDS` below.
"""

from __future__ import annotations

from .base import Backend, Job
from .k8s import Kubernetes
from .local import Local
from .slurm import Slurm

BACKENDS: dict[str, Backend] = {b.name: b for b in (Slurm(), Kubernetes(), Local())}


def index_env() -> tuple[str, ...]:
    """Every backend's task-index variables, in BACKENDS' order (run-shard reads the first set)."""
    return tuple(v for b in BACKENDS.values() for v in b.index_env)


def threads_env() -> tuple[str, ...]:
    """Every backend's CPUs-per-task variables."""
    return tuple(v for b in BACKENDS.values() for v in b.threads_env)


__all__ = ["BACKENDS", "Backend", "Job", "index_env", "threads_env"]
