"""`scenegen build`: plan, then run the shards in a local process pool.

Re-running skips complete shards and redoes the rest; an output folder made with a different
config hash is refused unless `force`. Shards run in supervised worker processes
(`workers.run_isolated`): a worker that crashes (a segfault in Cycles, the OOM killer) or
runs past the shard time limit costs that shard, which is retried once and otherwise recorded
as failed with the reason and the last stage it logged; the build goes on and exits 1. Each
worker logs to OUT/logs/shard-NNNNN.log.
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..config import Config, RunOptions
from ..stopping import Stopped, pause_point
from ..store import paths
from ..store.manifest import write_manifest
from ..workers import Failure, run_isolated
from .cost import scenes_to_do
from .plan import make_plan, manifest_entry, manifest_from, plan_config, shard_timeout
from .runner import ShardJob, pool_job

log = logging.getLogger(__name__)


@dataclass
class BuildReport:
    out: Path
    shards_built: int
    shards_skipped: int  # complete before this run
    shards_busy: int  # being built by another process
    shards_failed: int
    scenes_failed: int
    samples: int
    seconds: float = 0.0
    failures: list[str] = field(default_factory=list)
    models_rejected: list[str] = field(default_factory=list)  # "path: reason" of each file
    models_without_samples: list[str] = field(default_factory=list)  # "path: why" of each
    scenes_to_do: int = 0  # scenes of the shards this run found not complete
    shards_stale: int = 0  # complete but built from another config or catalog: rebuilt

    @property
    def ok(self) -> bool:
        """No failed or busy shard, no failed scene, no rejected model file, and some
        samples if anything was built."""
        return (self.shards_failed == 0 and self.scenes_failed == 0 and self.shards_busy == 0
                and not self.models_rejected and (self.samples > 0 or self.shards_built == 0))


def build(cfg: Config, out: str | Path, models_dir: str | Path | None = None,
          labels_path: str | Path | None = None, workers: int | None = None,
          force: bool = False, dry_run: bool = False, run: RunOptions | None = None,
          wait: bool = False, poll_s: float = 2.0) -> BuildReport:
    """`scenegen build`: `make_plan`, then every shard not complete in a local pool. Shards
    another process is building are left to it (`shards_busy`); with `wait`, the build
    waits for them and then builds whatever they did not finish. `run`: how the shards run
    (threads, passes kept, progress bars), carried whole to each worker's renderer."""
    t0 = time.perf_counter()
    out, run = Path(out), run or RunOptions()
    progress = run.progress_bars
    device = cfg.render.resolved().device
    # a device or GPU index Cycles does not find is refused before any work; a dry run
    # renders nothing, so a login node without the GPUs may plan a GPU build
    if not dry_run or device == "CPU":
        gpu_lanes(device, run.gpus, workers, run.gpus_from)
    if dry_run:  # the catalog in a temporary folder: nothing in OUT is written or removed
        import tempfile

        with tempfile.TemporaryDirectory(prefix="scenegen-dry-run-") as tmp:
            plan = make_plan(cfg, out, Path(models_dir) if models_dir else None,
                             Path(labels_path) if labels_path else None, force=force,
                             progress=progress, workers=workers, dry_run_catalog=Path(tmp))
            report = run_local(out, plan, dry_run=True, catalog_dir=Path(tmp))
        report.models_rejected = plan.get("models_rejected", [])
        report.seconds = time.perf_counter() - t0
        return report
    from ..store import locks

    # the writer lock from before the first write to the end: no other build, plan or
    # --force lands between this plan and its workers' shard locks
    with locks.hold(out, "scenegen build", wait=wait):
        return _build(cfg, out, models_dir, labels_path, workers, force, run, wait, poll_s, t0)


def _build(cfg: Config, out: Path, models_dir, labels_path, workers, force: bool,
           run: RunOptions, wait: bool, poll_s: float, t0: float) -> BuildReport:
    plan = make_plan(cfg, out, Path(models_dir) if models_dir else None,
                     Path(labels_path) if labels_path else None, force=force,
                     progress=run.progress_bars, workers=workers, command="scenegen build",
                     accept_environment=run.accept_environment)
    pause_point("planned")  # tests: the window between this plan and its shards' locks
    report = run_local(out, plan, workers=workers, run=run)
    while wait and report.shards_busy:
        time.sleep(poll_s)
        again = run_local(out, plan, workers=workers, run=run)
        again.shards_built += report.shards_built
        again.shards_failed += report.shards_failed
        again.scenes_failed += report.scenes_failed
        again.failures = report.failures + again.failures
        again.shards_skipped -= report.shards_built  # complete now because this build made them
        report = again
    check_plan_unchanged(out, plan)
    report.models_rejected = plan.get("models_rejected", [])
    report.models_without_samples = models_without_samples(out, plan)
    report.seconds = time.perf_counter() - t0
    return report


def check_plan_unchanged(out: Path, plan: dict) -> None:
    """PlanChangedError (exit 1) when OUT's plan.json is no longer the plan this run made:
    its shards are another config's, never reported as this run's."""
    from ..errors import PlanChangedError
    from .plan import read_plan

    now = read_plan(out, required=False)
    if now is None or now.get("config_hash") != plan["config_hash"]:
        raise PlanChangedError(
            f"{out}: its plan changed under this run (plan.json is now config "
            f"{(now or {}).get('config_hash', '(none)')}, this run planned {plan['config_hash']}):"
            f" nothing this run did is reported as built; see scenegen status {out}")


def models_without_samples(out: Path, plan: dict) -> list[str]:
    """"source: drawn N times, never cropped" for each usable model the complete shards drew
    but took no sample of (too small to see: wrong units?, or always hidden), and
    "source: drawn in no scene" for models no scene drew, once every shard is complete."""
    from ..store import parquet
    from . import records

    draws: dict[str, list[int]] = {}
    complete = 0
    for s in plan["shards"]:
        rec = records.read_record(out, s["index"])
        if not rec or rec.get("status") != "complete" or "model_samples" not in rec:
            continue
        complete += 1
        for mid, (n, rows) in rec["model_samples"].items():
            d = draws.setdefault(mid, [0, 0])
            d[0] += n
            d[1] += rows
    if not complete:
        return []
    models = {r["model_id"]: r for r in parquet.read(out / paths.MODELS) if r["status"] == "ok"}
    lines = []
    for mid, r in sorted(models.items(), key=lambda kv: kv[1]["source_path"]):
        n, rows = draws.get(mid, [0, 0])
        note = f" ({r['units_note']})" if r.get("units_note") else ""
        if n and not rows:
            lines.append(f"{r['source_path']}: drawn {n} times, no view of it passed "
                         f"crops.min_visib_fract / crops.min_px_visib{note}")
        elif not n and complete == len(plan["shards"]):
            lines.append(f"{r['source_path']}: drawn in no scene (more scenes draw it){note}")
    return lines


@functools.cache  # asked once a process: the build's check and its pool's lanes share it
def check_device(device: str) -> dict[str, list[str]]:
    """Refuse a GPU device this machine's Cycles does not find, before any work; Cycles'
    devices by backend (the check runs in a fresh process: this one stays free of bpy)."""
    if device == "CPU":
        return {"CPU": ["CPU"]}
    import json
    import subprocess
    import sys

    from ..errors import ConfigError, device_missing

    res = subprocess.run([sys.executable, "-c", "import json; from scenegen.render.blender "
                          "import available_devices as a; print(json.dumps(a()))"],
                         capture_output=True, text=True)
    try:
        found = json.loads(res.stdout.strip().splitlines()[-1])
    except (IndexError, ValueError):
        raise ConfigError(f"render.device={device}: could not ask Cycles for its devices: "
                          f"{res.stderr.strip()[-300:]}") from None
    if device not in found:
        raise device_missing(device, found)
    return found


def gpu_lanes(device: str, gpus: tuple[int, ...] | None, workers: int | None,
              given_by: str = "--gpus") -> list[dict[str, str]] | None:
    """One environment per local worker on a GPU node, each naming exactly one GPU
    (render/devices.py: `gpus` dealt over `workers`, default one worker per GPU); None on
    the CPU (where `gpus` is refused)."""
    from ..render.devices import GPUS_ENV, worker_devices

    if device == "CPU":
        worker_devices(device, [], gpus, workers, given_by)
        return None
    found = check_device(device)
    lanes = worker_devices(device, found[device], gpus, workers)
    log.info("%d workers on %s: %s", len(lanes), device,
             ", ".join(f"GPU {g[0]} ({found[device][g[0]]})" for g in lanes))
    return [{GPUS_ENV: ",".join(map(str, lane))} for lane in lanes]


def run_local(out: str | Path, plan: dict, workers: int | None = None,
              indices: list[int] | None = None, run: RunOptions | None = None,
              dry_run: bool = False, catalog_dir: Path | None = None) -> BuildReport:
    """Run the given shards (default: every one to do) of OUT's plan in supervised local
    processes; manifest.json is rewritten after each shard. On SIGTERM / SIGINT (`Stopped`)
    the workers are stopped, the manifest is written as it stands and Stopped is raised
    again with how far the build got. `dry_run`: count what would be built (against the
    catalog in `catalog_dir`), write nothing."""
    from . import records

    t0 = time.perf_counter()
    out = Path(out)
    expected = records.Expected(out, plan, catalog_dir)
    # every shard's state, once (a dry run's catalog is elsewhere: no digests of OUT's files)
    manifest = manifest_from(out, plan, expected=expected, assets=not dry_run)
    if not dry_run:
        write_manifest(out, manifest)
    states = [e["status"] for e in manifest["shards"]]
    todo = ([i for i, st in enumerate(states) if st in records.TO_DO] if indices is None
            else list(indices))
    report = BuildReport(out=out, shards_built=0, shards_skipped=states.count("complete"),
                         shards_busy=states.count("running") if indices is None else 0,
                         shards_failed=0, scenes_failed=0,
                         samples=sum(e["rows"] for e in manifest["shards"]),
                         scenes_to_do=scenes_to_do(manifest, todo),
                         shards_stale=states.count("stale") if indices is None else 0)
    if report.shards_stale:
        log.warning("%s: %d complete shard(s) were built from another config or catalog "
                    "(stale): rebuilding them%s", out, report.shards_stale,
                    " (dry run: would rebuild)" if dry_run else "")
    if dry_run or not todo:
        report.seconds = time.perf_counter() - t0
        return report
    try:
        _run_pool(out, plan, todo, workers, run or RunOptions(), report, manifest, expected)
    except Stopped as stop:
        _record_stop(out, plan, todo, stop)
        raise
    report.seconds = time.perf_counter() - t0
    return report


def _record_stop(out: Path, plan: dict, todo: list[int], stop: Stopped) -> None:
    """After a stopped build: each shard a killed worker left `running` recorded failed,
    the manifest written as it stands, and `stop` told how far the build got."""
    from . import records

    for i in todo:  # a worker killed before it could say so: its record says why
        records.fail_if_running(out, i, f"{stop.name}: the build was stopped while this shard "
                                        f"ran; re-running redoes it")
    manifest = manifest_from(out, plan)
    write_manifest(out, manifest)
    done = sum(e["status"] == "complete" for e in manifest["shards"])
    stop.detail = (f"{done} of {len(manifest['shards'])} shards complete; re-run the same "
                   f"command to resume")


def _run_pool(out: Path, plan: dict, todo: list[int], workers: int | None, run: RunOptions,
              report: BuildReport, manifest: dict, expected) -> None:
    """The shards `todo` in supervised workers; a progress bar fed by each scene's message."""
    from tqdm import tqdm

    cfg = plan_config(plan)
    ranges = [tuple(s["scenes"]) for s in plan["shards"]]
    lanes = gpu_lanes(cfg.render.resolved().device, run.gpus, workers)
    if lanes is not None:  # a GPU node: one worker per GPU (or --workers, dealt over them)
        workers = len(lanes)
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    if lanes is None:  # on the CPU: each worker on its own Cycles threads' cores (render/cpus.py)
        from ..render.cpus import cpu_lanes

        lanes = cpu_lanes(workers, run.preset(cfg.render.resolved()).threads)
    # Each worker's Cycles keeps the preset's threads (default: every core). Measured at
    # `default` on 2 cores (docs/PERFORMANCE.md): 2 workers x 2 threads 1,450 crops/core-h,
    # 1 x 2 1,324, 2 x 1 1,224: the other process fills the cores during serial phases.
    log.info("%d shards to build on %d workers", len(todo), workers)
    bar = tqdm(total=sum(ranges[i][1] - ranges[i][0] for i in todo), desc="scenes",
               unit="scene", disable=not run.progress_bars, dynamic_ncols=True)
    scene_done = _scene_counter(bar)
    jobs = [ShardJob(str(out), i, dataclasses.replace(run, on_scene=None, gpus=None),
                     config_hash=plan["config_hash"]) for i in todo]
    results = run_isolated(pool_job, jobs, workers=workers, timeout_s=shard_timeout(cfg),
                           retries=1, describe=lambda k: _last_log_line(out, todo[k]),
                           max_tasks=1, on_progress=scene_done,
                           worker_env=lanes)
    try:
        for k, res in results:
            i = todo[k]
            if isinstance(res, Failure):  # the worker died: it could not write its record
                res = _died(out, i, ranges[i], res)
            _count(report, i, res)
            manifest["shards"][i] = manifest_entry(out, plan["shards"][i], expected)
            write_manifest(out, manifest)
    finally:
        results.close()  # however this ends (a signal raised here too), the workers stop now
        bar.close()


def _died(out: Path, i: int, scenes: tuple, failure) -> dict:
    """The failed record of shard i, whose worker died before it could write one."""
    from . import records

    return records.write_failed(out, i, scenes, f"{failure.reason} (tried {failure.attempts}x; "
                                                f"log: {paths.log_path(out, i).relative_to(out)})",
                                rows=0)


def _scene_counter(bar):
    """on_progress for the pool: each scene's message adds to the bar and its samples,
    samples a minute and failures."""
    started = time.perf_counter()
    counters = {"samples": 0, "failed": 0}

    def scene_done(_, msg: dict) -> None:
        counters["samples"] += msg["samples"]
        counters["failed"] += msg["failed"]
        rate = counters["samples"] / max((time.perf_counter() - started) / 60.0, 1e-9)
        bar.set_postfix(samples=counters["samples"], per_min=f"{rate:.0f}",
                        failed=counters["failed"], refresh=False)
        bar.update(1)
    return scene_done


def _count(report: BuildReport, i: int, res: dict) -> None:
    if res["status"] == "complete":
        report.shards_built += 1
        report.samples += res["rows"]
        report.scenes_failed += res.get("scenes_failed", 0)
        report.failures += res.get("scene_failures", [])
    elif res["status"] == "busy":
        report.shards_busy += 1
        log.warning("%s", res["error"])
    elif res["status"] == "plan_changed":  # check_plan_unchanged stops the run after the pool
        report.shards_failed += 1
        report.failures.append(f"shard {i}: {res['error']}")
    else:
        report.shards_failed += 1
        report.failures.append(f"shard {i}: {res.get('error')}")


def _last_log_line(out: Path, index: int) -> str:
    path = paths.log_path(out, index)
    try:
        lines = path.read_text().strip().splitlines()
    except OSError:
        return ""
    return f"last logged: {lines[-1].split(': ', 1)[-1][:160]}" if lines else ""
