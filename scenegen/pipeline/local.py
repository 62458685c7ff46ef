"""`scenegen build`: plan, then run the shards in a local process pool.

Re-running skips complete shards and redoes the rest; an output folder made with a different
config hash is refused unless `force`. Shards run in supervised worker processes
(`workers.run_isolated`): a worker that crashes (a segfault in Cycles, the OOM killer) or
runs past the shard time limit costs that shard, which is retried once and otherwise recorded
as failed with the reason and the last stage it logged; the build goes on and exits 1. Each
worker logs to OUT/logs/shard-NNNNN.log.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..config import Config
from ..store.manifest import write_manifest
from ..workers import Failure, run_isolated
from .plan import make_plan, manifest_from, plan_config
from .runner import pool_job

log = logging.getLogger(__name__)


@dataclass
class BuildReport:
    out: Path
    shards_total: int
    shards_built: int
    shards_skipped: int
    shards_failed: int
    scenes_failed: int
    samples: int
    seconds: float = 0.0
    failures: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """No failed shard or scene, and some samples if anything was built."""
        return (self.shards_failed == 0 and self.scenes_failed == 0
                and (self.samples > 0 or self.shards_built == 0))


def build(cfg: Config, out: str | Path, models_dir: str | Path | None = None,
          labels_path: str | Path | None = None, workers: int | None = None,
          force: bool = False, dry_run: bool = False, keep_frames: bool = False,
          progress: bool = True) -> BuildReport:
    """`scenegen build`: `make_plan`, then every shard not complete in a local pool."""
    t0 = time.perf_counter()
    out = Path(out)
    check_device(cfg.render.resolved().device)
    plan = make_plan(cfg, out, Path(models_dir) if models_dir else None,
                     Path(labels_path) if labels_path else None, force=force,
                     progress=progress, workers=workers)
    report = run_local(out, plan, workers=workers, keep_frames=keep_frames, progress=progress,
                       dry_run=dry_run)
    report.seconds = time.perf_counter() - t0
    return report


def check_device(device: str) -> None:
    """Refuse a GPU device this machine's Cycles does not find, before any work (the check
    runs in a fresh process: this one stays free of bpy)."""
    if device == "CPU":
        return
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


def pending(out: Path, plan: dict) -> list[int]:
    """Shards not complete (missing, partial, failed), running ones left out."""
    from . import records

    return [s["index"] for s in plan["shards"]
            if records.shard_state(out, s["index"], tuple(s["scenes"])) not in ("complete", "running")]


def run_local(out: str | Path, plan: dict, workers: int | None = None,
              indices: list[int] | None = None, keep_frames: bool = False,
              progress: bool = True, dry_run: bool = False,
              threads: int | None = None) -> BuildReport:
    """Run the given shards (default: every pending one) of OUT's plan in supervised local
    processes; manifest.json is rewritten after each shard."""
    from tqdm import tqdm

    from . import records

    t0 = time.perf_counter()
    out = Path(out)
    ranges = [tuple(s["scenes"]) for s in plan["shards"]]
    todo = pending(out, plan) if indices is None else list(indices)
    report = BuildReport(out=out, shards_total=len(ranges), shards_built=0,
                         shards_skipped=len(ranges) - len(todo), shards_failed=0,
                         scenes_failed=0, samples=0)
    done = [i for i in range(len(ranges)) if i not in set(todo)]
    report.samples = sum((records.read_record(out, i) or {}).get("rows", 0) for i in done)
    if dry_run or not todo:
        write_manifest(out, manifest_from(out, plan))
        report.seconds = time.perf_counter() - t0
        return report
    cfg = plan_config(plan)
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    # Each worker's Cycles keeps the preset's threads (default: every core). Measured at
    # `default` on 2 cores (docs/PERFORMANCE.md): 2 workers x 2 threads 1,450 crops/core-h,
    # 1 x 2 1,324, 2 x 1 1,224: the other process fills the cores during serial phases.
    log.info("%d shards to build on %d workers, %s Cycles threads each", len(todo), workers,
             threads or "the preset's")
    ctx = mp.get_context("spawn")
    n_todo_scenes = sum(ranges[i][1] - ranges[i][0] for i in todo)
    bar = tqdm(total=n_todo_scenes, desc="scenes", unit="scene", disable=not progress,
               dynamic_ncols=True)
    started = time.perf_counter()
    counters = {"samples": 0, "failed": 0}
    with ctx.Manager() as manager:
        queue = manager.Queue()

        def pump():
            while True:
                msg = queue.get()
                if msg is None:
                    return
                counters["samples"] += msg["samples"]
                counters["failed"] += msg["failed"]
                rate = counters["samples"] / max((time.perf_counter() - started) / 60.0, 1e-9)
                bar.set_postfix(samples=counters["samples"], per_min=f"{rate:.0f}",
                                failed=counters["failed"], refresh=False)
                bar.update(1)

        th = threading.Thread(target=pump, daemon=True)
        th.start()
        jobs = [(str(out), i, keep_frames, queue, threads) for i in todo]

        def last_stage(k: int) -> str:
            return _last_log_line(out, todo[k])

        for k, res in run_isolated(pool_job, jobs, workers=workers,
                                   timeout_s=shard_timeout(cfg), retries=1,
                                   describe=last_stage, max_tasks=1):
            i = todo[k]
            if isinstance(res, Failure):  # the worker died: it could not write its record
                rec = records.read_record(out, i) or {}
                res = {**rec, "index": i, "scenes": list(ranges[i]), "status": "failed",
                       "rows": 0, "ended": records.now(),
                       "error": f"{res.reason} (tried {res.attempts}x; log: "
                                f"{records.log_path(out, i).relative_to(out)})"}
                records.write_record(out, i, res)
            if res["status"] == "complete":
                report.shards_built += 1
                report.samples += res["rows"]
                report.scenes_failed += res.get("scenes_failed", 0)
                report.failures += res.get("scene_failures", [])
            elif res["status"] == "busy":
                report.shards_skipped += 1
                log.warning("%s", res["error"])
            else:
                report.shards_failed += 1
                report.failures.append(f"shard {i}: {res.get('error')}")
            write_manifest(out, manifest_from(out, plan))
        queue.put(None)
        th.join(timeout=5)
    bar.close()
    report.seconds = time.perf_counter() - t0
    return report


def shard_timeout(cfg: Config) -> float:
    """The per-shard wall-clock limit: the configured one, or 10 min + 30 s per frame."""
    if cfg.dataset.shard_timeout_s > 0:
        return cfg.dataset.shard_timeout_s
    frames = cfg.dataset.shard_size * (cfg.cameras.n_oblique + cfg.cameras.n_overhead)
    return 600.0 + 30.0 * frames


def _last_log_line(out: Path, index: int) -> str:
    from .records import log_path

    path = log_path(out, index)
    try:
        lines = path.read_text().strip().splitlines()
    except OSError:
        return ""
    return f"last logged: {lines[-1].split(': ', 1)[-1][:160]}" if lines else ""
