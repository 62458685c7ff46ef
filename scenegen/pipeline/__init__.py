"""Running a build: plan, shards, status, and the adapters to schedulers people already run.

    plan.py     versions, shard ranges, the shared assets; `make_plan` writes OUT/plan.json
    shard.py    one shard, a pure function of (config, catalog, index), written atomically
    records.py  per-shard status records and flock locks under OUT/status/
    runner.py   `scenegen run-shard`: one planned shard, locked, idempotent, recorded
    status.py   `scenegen status` and `scenegen finalize` (verification, final manifest, QA)
    local.py    `scenegen build`: plan, then every pending shard in a local process pool
    submit.py   `scenegen submit`: SLURM sbatch arrays, Kubernetes Indexed Jobs, local
"""

from .local import BuildReport, build, run_local
from .plan import make_plan, plan_shards, prepare, read_plan
from .runner import run_planned_shard
from .shard import run_shard
from .status import finalize, status

__all__ = ["BuildReport", "build", "finalize", "make_plan", "plan_shards", "prepare",
           "read_plan", "run_local", "run_planned_shard", "run_shard", "status"]
