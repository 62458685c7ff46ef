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
import shutil
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import __version__
from ..config import Config
from ..errors import BuildError
from ..store import paths, schema
from ..store.manifest import read_manifest, shard_is_complete, write_manifest
from ..workers import Failure, run_isolated
from .plan import plan_shards, prepare, versions
from .shard import clean_sys_path, run_shard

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
    from tqdm import tqdm

    t0 = time.perf_counter()
    out = Path(out)
    cfg.validate()  # fail before any work on a bad value
    old = read_manifest(out)
    if old is not None and old.get("config_hash") != cfg.hash():
        if not force:
            raise BuildError(
                f"{out}: built with config {old.get('config_hash')}, this run's config is "
                f"{cfg.hash()}; use another --out, or --force to rebuild it with the new config")
        for kind in paths.SHARD_KINDS:
            shutil.rmtree(out / kind, ignore_errors=True)
        old = None
    out.mkdir(parents=True, exist_ok=True)
    result = prepare(cfg, out, Path(models_dir) if models_dir else None,
                     Path(labels_path) if labels_path else None, progress=progress,
                     workers=workers)
    if progress:
        print(result.summary(), file=sys.stderr)
    ranges = plan_shards(cfg.dataset.scenes, cfg.dataset.shard_size)
    old_entries = {e["index"]: e for e in (old or {}).get("shards", [])}
    entries = []
    todo = []
    for i, rng in enumerate(ranges):
        e = old_entries.get(i)
        if e is not None and shard_is_complete(out, e, rng):
            entries.append(e)
        else:
            status = "partial" if e is not None else "missing"
            entries.append({"index": i, "scenes": list(rng), "status": status, "rows": 0})
            todo.append(i)
    manifest = {
        "schema_version": schema.SCHEMA_VERSION, "scenegen_version": __version__,
        "versions": versions(), "config": cfg.to_dict(), "config_hash": cfg.hash(),
        "dataset_seed": cfg.dataset.seed, "scenes_planned": cfg.dataset.scenes,
        "shard_size": cfg.dataset.shard_size,
        "models_dir": str(models_dir) if models_dir else "(bundled demo models)",
        "models": len(result.ok), "shards": entries,
    }
    write_manifest(out, manifest)
    report = BuildReport(out=out, shards_total=len(ranges), shards_built=0,
                         shards_skipped=len(ranges) - len(todo), shards_failed=0,
                         scenes_failed=0, samples=sum(e.get("rows", 0) for e in entries))
    if dry_run or not todo:
        report.seconds = time.perf_counter() - t0
        return report
    workers = max(1, min(workers or os.cpu_count() or 1, len(todo)))
    log.info("%d shards to build on %d workers", len(todo), workers)
    ctx = mp.get_context("spawn")
    cfg_dict = cfg.to_dict()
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
        jobs = [(str(out), i, ranges[i], cfg_dict, keep_frames, queue) for i in todo]

        def last_stage(k: int) -> str:
            return _last_log_line(out, todo[k])

        for k, res in run_isolated(_shard_job, jobs, workers=workers,
                                   timeout_s=shard_timeout(cfg), retries=1,
                                   describe=last_stage, max_tasks=1):
            if isinstance(res, Failure):
                res = {"index": todo[k], "status": "failed", "rows": 0,
                       "reason": f"{res.reason} (tried {res.attempts}x; log: "
                                 f"{paths.LOGS}/{paths.shard_name(todo[k]).removesuffix('.parquet')}.log)"}
            entry = entries[res["index"]]
            entry.update(res)
            if res["status"] == "complete":
                entry.pop("reason", None)
                report.shards_built += 1
                report.samples += res["rows"]
                report.scenes_failed += res["scenes_failed"]
                report.failures += res.get("scene_failures", [])
            else:
                report.shards_failed += 1
                report.failures.append(f"shard {res['index']}: {res.get('reason')}")
            entry.pop("scene_failures", None)
            write_manifest(out, manifest)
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
    path = Path(out) / paths.LOGS / f"{paths.shard_name(index).removesuffix('.parquet')}.log"
    try:
        lines = path.read_text().strip().splitlines()
    except OSError:
        return ""
    return f"last logged: {lines[-1].split(': ', 1)[-1][:160]}" if lines else ""


def _shard_job(args) -> dict:
    """Runs in a pool worker: one shard, its log in OUT/logs/, never raises."""
    from ..logs import worker_log_file

    out, index, scene_range, cfg_dict, keep_frames, queue = args
    clean_sys_path()
    worker_log_file(out, paths.shard_name(index).removesuffix(".parquet"))
    try:
        return run_shard(Path(out), index, scene_range, Config.from_dict(cfg_dict),
                         keep_frames=keep_frames, progress_queue=queue)
    except Exception:  # logged with its traceback; the parent records the one-line reason
        log.exception("shard %d failed", index)
        raise
