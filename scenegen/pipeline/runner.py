"""`scenegen run-shard`: one planned shard, whatever started it (a local pool, SLURM, Kubernetes).

`run_planned_shard(out, index)` takes the shard's lock, skips a shard that is already
complete, otherwise removes whatever an earlier attempt left, builds the shard from scratch
(`shard.run_shard`, atomic files) and writes its status record: complete with rows, checksums,
timing per stage, host; or failed with the error and its traceback. Its log goes to
OUT/logs/shard-NNNNN.log (appended: every attempt is kept, each starting with its host).
A second process given the same shard while the first runs finds the lock held and returns
at once without touching anything.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

from .. import environment
from ..config import RunOptions
from ..errors import UsageError, one_line
from ..logs import log_to_file
from ..stopping import Stopped
from ..store import assets, paths
from ..store.manifest import remember_hashes
from ..store.schema import SCHEMA_VERSION
from . import records
from .plan import environment_refusal, plan_config, read_plan
from .shard import clean_sys_path, run_shard

log = logging.getLogger(__name__)

def _clear_attempt(out: Path, index: int) -> None:
    """The files an earlier attempt of this shard finished (run_shard removes its temporaries)."""
    for kind in (*paths.SHARD_KINDS, *paths.OPTIONAL_KINDS):
        paths.shard_path(out, kind, index).unlink(missing_ok=True)


def run_planned_shard(out: str | Path, index: int, run: RunOptions | None = None,
                      expect_config: str | None = None) -> dict:
    """Build shard `index` of OUT's plan unless complete; returns its status record.

    The record's "status" is "complete" (built now, or "skipped": true when it already was),
    "busy" (another process holds it; nothing done), "plan_changed" (OUT's plan is not of
    `expect_config`, the config hash the caller was started for; nothing done), or "failed"
    (with "error" and "traceback"; the exception is not raised).

    OUT's shards lock is held shared throughout (store/locks.py): a planner replacing the
    plan (--force) is refused while this runs, and this waits while one does."""
    from ..store import locks

    out = Path(out)
    with locks.hold(out, "scenegen run-shard", name=locks.SHARDS, shared=True, wait=True):
        return _run_planned_shard(out, index, run or RunOptions(), expect_config)


def _plan_changed(out: Path, index: int, expect_config: str | None) -> tuple[dict | None, dict]:
    """(a plan_changed result or None, the plan): OUT is being converted, or its plan is not
    the one this run was started for; nothing recorded (the record is the conversion's)."""
    from ..store.complete import converting_why

    why = converting_why(out)
    if why is not None:
        return {"index": index, "status": "plan_changed",
                "error": f"{out}: run-shard refused: {why}; nothing of shard {index} was "
                         f"built"}, {}
    plan = read_plan(out)
    if expect_config is not None and plan["config_hash"] != expect_config:
        return {"index": index, "status": "plan_changed",
                "error": f"{out}: its plan changed under this run (config {plan['config_hash']}, "
                         f"this run was started for {expect_config}); nothing of shard {index} "
                         f"was built"}, plan
    return None, plan


def _run_planned_shard(out: Path, index: int, run: RunOptions, expect_config: str | None) -> dict:
    changed, plan = _plan_changed(out, index, expect_config)
    if changed is not None:
        return changed
    n = len(plan["shards"])
    if not 0 <= index < n:
        raise UsageError(f"--index {index}: the plan of {out} has shards 0..{n - 1}")
    rng = tuple(plan["shards"][index]["scenes"])
    try:
        with records.shard_lock(out, index):
            rec = records.read_record(out, index)
            expected = records.Expected(out, plan)
            # we hold the lock: the state is what the record and files say, never "running"
            state, why = records.shard_state_why(out, index, rng, expected, rec, locked=False)
            if state == "complete":
                return {**rec, "skipped": True}
            if state in ("corrupt", "stale"):
                log.warning("shard %d was complete but %s: rebuilding it", index, why)
            attempt = int((rec or {}).get("attempt", 0)) + 1
            base = {"index": index, "scenes": list(rng), "attempt": attempt,
                    "config_hash": plan["config_hash"], "schema_version": SCHEMA_VERSION,
                    **records.who(), "cpus": sorted(os.sched_getaffinity(0)),
                    "environment": environment.fingerprint(),
                    "started": records.now(), "log": str(paths.log_path(out, index).relative_to(out))}
            if expected.damaged:  # a catalog file is not what its writer wrote: never rendered
                refused = {**base, "status": "failed", "ended": records.now(), "error": str(
                    assets.refusal(out, expected.damaged[0], f"nothing of shard {index} was built",
                                   len(expected.damaged) - 1))}
            else:
                refused = _other_environment(out, index, plan, run, base)
            if refused is not None:
                records.write_record(out, index, refused)
                return refused
            return _attempt(out, index, rng, plan, run, base)
    except records.ShardBusy as busy:
        return {"index": index, "scenes": list(rng), "status": "busy", "error": str(busy)}


def _other_environment(out: Path, index: int, plan: dict, run: RunOptions,
                       base: dict) -> dict | None:
    """The refused record of a shard about to be built in another environment than its
    plan's, or None: the same environment, or another one accepted (--accept-environment,
    then `base` says so: QA and the exports list it as accepted)."""
    diffs = environment.differences(plan.get("environment"), base["environment"])
    if not diffs:
        return None
    if plan.get("accept_other_environments") or run.accept_environment:
        base["accepted_environment"] = True
        log.warning("shard %d: built in another environment than the plan's (%s): "
                    "accepted (--accept-environment); its record keeps its own", index,
                    "; ".join(diffs[:4]))
        return None
    done = sum(e.get("status") == "complete"
               for e in (records.read_record(out, s["index"]) or {} for s in plan["shards"]))
    return {**base, "status": "failed", "ended": records.now(), "error":
            environment_refusal(out, plan["environment"], diffs, done)
            + f"; nothing of shard {index} was built"}


def _attempt(out: Path, index: int, rng: tuple, plan: dict, run: RunOptions,
             base: dict) -> dict:
    """One attempt at a shard, under its lock: recorded as running, built into its log, and
    recorded as complete or failed (a stop by SIGTERM / SIGINT is recorded, then raised)."""
    records.write_record(out, index, {**base, "status": "running"})
    t0 = time.perf_counter()
    with log_to_file(paths.log_path(out, index)):
        log.info("shard %d attempt %d on %s (pid %d), scenes %d..%d, threads %s, "
                 "GPUs %s", index, base["attempt"], base["host"], base["pid"], *rng,
                 run.threads or "config",
                 "all" if run.gpus is None else ",".join(map(str, run.gpus)))
        try:
            _clear_attempt(out, index)
            entry = run_shard(out, index, rng, plan_config(plan), run)
        except Stopped as stop:  # SIGTERM / SIGINT: say so, not "running", then stop
            log.warning("shard %d stopped by %s", index, stop.name)
            records.write_record(out, index, {
                **base, "status": "failed", "ended": records.now(),
                "seconds": round(time.perf_counter() - t0, 2),
                "error": f"{stop.name}: stopped during the build (a scheduler's time "
                         f"limit or preemption, or a user); re-running redoes it"})
            stop.detail = f"shard {index} recorded as failed ({stop.name}); re-run to redo it"
            raise
        except Exception as exc:
            log.exception("shard %d failed", index)
            rec = {**base, "status": "failed", "ended": records.now(),
                   "seconds": round(time.perf_counter() - t0, 2),
                   "error": one_line(f"{type(exc).__name__}: {exc}"),
                   "traceback": traceback.format_exc()}
            records.write_record(out, index, rec)
            return rec
        rec = {**base, **entry, "ended": records.now(),
               "scene_failures": entry.get("scene_failures", [])[:50]}
        records.write_record(out, index, rec)
        remember_hashes(out, index, rec["files"])
        log.info("shard %d complete: %d rows in %.1f s; stages %s", index, rec["rows"],
                 rec["seconds"], rec.get("stage_seconds"))
        return rec


@dataclass(frozen=True)
class ShardJob:
    """What a local pool worker is sent (pickled to a spawned process): one planned shard."""

    out: str
    index: int
    run: RunOptions = RunOptions()  # without on_scene: the worker sets its own
    config_hash: str | None = None  # the plan's, as the build planned it (a changed plan: nothing built)


def pool_job(job: ShardJob) -> dict:
    """A local pool worker's job (pipeline.local): one planned shard, a progress message per
    scene sent to the pool (workers.report_progress)."""
    from ..render.cpus import pin_from_env
    from ..render.devices import gpus_from_env
    from ..workers import report_progress

    pin_from_env()  # before bpy starts its thread pool (render/cpus.py)
    clean_sys_path()
    run = dataclasses.replace(job.run, on_scene=report_progress)
    gpus = gpus_from_env()  # this worker's GPU (pipeline.local.gpu_lanes)
    if gpus is not None:
        run = dataclasses.replace(run, gpus=gpus)
    return run_planned_shard(Path(job.out), job.index, run, expect_config=job.config_hash)


def _lost(out: Path, index: int, plan: dict, res, limit: float) -> dict:
    """The failed record of a shard whose supervised worker crashed or passed the shard
    time limit `limit` (written, and returned)."""
    why = res.reason
    if "time" in why and "limit" not in why:
        why = f"{why} (the shard time limit, dataset.shard_timeout_s: {limit:.0f} s)"
    return records.write_failed(out, index, plan["shards"][index]["scenes"], why,
                                log=str(paths.log_path(out, index).relative_to(out)))


def run_supervised(out: str | Path, index: int, run: RunOptions | None = None,
                   expect_config: str | None = None) -> dict:
    """`scenegen run-shard`: the shard built in a supervised worker process with the plan's
    shard time limit (`dataset.shard_timeout_s`, else 10 min + 30 s per frame), as a local
    build's pool runs it. A render that hangs or a worker that crashes fails the shard with
    a record that says so (a scheduler's task then exits 1 and its retry redoes it), never a
    task that runs until someone deletes it."""
    from ..workers import Failure, run_isolated
    from .plan import shard_timeout

    out, run = Path(out), run or RunOptions()
    plan = read_plan(out)
    n = len(plan["shards"])
    if not 0 <= index < n:
        raise UsageError(f"--index {index}: the plan of {out} has shards 0..{n - 1}")
    if expect_config is not None and plan["config_hash"] != expect_config:
        return _run_planned_shard(out, index, run, expect_config)  # says so, builds nothing
    limit = shard_timeout(plan_config(plan))
    job = ShardJob(str(out), index, dataclasses.replace(run, on_scene=None), expect_config)
    results = run_isolated(pool_job, [job], workers=1, timeout_s=limit, retries=0, max_tasks=1)
    try:
        for _, res in results:
            return res if not isinstance(res, Failure) else _lost(out, index, plan, res, limit)
    except Stopped as stop:  # the worker is stopped with us: its record must not say running
        records.fail_if_running(out, index, f"{stop.name}: stopped during the build; "
                                            f"re-running redoes it")
        stop.detail = f"shard {index} recorded as failed ({stop.name}); re-run to redo it"
        raise
    finally:
        results.close()
    raise RuntimeError("the supervised shard returned nothing")  # run_isolated yields once
