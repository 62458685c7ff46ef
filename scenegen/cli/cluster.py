"""The cluster commands of the CLI: `run-shard`, `status`, `finalize`, `submit` (`plan` is
build.py's).

From plan to a verified dataset (README, "On a cluster"):

    scenegen plan --models parts/ --scenes 5000 --out /shared/ds
    scenegen submit /shared/ds --backend slurm --partition cpu --max-parallel 100
    scenegen status /shared/ds
    scenegen submit /shared/ds --backend slurm --retry-failed     # if any failed
    scenegen finalize /shared/ds
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import EXIT_OK, EXIT_PARTIAL
from ..extras import require
from .args import check_writable, run_options
from .parser import accept_environment_flag, command, wait_flag


def run_shard(args) -> int:
    from ..pipeline.backends import task_index, task_threads
    from ..pipeline.runner import run_supervised

    index = args.index if args.index is not None else task_index()
    threads = args.threads if args.threads is not None else task_threads()
    run = run_options(args, threads)
    if run.gpus is not None:  # --gpus or SCENEGEN_GPUS: refused on a CPU plan, as by build
        from ..pipeline.jobs.submit import plan_device
        from ..pipeline.plan import read_plan
        from ..render.devices import worker_devices

        if plan_device(read_plan(args.out)) == "CPU":
            worker_devices("CPU", [], run.gpus, None, run.gpus_from)
    import os

    from ..pipeline.records import PLAN_CONFIG_ENV

    rec = run_supervised(args.out, index, run,
                         expect_config=os.environ.get(PLAN_CONFIG_ENV, "").strip() or None)
    if rec["status"] == "plan_changed":
        print(f"shard {index}: {rec['error']}", file=sys.stderr)
        return EXIT_PARTIAL
    if rec["status"] == "complete":
        what = "already complete, skipped" if rec.get("skipped") else f"built in {rec['seconds']} s"
        print(f"shard {index}: {what}; {rec['rows']} samples, {rec.get('scenes_failed', 0)} "
              f"scenes failed")
        return EXIT_OK
    if rec["status"] == "busy":
        print(f"shard {index}: {rec['error']}; left to it")
        return EXIT_OK
    print(f"shard {index} failed: {rec['error']}\n  log: {args.out / rec['log']}", file=sys.stderr)
    return EXIT_PARTIAL


def status(args) -> int:
    from ..pipeline.jobs import ingest as ingest_jobs
    from ..pipeline.status import format_status
    from ..pipeline.status import status as shard_status
    from ..store import paths

    ingest = None
    if paths.ingest_plan_path(args.out).exists():  # a cluster ingest's chunks (models ingest --backend)
        ingest = ingest_jobs.chunk_status(args.out)
        if not (args.out / paths.PLAN).exists():
            print(json.dumps(ingest, indent=1) if args.json else ingest_jobs.format_chunk_status(ingest))
            return EXIT_OK if ingest["finished"] else EXIT_PARTIAL
    st = shard_status(args.out)
    if ingest is not None:
        st["ingest"] = ingest
    print(json.dumps(st, indent=1) if args.json else format_status(st)
          + ("\n" + ingest_jobs.format_chunk_status(ingest) if ingest and not args.json else ""))
    return EXIT_OK if st["finished"] else EXIT_PARTIAL


def finalize(args) -> int:
    from ..pipeline.plan import read_plan
    from ..pipeline.status import finalize as verify

    if not args.no_qa:
        require("qa", "finalize")  # before the work, not after it
    read_plan(args.out)  # a folder that is no planned build: one line, nothing created
    from ..store.complete import refuse_if_converting

    refuse_if_converting(args.out, "finalize")
    check_writable(args.out, "finalize records the verified manifest (and the QA report) in the "
                             "dataset: run it where the dataset is writable")
    from ..store import locks

    with locks.hold(args.out, "scenegen finalize", wait=args.wait):
        rep = verify(args.out, run_qa=not args.no_qa)
    if not rep.ok and rep.qa is None:
        print(f"{args.out}: not finalized, {len(rep.problems)} problem(s):", file=sys.stderr)
        for p in rep.problems[:50]:
            print(f"  {p}", file=sys.stderr)
        if len(rep.problems) > 50:
            print(f"  ... and {len(rep.problems) - 50} more", file=sys.stderr)
        from ..pipeline.status import retry_advice

        print(f"finish them with: {retry_advice(args.out)}, then finalize again", file=sys.stderr)
        return EXIT_PARTIAL
    print(f"finalized: {rep.shards} shards verified (checksums, schema, row counts), "
          f"{rep.samples} samples, {rep.seconds:.1f} s; manifest: {args.out / 'manifest.json'}")
    if rep.other_environment:
        k = rep.other_environment
        print(f"  {len(k)} shard(s) were built in another environment than the plan's "
              f"(--accept-environment: their pixels may differ): shards "
              f"{', '.join(map(str, k[:10]))}{' ...' if len(k) > 10 else ''}; the manifest's "
              f"built_elsewhere lists them, each record's environment says which")
    if rep.qa is not None:
        print(f"QA report: {rep.qa['report']}"
              + (f"; failed checks: {', '.join(rep.qa['failed_checks'])}" if not rep.qa["ok"] else
                 "; every check passed"))
    return EXIT_OK if rep.ok else EXIT_PARTIAL


def submit(args) -> int:
    """`scenegen submit`: the writer lock of OUT held while the backend writes its job files
    (and, for --backend local, for the whole pool); a dry run writes nothing and takes none."""
    from ..pipeline.backends import BACKENDS
    from ..store import locks

    backend = BACKENDS[args.backend]
    if backend.extra:
        require(backend.extra, f"submit --backend {backend.name}")
    if args.dry_run:
        return _submit(args, backend)
    with locks.hold(args.out, "scenegen submit", wait=args.wait):
        return _submit(args, backend)


def _submit(args, backend) -> int:
    from ..store.complete import refuse_if_converting

    refuse_if_converting(args.out, "submit")
    from ..pipeline.jobs.submit import select_shards, submit_shards
    from ..pipeline.plan import read_plan

    out = args.out
    plan = read_plan(out)
    indices = select_shards(out, plan, args.retry_failed)
    if not indices:
        print(f"{out}: nothing to submit (every shard is complete or running); "
              f"see scenegen status {out}")
        return EXIT_OK
    return submit_shards(out, plan, indices, args, backend)


def add(sub, parents: dict) -> None:
    """run-shard, status, finalize, submit."""
    from ..pipeline.backends import index_help, threads_env

    logp = (parents["log"],)
    rs = command(sub, "run-shard", "build one planned shard (a scheduler task)", run_shard,
                 "build", logp)
    rs.add_argument("out", type=Path, help="the planned dataset folder")
    rs.add_argument("--index", type=int, help=index_help("shard"))
    rs.add_argument("--threads", type=int, help=f"Cycles threads (default: "
                                                f"{', '.join(threads_env())}, else the config's)")
    rs.add_argument("--gpus", metavar="I,J,...",
                    help="GPUs to render on, by Cycles' index (default: SCENEGEN_GPUS, else "
                         "every GPU this task sees)")
    rs.add_argument("--keep-frames", action="store_true", help=argparse.SUPPRESS)
    accept_environment_flag(rs)
    st = command(sub, "status", "shards done, running, partial, missing, failed; ETA", status,
                 None, logp)
    st.add_argument("out", type=Path)
    st.add_argument("--json", action="store_true", help="print the status as JSON")
    fz = command(sub, "finalize", "verify every shard, write the final manifest, run QA",
                 finalize, None, logp)
    fz.add_argument("out", type=Path)
    fz.add_argument("--no-qa", action="store_true", help="skip the QA report")
    wait_flag(fz)
    _add_submit(sub, logp)


def _add_submit(sub, logp) -> None:
    from ..pipeline.backends import BACKENDS, flag_help

    sm = command(sub, "submit", f"send a planned build's shards to a backend "
                                f"({', '.join(BACKENDS)})", submit, None, logp)
    sm.add_argument("out", type=Path)
    sm.add_argument("--backend", choices=list(BACKENDS), required=True,
                    help="; ".join(f"{b.name}: {b.about}" for b in BACKENDS.values()))
    sm.add_argument("--retry-failed", action="store_true",
                    help="only the shards missing, partial, failed or corrupt (never a running one)")
    sm.add_argument("--max-parallel", type=int,
                    help=flag_help("max-parallel", "tasks at a time"))
    sm.add_argument("--cpus-per-task", type=int, default=2,
                    help="CPUs per task; Cycles uses as many threads (default 2)")
    sm.add_argument("--gpus-per-task", type=int, default=0, metavar="N",
                    help=flag_help("gpus-per-task", "GPUs per task",
                                   ", for a plan with a GPU render.device (default 0)"))
    sm.add_argument("--time", help=flag_help("time", "time limit per task"))
    sm.add_argument("--scenegen", help="the command tasks run (default: this scenegen, absolute "
                                       "path; set it where nodes see another path)")
    for backend in BACKENDS.values():
        backend.add_arguments(sm)
    sm.add_argument("--dry-run", action="store_true", help="write the script or manifest, submit nothing")
    wait_flag(sm)
