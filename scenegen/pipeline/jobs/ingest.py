"""`scenegen models ingest DIR --out OUT --backend slurm|k8s|local`: the catalog's chunks
(pipeline/jobs/chunks.py) as `Tasks`, sent to a backend exactly as the render shards are (a SLURM
array from render_jobs/slurm_array.sbatch, a Kubernetes Indexed Job, or this machine). Each
task runs `scenegen models ingest-chunk OUT`; the merge is the plain `scenegen models ingest
DIR --out OUT` with the plan's options once they are done."""

from __future__ import annotations

import sys
from pathlib import Path

from ...errors import EXIT_OK, EXIT_PARTIAL, UsageError
from ...store import paths
from ...store.ingest_plan import merge_command
from ..backends import Tasks
from ..backends.common import time_limit_s


def submit_ingest(out: Path, plan: dict, args) -> int:
    """Send the plan's chunks to `args.backend` as `Tasks` (the backends' one interface, as
    `submit` sends shards); prints what it did and the next command."""
    from ..backends import BACKENDS
    from .submit import check_task_options

    if args.backend not in BACKENDS:
        raise UsageError(f"--backend {args.backend}: one of {', '.join(BACKENDS)}")
    check_task_options(args)
    backend = BACKENDS[args.backend]
    n = len(plan["chunks"])
    merge = merge_command(plan, out)
    tasks = Tasks(out=out, what="chunk", argv=["models", "ingest-chunk", str(out.resolve())],
                  indices=list(range(n)), total=n,
                  time_limit_s=time_limit_s(args.time) if args.time else None,
                  cpus_per_task=args.cpus_per_task, max_parallel=args.max_parallel,
                  scenegen=args.scenegen, tag="ingest",
                  run_here=lambda t: _run_here(t, merge), args=args)
    code = backend.submit(tasks, dry_run=args.dry_run)
    if backend.name != "local" and not args.dry_run:
        print(f"then: scenegen status {out} (the chunks), and once every chunk is complete, "
              f"the merge: {merge}", file=sys.stderr)
    return code


def _run_here(tasks: Tasks, merge: str) -> int:
    """The local backend's way: each chunk in this process, one after another."""
    from . import chunks

    busy = skipped = 0
    for i in tasks.indices:
        rec = chunks.run_chunk(tasks.out, i, workers=tasks.args.workers, progress=True)
        busy += rec["status"] == "busy"
        skipped += len(print_skipped(i, rec))
    print(f"local: {len(tasks.indices) - busy} chunk(s) run ({busy} left to another process"
          f"{f', {skipped} file(s) skipped: submit again to read them' if skipped else ''}"
          f"); next, the merge: {merge}")
    return EXIT_OK if not busy and not skipped else EXIT_PARTIAL


def print_skipped(index: int, rec: dict) -> list:
    """One line on stderr for each file chunk `index` skipped (missing or changed since it
    was planned); returns them."""
    for rel, why in rec.get("skipped", []):
        print(f"chunk {index}: skipped {rel}: {why}", file=sys.stderr)
    return rec.get("skipped", [])


def chunk_status(out: Path) -> dict:
    """Per chunk: complete (every file of it cached), running (its lock held) or to do;
    the files cached of all planned."""
    from ...store.locks import flocked
    from .chunks import read_chunk_plan

    plan = read_chunk_plan(out)
    states = {"complete": [], "running": [], "to do": []}
    cached = 0
    for i, entries in enumerate(plan["chunks"]):
        have = sum((Path(out) / e["cache"]).exists() for e in entries)
        cached += have
        if flocked(paths.chunk_path(out, i, ".lock")):
            states["running"].append(i)
        elif have == len(entries):
            states["complete"].append(i)
        else:
            states["to do"].append(i)
    total = sum(len(c) for c in plan["chunks"])
    return {"out": str(out), "chunks": len(plan["chunks"]), "files": total, "cached": cached,
            "by_state": states, "finished": len(states["complete"]) == len(plan["chunks"]),
            "merge": merge_command(plan, out), "merged": plan.get("merged")}


def format_chunk_status(st: dict) -> str:
    s = st["by_state"]
    lines = [f"{st['out']}: ingest: {len(s['complete'])}/{st['chunks']} chunks complete, "
             f"{len(s['running'])} running, {len(s['to do'])} to do; {st['cached']}/{st['files']} "
             f"files read"]
    if s["to do"]:
        lines.append(f"  to do: chunks {', '.join(map(str, s['to do'][:20]))}"
                     + (" ..." if len(s["to do"]) > 20 else "")
                     + " (submit the ingest again: it plans and sends only the files left)")
    if st.get("merged"):
        lines.append(f"merged into the catalog at {st['merged']}")
    elif st["finished"]:
        lines.append(f"every chunk complete: next, the merge: {st['merge']}")
    return "\n".join(lines)
