"""The catalog's per-file work as an array of chunks, for a scheduler (`scenegen models ingest
DIR --out OUT --backend NAME`, any of pipeline/backends), as the render shards are.

    OUT/ingest/plan.json          the files still to read, in chunks of --chunk-size
    OUT/ingest/chunk-NNNNN.json   a chunk task's record (complete / failed, host, seconds)
    OUT/ingest/chunk-NNNNN.lock   held (flock) while a task runs the chunk

A chunk task (`scenegen models ingest-chunk OUT`, its index from its scheduler's task-index
variable: backends.task_index) reads, repairs and scales each of its files, estimates its symmetry and
builds its collision shape (ingest._ingest_one, in the same supervised worker pool as a local
ingest: a file that crashes or hangs its reader is rejected alone), writes the record to the
catalog's content-addressed cache (OUT/cache/, keyed by ingest parameters, path, bytes and
hand label) and the model's depth views to OUT/depth_views/. It is idempotent: a file whose
cache record is there is skipped, so a killed or failed chunk is run again alone and redoes
only what it had not finished. A file is read only as the plan hashed it: one missing,
unreadable or with other bytes when its turn comes (or after its reader ran) is skipped,
named in the chunk's record and on the task's output, and never cached; submitting the
ingest again plans it as it is.

The merge is the plain command with the plan's options (store/ingest_plan.py writes it out and
refuses a plain ingest into OUT with others), run once every chunk is done: `scenegen models
ingest DIR --out OUT ...` (or `scenegen plan` / `build` with --models DIR) finds every file
in the cache,
assigns obj_ids stably (obj_ids.json) and writes models.parquet and models_info.json; `plan`
finds every depth views file current. So the catalog is the one a local ingest writes, byte
for byte (tests/test_jobs.py, through a real SLURM array).

Assumptions, the render shards' own: OUT on storage every node sees at the same path, with
flock working across nodes; the same scenegen version on every node.
"""

from __future__ import annotations

import dataclasses
import json
import os
import socket
import time
from pathlib import Path

from ...config import Config
from ...errors import UsageError
from ...store import ingest_plan as planned
from ...store import paths
from ...store.manifest import atomic_write_text
from ..backends import job_ids

CHUNK_SIZE = 200  # files a chunk (about 2.6 min of one core at 0.78 s a file)


def write_chunk_plan(models_dir: Path, out: Path, cfg: Config, labels: Path | None,
                     chunk_size: int = CHUNK_SIZE) -> dict:
    """OUT/ingest/plan.json: the files of models_dir not in OUT's cache yet, in chunks (the
    caller holds OUT's writer lock). Chunk records of an earlier plan are removed."""
    from ...catalog.ingest import _plan

    if chunk_size < 1:
        raise UsageError(f"--chunk-size {chunk_size}: at least 1")
    out = Path(out)
    for sub in ("models", "collision", "cache", paths.INGEST):
        (out / sub).mkdir(parents=True, exist_ok=True)
    p = _plan(Path(models_dir), out, cfg.catalog, labels, None)
    jobs = [{"job": dataclasses.asdict(job), "cache": str(cache_file.relative_to(out))}
            for _, job, cache_file in p.todo]
    from ...config import CatalogConfig

    plan = {**planned.options(models_dir, dataclasses.asdict(cfg.catalog), labels,  # what the
                              dataclasses.asdict(CatalogConfig())),  # merge must use
            "files": len(p.records), "cached": p.cached,
            "depth_view_size": cfg.labels.depth_view_size, "images": cfg.output.images,
            "reader_timeout_s": cfg.catalog.reader_timeout_s,
            "reader_memory_mb": cfg.catalog.reader_memory_mb,
            "chunks": [jobs[i:i + chunk_size] for i in range(0, len(jobs), chunk_size)]}
    for old in (out / paths.INGEST).glob("chunk-*.json"):
        old.unlink()
    atomic_write_text(paths.ingest_plan_path(out), json.dumps(plan, indent=1, sort_keys=True))
    return plan


def read_chunk_plan(out: Path) -> dict:
    from ...store.manifest import read_json

    p = paths.ingest_plan_path(out)
    if not p.exists():
        raise UsageError(f"{out}: no {paths.INGEST}/plan.json; `scenegen models ingest DIR --out "
                         f"{out} --backend ...` writes it and submits the chunks")
    return read_json(p, "the ingest plan", f"run `scenegen models ingest DIR --out {out} "
                                           f"--backend ...` again to write it")


def _read_chunk(out: Path, plan: dict, entries: list, workers: int | None,
                progress: bool) -> tuple[list, list, list]:
    """The chunk's files not yet in its cache read (as a local ingest) and cached; returns
    (those read, [source path, why] of those skipped, every usable record of the chunk: also
    those a killed run had read; a file current is left)."""
    from ...catalog import cache
    from ...catalog.ingest import IngestJob, _run_all
    from ...config import CatalogConfig

    jobs = [(k, IngestJob(**e["job"]), out / e["cache"]) for k, e in enumerate(entries)]
    todo = [j for j in jobs if not j[2].exists()]
    cfg = CatalogConfig(**jobs[0][1].cfg) if jobs else CatalogConfig()
    cfg = dataclasses.replace(cfg, reader_timeout_s=plan["reader_timeout_s"],
                              reader_memory_mb=plan["reader_memory_mb"])
    files = {k: c for k, _, c in todo}
    skipped = []
    for k, rec, transient in _run_all(todo, cfg, workers, progress):
        if transient is not None:  # missing or changed since planned: never cached, and
            skipped.append([rec.source_path, transient])  # never under the planned digest
            continue
        atomic_write_text(files[k], json.dumps(dataclasses.asdict(rec)))
    ok = [r for r in (cache.from_cache(c, out) for _, _, c in jobs)
          if r is not None and r.status == "ok"]
    return todo, skipped, ok


def run_chunk(out: Path, index: int, workers: int | None = None, progress: bool = False) -> dict:
    """Chunk `index` of OUT's ingest plan (see the module docstring); returns its record.
    Another process running it: {"status": "busy"}, nothing done."""
    import fcntl

    from ...crops.depth_views import write_depth_views

    out = Path(out)
    plan = read_chunk_plan(out)
    n = len(plan["chunks"])
    if not 0 <= index < n:
        raise UsageError(f"--index {index}: the ingest plan of {out} has chunks 0..{n - 1}")
    t0 = time.perf_counter()
    fd = os.open(paths.chunk_path(out, index, ".lock"), os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return {"index": index, "status": "busy"}
        entries = plan["chunks"][index]
        todo, skipped, ok = _read_chunk(out, plan, entries, workers, progress)
        failed = write_depth_views(out, ok, plan["depth_view_size"], progress=progress,
                                   workers=workers, timeout_s=plan["reader_timeout_s"],
                                   images=plan["images"])
        record = {"index": index, "status": "partial" if skipped else "complete",
                  "files": len(entries), "read": len(todo) - len(skipped), "usable": len(ok),
                  "skipped": skipped, "depth_views_failed": sorted(failed),
                  "host": socket.gethostname(), "seconds": round(time.perf_counter() - t0, 2),
                  "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        record.update(job_ids())  # the scheduler's job and task ids (each backend's own)
        atomic_write_text(paths.chunk_path(out, index, ".json"), json.dumps(record, indent=1))
        return record
    finally:
        os.close(fd)
