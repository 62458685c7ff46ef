"""Running a build: plan, shards, status, and the adapters to schedulers people already run.
Three floors, each importing only the ones below it (tests/test_layout.py): backends/
knows nothing of builds; the build (plan ... convert) asks backends/ only what a task is;
jobs/ turns a build's and a catalog's work into the backends' Tasks.

    backends/   one Backend per scheduler (SLURM sbatch arrays, Kubernetes Indexed Jobs,
                local), handed Tasks: a command line, indices, a time limit
    plan.py     versions, shard ranges, the shared assets; `make_plan` writes OUT/plan.json
    shard.py    one shard, a pure function of (config, catalog, index), written atomically
    records.py  per-shard status records and flock locks under OUT/status/
    runner.py   `scenegen run-shard`: one planned shard, locked, idempotent, recorded
    status.py   `scenegen status` and `scenegen finalize` (verification, final manifest, QA)
    local.py    `scenegen build`: plan, then every pending shard in a local process pool
    cost.py     what a planned build costs (the measured rates of render_jobs/)
    convert.py  `scenegen convert`: a built dataset in the other image layout, no rendering
    jobs/       `scenegen submit` (the shards as Tasks) and a catalog's chunks (`models
                ingest --backend`, `models ingest-chunk`)

The names below are imported on first use, so that `scenegen status` (a light install,
without the build extra) imports only what it needs.
"""

import importlib

_WHERE = {"BuildReport": "local", "build": "local", "run_local": "local",
          "make_plan": "plan", "plan_shards": "plan", "prepare": "plan", "read_plan": "plan",
          "run_planned_shard": "runner", "run_shard": "shard",
          "finalize": "status", "status": "status"}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
