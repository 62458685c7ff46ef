"""Which CPUs a CPU render process runs on: each local worker pinned to as many cores as
its Cycles threads, apart from the other workers', where they fill the cores.

Cycles renders a frame on `render.threads` threads, but Blender starts its TBB thread pool
with one thread per core the process may use, and a pool thread that finds no work spins
(sched_yield) for as long as a frame renders: with one Cycles thread on two cores a worker
burns two cores (docs/PERFORMANCE.md, "Where a shard's core-seconds go"). A process allowed
only its `threads` cores before bpy is imported starts a pool of that size, and nothing
spins. `build` deals the cores it may use (its affinity: a scheduler's cpuset included) to
its workers, `threads` each, where they fill them exactly (the default: one worker a core
at `learn` and `preview`); SCENEGEN_PIN_CPUS=0 turns it off. A scheduler's task
(`run-shard`) is never pinned: its cores are the scheduler's to give. Pixels do not depend
on which cores render them.
"""

from __future__ import annotations

import os

CPUS_ENV = "SCENEGEN_CPUS"  # "0" or "2,3": the cores this render process may run on
PIN_ENV = "SCENEGEN_PIN_CPUS"  # "0": leave every worker on every core


def cpu_lanes(workers: int, threads: int, env: dict | None = None) -> list[dict[str, str]] | None:
    """One environment per worker naming its `threads` cores, dealt in order from the
    cores this process may use, where the workers' threads fill them exactly (the build has
    the machine, or its scheduler's cpuset, to itself: a build of fewer workers beside
    another is never pinned onto the other's cores); None otherwise, for one worker, for
    automatic threads (0), or with pinning turned off."""
    env = os.environ if env is None else env
    if threads <= 0 or env.get(PIN_ENV, "1").strip() == "0":
        return None
    cores = sorted(os.sched_getaffinity(0))
    if workers < 2 or workers * threads != len(cores):
        return None
    return [{CPUS_ENV: ",".join(map(str, cores[k * threads:(k + 1) * threads]))}
            for k in range(workers)]


def pin_from_env(env: dict | None = None) -> tuple[int, ...] | None:
    """This process restricted to the cores SCENEGEN_CPUS names (call it before bpy is
    imported); returns them, or None when it is unset."""
    env = os.environ if env is None else env
    text = env.get(CPUS_ENV, "").strip()
    if not text:
        return None
    cores = tuple(int(x) for x in text.split(","))
    os.sched_setaffinity(0, cores)
    return cores
