"""`scenegen models ingest DIR --out OUT --backend slurm|k8s|local`: the catalog's chunks
(pipeline/chunks.py) sent to a scheduler as the render shards are: a SLURM array, a
Kubernetes Indexed Job, or this machine's pool. Each task runs `scenegen models ingest-chunk
OUT`; the merge is the plain `scenegen models ingest DIR --out OUT` once they are done."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from ..errors import EXIT_OK, EXIT_PARTIAL, UsageError
from ..store import paths
from ..store.ingest_plan import merge_command
from . import submit as common

SLURM_SCRIPT = """#!/bin/bash
# scenegen: one catalog chunk per SLURM array task (scenegen models ingest --backend slurm)
#SBATCH --job-name=scenegen-ingest
#SBATCH --array={array}
#SBATCH --cpus-per-task={cpus}
#SBATCH --time={time}
#SBATCH --output={logs}/slurm-ingest-%A_%a.out
{extra}
set -euo pipefail
export OMP_NUM_THREADS="${{SLURM_CPUS_PER_TASK:-{cpus}}}"
# the chunk comes from SLURM_ARRAY_TASK_ID; files already in the catalog's cache are skipped
exec {scenegen} models ingest-chunk {out} --workers "${{SLURM_CPUS_PER_TASK:-{cpus}}}"
"""


def submit_ingest(out: Path, plan: dict, args) -> int:
    """Send the plan's chunks to `args.backend`; prints what it did and the next command."""
    from . import chunks

    n = len(plan["chunks"])
    indices = list(range(n))
    merge = merge_command(plan, out)
    if args.backend == "local":
        if args.dry_run:
            print(f"local: would run {n} chunk(s) of {sum(map(len, plan['chunks']))} files here; "
                  f"nothing was run (--dry-run)")
            return EXIT_OK
        busy = skipped = 0
        for i in indices:
            rec = chunks.run_chunk(out, i, workers=args.workers, progress=True)
            busy += rec["status"] == "busy"
            skipped += len(print_skipped(i, rec))
        print(f"local: {n - busy} chunk(s) run ({busy} left to another process"
              f"{f', {skipped} file(s) skipped: submit again to read them' if skipped else ''}"
              f"); next, the merge: {merge}")
        return EXIT_OK if not busy and not skipped else EXIT_PARTIAL
    limit = args.time or "04:00:00"
    common.time_limit_s(limit)
    exe = args.scenegen or common.scenegen_command()
    if args.backend == "slurm":
        from .backends import slurm

        extra = ([f"#SBATCH --partition={args.partition}"] if args.partition else []) + [
            f"#SBATCH {e}" for e in args.sbatch_arg or []]
        text = SLURM_SCRIPT.format(array=common.array_spec(indices, args.max_parallel),
                                   cpus=int(args.cpus_per_task), time=limit,
                                   logs=shlex.quote(str((out / paths.LOGS).resolve())),
                                   extra="\n".join(extra), scenegen=exe,
                                   out=shlex.quote(str(out.resolve())))
        if args.dry_run:
            print(text, end="")
            return EXIT_OK
        job_id, path = slurm.sbatch(out, text)
        print(f"slurm: submitted job {job_id} ({n} chunks of up to {args.chunk_size} files, "
              f"array {common.array_spec(indices, args.max_parallel)}): {path}")
    elif args.backend == "k8s":
        from .backends import k8s

        if not args.image:
            raise UsageError("--backend k8s needs --image (a container image with scenegen "
                             "installed at the same version as this one)")
        manifest = _indexed_job(out, n, args, args.scenegen or "scenegen",  # the image's
                                common.time_limit_s(limit))
        if args.dry_run:
            print(k8s.to_yaml(manifest), end="")
            return EXIT_OK
        path = k8s.write(out, manifest)
        print(f"k8s: Indexed Job for {n} chunks: {path}\nnext: kubectl apply -f {path}")
    else:
        raise UsageError(f"--backend {args.backend}: slurm, k8s or local")
    print(f"then: scenegen status {out} (the chunks), and once every chunk is complete, the "
          f"merge: {merge}", file=sys.stderr)
    return EXIT_OK


def print_skipped(index: int, rec: dict) -> list:
    """One line on stderr for each file chunk `index` skipped (missing or changed since it
    was planned); returns them."""
    for rel, why in rec.get("skipped", []):
        print(f"chunk {index}: skipped {rel}: {why}", file=sys.stderr)
    return rec.get("skipped", [])


def _indexed_job(out: Path, n: int, args, exe: str, seconds: float) -> dict:
    import time

    outp = str(out.resolve())
    cpus = str(int(args.cpus_per_task))
    container = {"name": "ingest", "image": args.image,
                 "command": [*shlex.split(exe), "models", "ingest-chunk", outp,
                             "--workers", cpus],
                 "env": [{"name": "OMP_NUM_THREADS", "value": cpus}],
                 "resources": {"requests": {"cpu": cpus, "memory": args.memory},
                               "limits": {"cpu": cpus, "memory": args.memory}}}
    pod = {"restartPolicy": "Never", "containers": [container]}
    if seconds != float("inf"):
        pod["activeDeadlineSeconds"] = int(seconds)
    if args.pvc:
        container["volumeMounts"] = [{"name": "dataset", "mountPath": outp}]
        pod["volumes"] = [{"name": "dataset", "persistentVolumeClaim": {"claimName": args.pvc}}]
    return {"apiVersion": "batch/v1", "kind": "Job",
            "metadata": {"name": f"scenegen-ingest-{time.strftime('%Y%m%d%H%M%S')}",
                         "labels": {"app": "scenegen"}},
            "spec": {"completionMode": "Indexed", "completions": n,
                     "parallelism": min(args.max_parallel or n, n), "backoffLimitPerIndex": 1,
                     "maxFailedIndexes": n,
                     "template": {"metadata": {"labels": {"app": "scenegen"}}, "spec": pod}}}


def chunk_status(out: Path) -> dict:
    """Per chunk: complete (every file of it cached), running (its lock held) or to do;
    the files cached of all planned."""
    from ..store.locks import flocked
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
