"""Local: the shards in a process pool on this machine (what `scenegen build` does)."""

from __future__ import annotations

from ...errors import EXIT_OK, EXIT_PARTIAL
from .. import submit as common
from .base import Backend, Job


class Local(Backend):
    name = "local"
    about = "a process pool on this machine"
    gpus = False  # a local run gives each worker one GPU: scenegen build --gpus 0,1,...
    extra = "build"

    def submit(self, job: Job, dry_run: bool) -> int:
        if dry_run:
            print(f"local: would build {len(job.indices)} shard(s) "
                  f"({common.array_spec(job.indices, None)}) on "
                  f"{job.max_parallel or 'one worker per core'}; nothing was run (--dry-run)")
            return EXIT_OK
        from ..local import run_local

        rep = run_local(job.out, job.plan, workers=job.max_parallel, indices=job.indices)
        print(f"local: {rep.shards_built} shards built, {rep.shards_failed} failed; "
              f"{rep.samples} samples; {rep.seconds:.1f} s; next: scenegen finalize {job.out}")
        return EXIT_OK if rep.shards_failed == 0 else EXIT_PARTIAL
