"""Local: the tasks in this process, the way the work runs them here (a build's shards in a
process pool, a catalog's chunks one after another)."""

from __future__ import annotations

from ...errors import EXIT_OK
from . import common
from .base import Backend, Tasks


class Local(Backend):
    name = "local"
    about = "this machine (a process pool)"
    gpus = False  # a local run gives each worker one GPU: scenegen build --gpus 0,1,...
    queued = False
    means = {"max-parallel": "workers"}
    extra = "build"

    def submit(self, tasks: Tasks, dry_run: bool) -> int:
        if dry_run:
            print(f"local: would run {len(tasks.indices)} {tasks.what}(s) "
                  f"({common.array_spec(tasks.indices, None)}) here on "
                  f"{tasks.max_parallel or 'one worker per core'}; nothing was run (--dry-run)")
            return EXIT_OK
        if tasks.run_here is None:
            raise RuntimeError(f"local: no way to run {tasks.what}s here was given")
        return tasks.run_here(tasks)
