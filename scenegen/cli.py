"""Command line: build, plan / run-shard / status / finalize / submit, models, qa, materials.

`scenegen build`; the cluster steps `plan / run-shard / status / finalize / submit`
(cli_jobs.py); `models ingest / generate / symmetry`; `qa`; `materials preview`.

Exit codes (one place: `main`): 0 done, 1 some scenes, shards or files failed, 2 could not
start. Every `ScenegenError` becomes a one-line message on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import errno
import logging
import sys
from pathlib import Path

from .cli_args import (
    check_models,
    check_out,
    check_workers,
    check_writable,
    config_from,
    dataset_config,
    print_estimate,
    run_options,
)
from .config import PRESETS
from .errors import EXIT_CANNOT_START, EXIT_OK, EXIT_PARTIAL, ScenegenError, UsageError

log = logging.getLogger(__name__)

# what a disk says, and what to do about it (one line, no traceback)
DISK_ERRORS = {errno.ENOSPC: "the disk is full: free space there (or use another --out) and "
                             "re-run the same command, which resumes",
               errno.EDQUOT: "the disk quota is exceeded: free space and re-run the command",
               errno.EROFS: "the file system is read-only: write elsewhere (--out)",
               errno.EACCES: "permission denied: write elsewhere (--out) or fix the permissions"}


def _flags(*add) -> argparse.ArgumentParser:
    """A parent parser holding flags that several commands share (declared once)."""
    p = argparse.ArgumentParser(add_help=False)
    for f in add:
        f(p)
    return p


def _log_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log-level", default="WARNING",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="stderr log level")


def _config_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="TOML config file (see --print-config)")
    p.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override one config field; repeatable")
    p.add_argument("--units", choices=["mm", "cm", "m", "inch"],
                   help="units of files that declare none (default mm)")
    p.add_argument("--labels", type=Path,
                   help="hand symmetry labels JSON for the models folder "
                        "(see manifests/demo_symmetry_labels.json)")


def _dataset_flags(b: argparse.ArgumentParser) -> None:
    """What `build` and `plan` both take: the models, the output and every config option."""
    b.add_argument("--models", type=Path, help="folder of CAD files (default: bundled demo models)")
    b.add_argument("--out", type=Path, default=Path("dataset"), help="output folder")
    b.add_argument("--scenes", type=int, help="number of scenes (default 5000)")
    b.add_argument("--seed", type=int, help="dataset seed (default 0)")
    b.add_argument("--preset", choices=list(PRESETS), help="render preset (default: default)")
    b.add_argument("--shard-size", type=int, help="scenes per shard (default 50)")
    b.add_argument("--print-config", action="store_true", help="print the config and exit")
    b.add_argument("--force", action="store_true",
                   help="rebuild an output folder made with another config")


def _wait_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wait", action="store_true",
                   help="wait for another command writing the folder (default: refused at once, "
                        "naming it)")


def parser() -> argparse.ArgumentParser:
    """Every command; each sets `func` (its handler) and `needs` (the extra it needs)."""
    ap = argparse.ArgumentParser(prog="scenegen", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    parents = {"log": _flags(_log_flag), "config": _flags(_config_flags, _log_flag),
               "dataset": _flags(_dataset_flags, _config_flags, _log_flag)}
    for group in (_dataset_commands, _cluster_commands, _model_commands, _other_commands):
        group(sub, parents)
    return ap


def _command(parent, name: str, help: str, func, needs: str | None, parents) -> argparse.ArgumentParser:
    p = parent.add_parser(name, help=help, parents=list(parents))
    p.set_defaults(func=func, needs=needs, command=p.prog.split(" ", 1)[1])
    return p


def _dataset_commands(sub, parents: dict) -> None:
    """build and plan: every config option."""
    from . import cli_jobs

    b = _command(sub, "build", "build a dataset: catalog, scenes, renders, crops, shards",
                 _build, "build", (parents["dataset"],))
    b.add_argument("--workers", type=int, help="worker processes (default: one per core; with "
                                               "a GPU render.device, one per GPU)")
    b.add_argument("--gpus", metavar="I,J,...",
                   help="GPUs to render on, by Cycles' index (default: all); one worker each")
    b.add_argument("--dry-run", action="store_true", help="catalog and plan only, no rendering")
    b.add_argument("--keep-frames", action="store_true",
                   help="keep each frame's pass EXR under OUT/passes (debugging)")
    b.add_argument("--wait", action="store_true",
                   help="wait for another command writing OUT, and for shards another process "
                        "is building, then build what is left")
    _accept_environment_flag(b)
    pl = _command(sub, "plan", "ingest the catalog and write OUT/plan.json for a cluster run",
                  cli_jobs.plan, "build", (parents["dataset"],))
    pl.add_argument("--workers", type=int, help="ingest processes (default: one per core)")
    _wait_flag(pl)
    _accept_environment_flag(pl)


def _accept_environment_flag(p) -> None:
    p.add_argument("--accept-environment", action="store_true",
                   help="build shards where package versions or CPU kernels differ from the "
                        "plan's (their pixels may differ; each shard records its environment)")


def _cluster_commands(sub, parents: dict) -> None:
    """run-shard, status, finalize, submit."""
    from . import cli_jobs
    from .pipeline.backends import index_help

    logp = (parents["log"],)
    rs = _command(sub, "run-shard", "build one planned shard (a scheduler task)",
                  cli_jobs.run_shard, "build", logp)
    rs.add_argument("out", type=Path, help="the planned dataset folder")
    rs.add_argument("--index", type=int, help=index_help("shard"))
    rs.add_argument("--threads", type=int, help="Cycles threads (default: SCENEGEN_THREADS, "
                                                "SLURM_CPUS_PER_TASK, else the config's)")
    rs.add_argument("--gpus", metavar="I,J,...",
                    help="GPUs to render on, by Cycles' index (default: SCENEGEN_GPUS, else "
                         "every GPU this task sees)")
    rs.add_argument("--keep-frames", action="store_true", help=argparse.SUPPRESS)
    _accept_environment_flag(rs)
    st = _command(sub, "status", "shards done, running, partial, missing, failed; ETA",
                  cli_jobs.status, None, logp)
    st.add_argument("out", type=Path)
    st.add_argument("--json", action="store_true", help="print the status as JSON")
    fz = _command(sub, "finalize", "verify every shard, write the final manifest, run QA",
                  cli_jobs.finalize, None, logp)
    fz.add_argument("out", type=Path)
    fz.add_argument("--no-qa", action="store_true", help="skip the QA report")
    _wait_flag(fz)
    sm = _command(sub, "submit", "send a planned build's shards to SLURM, Kubernetes or a "
                                 "local pool", cli_jobs.submit, None, logp)
    sm.add_argument("out", type=Path)
    from .pipeline.backends import BACKENDS

    sm.add_argument("--backend", choices=list(BACKENDS), required=True,
                    help="; ".join(f"{b.name}: {b.about}" for b in BACKENDS.values()))
    sm.add_argument("--retry-failed", action="store_true",
                    help="only the shards missing, partial, failed or corrupt (never a running one)")
    sm.add_argument("--max-parallel", type=int, help="tasks at a time (SLURM %%M, k8s "
                                                     "parallelism, local workers)")
    sm.add_argument("--cpus-per-task", type=int, default=2,
                    help="CPUs per task; Cycles uses as many threads (default 2)")
    sm.add_argument("--gpus-per-task", type=int, default=0, metavar="N",
                    help="GPUs per task (slurm: --gpus-per-task, k8s: the device's GPU "
                         "limit), for a plan with a GPU render.device (default 0)")
    sm.add_argument("--time", help="time limit per task (slurm: --time, default 04:00:00; k8s: "
                                   "each pod's deadline, default the shard time limit + 5 min)")
    sm.add_argument("--scenegen", help="the command tasks run (default: this scenegen, absolute "
                                       "path; set it where nodes see another path)")
    for backend in BACKENDS.values():
        backend.add_arguments(sm)
    sm.add_argument("--dry-run", action="store_true", help="write the script or manifest, submit nothing")
    _wait_flag(sm)


def _model_commands(sub, parents: dict) -> None:
    """models ingest / generate / preview / symmetry."""
    from .pipeline.backends import BACKENDS, index_help

    m = sub.add_parser("models", help="model catalog")
    msub = m.add_subparsers(dest="models_cmd", required=True)
    ing = _command(msub, "ingest", "ingest a folder of CAD files into a catalog", _ingest,
                   "build", (parents["config"],))
    ing.add_argument("dir", type=Path)
    ing.add_argument("--out", type=Path, required=True, help="catalog folder")
    ing.add_argument("--workers", type=int, help="processes (default: one per core)")
    _wait_flag(ing)
    ing.add_argument("--backend", choices=list(BACKENDS),
                     help="read the files as an array of chunk tasks on a scheduler (the merge: "
                          "this command again without --backend once they are done)")
    ing.add_argument("--chunk-size", type=int,
                     help="files a chunk task reads (default 200, about 2.6 min of one core)")
    ing.add_argument("--max-parallel", type=int, help="chunk tasks at a time")
    ing.add_argument("--cpus-per-task", type=int, default=2, help="CPUs (reader processes) per "
                                                                  "chunk task (default 2)")
    ing.add_argument("--time", help="time limit per chunk task (default 04:00:00)")
    ing.add_argument("--scenegen", help="the command tasks run (default: this scenegen)")
    for backend in BACKENDS.values():  # each scheduler's own flags, as on `submit`
        backend.add_arguments(ing)
    ing.add_argument("--dry-run", action="store_true",
                     help="with --backend: write the chunk plan, print the script or manifest, "
                          "submit nothing")
    chk = _command(msub, "ingest-chunk", "read one chunk of an ingest plan (a scheduler task "
                   "of `models ingest --backend`)", _ingest_chunk, "build", (parents["log"],))
    chk.add_argument("out", type=Path, help="the catalog (or dataset) folder")
    chk.add_argument("--index", type=int, help=index_help("chunk"))
    chk.add_argument("--workers", type=int, help="reader processes (default: one per core)")
    gen = _command(msub, "generate", "write a procedural hardware catalog with labels",
                   _generate, "build", (parents["log"],))
    gen.add_argument("--count", type=int, default=100, help="number of parts (default 100)")
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", type=Path, required=True, help="folder for the parts and labels")
    gen.add_argument("--threads", action="store_true",
                     help="helical threads on bolts and screws (breaks their axial symmetry)")
    gen.add_argument("--formats", default="stl",
                     help="comma-separated file formats, used in turn (stl,ply,obj,off,glb)")
    gen.add_argument("--random-orientation", action="store_true",
                     help="write each part turned by a random rotation")
    gen.add_argument("--families", help="comma-separated families (default: all)")
    pv = _command(msub, "preview", "render a sheet of one generated part per family",
                  _models_preview, "build", (parents["log"],))
    pv.add_argument("--out", type=Path, default=Path("families_sheet.png"))
    pv.add_argument("--size", type=int, default=176, help="tile size in pixels")
    pv.add_argument("--spp", type=int, default=8, help="Cycles samples per pixel")
    pv.add_argument("--seed", type=int, default=0, help="models generate --seed of the parts")
    sym = _command(msub, "symmetry", "estimate (and evaluate) the symmetry of a catalog",
                   _symmetry, "build", (parents["config"],))
    sym.add_argument("catalog_dir", type=Path)
    sym.add_argument("--eval", type=Path, metavar="LABELS",
                     help="labels JSON to score the estimates against (precision/recall/F1)")
    sym.add_argument("--json", type=Path, help="write the table and scores to this file")


def _other_commands(sub, parents: dict) -> None:
    """export bop, qa, materials preview."""
    logp = (parents["log"],)
    ex = sub.add_parser("export", help="a built dataset in another format")
    exsub = ex.add_subparsers(dest="export_cmd", required=True)
    eb = _command(exsub, "bop", "write a BOP dataset (needs a build with output.frames = true)",
                  _export_bop, "build", logp)
    eb.add_argument("dataset", type=Path, help="a dataset folder built with whole frames")
    eb.add_argument("dest", type=Path, help="the BOP dataset folder to write (resumable)")
    eb.add_argument("--rgb", choices=["png", "jpg"], default="jpg",
                    help="rgb/ images as JPEG (quality 95, default: what BOP's train_pbr "
                         "holds and the toolkit reads) or PNG (lossless)")
    eb.add_argument("--force", action="store_true",
                    help="replace a DEST that holds another dataset's export")
    eb.add_argument("--complete-only", action="store_true",
                    help="export the shards that are complete and leave out the stale, "
                         "corrupt and unfinished ones (the export record lists them)")
    _wait_flag(eb)
    eh = _command(exsub, "hf", "write a Hugging Face dataset folder: the crops by split "
                  "(by model), PNG images, a dataset card (README.md) that load_dataset reads",
                  _export_hf, "build", logp)
    eh.add_argument("dataset", type=Path, help="a built dataset folder (every shard complete)")
    eh.add_argument("dest", type=Path, help="the folder to write (whole or absent)")
    eh.add_argument("--split-file", type=Path,
                    help='JSON {"train": [...], "val": [...], "test": [...]} of model ids or '
                         "source paths (default: seeded by model id, 80 / 10 / 10 %%)")
    eh.add_argument("--split-seed", type=int, default=0, help="the seeded split's seed (default 0)")
    eh.add_argument("--license", default="other",
                    help="the card's licence id, e.g. cc-by-4.0 (the CAD models' licences decide "
                         "it; default other)")
    eh.add_argument("--citation", type=Path, help="a BibTeX file for the card's citation")
    eh.add_argument("--force", action="store_true",
                    help="replace a DEST that holds an earlier export (of any dataset)")
    eh.add_argument("--complete-only", action="store_true",
                    help="export the shards that are complete and leave out the stale, "
                         "corrupt and unfinished ones (the export record lists them)")
    _wait_flag(eh)
    ev = _command(exsub, "bop-eval", "score BOP results files against a BOP export with the "
                  "BOP toolkit's own scripts (VSD, MSSD, MSPD: eval_bop19_pose.py's scores)",
                  _export_bop_eval, "build", logp)
    ev.add_argument("dest", type=Path, help="a `scenegen export bop` folder")
    ev.add_argument("results", type=Path, nargs="+",
                    help="BOP results files (METHOD_DEST-train[-pbr].csv, as the toolkit names "
                         "them; DEST is the export folder's name)")
    ev.add_argument("--python", required=True,
                    help="a Python with the toolkit installed editable (pip install -e "
                         "bop_toolkit/), at commit cea62d6 or later")
    ev.add_argument("--eval-dir", type=Path,
                    help="where the errors and scores go (default DEST/../bop_eval)")
    ev.add_argument("--errors", default="vsd,mssd,mspd",
                    help="comma-separated, of vsd, mssd, mspd (default all three)")
    ev.add_argument("--workers", type=int, default=1, help="the toolkit's --num_workers")
    ev.add_argument("--renderer", default="vispy",
                    help="the toolkit's VSD renderer: vispy (default), cpp or python")
    cv = _command(sub, "convert", "rewrite a built dataset's images (crops, frames, depth "
                  "views) as PNG in the Hugging Face Image layout, or back to SGA1, without "
                  "rendering: verified, atomic, resumable", _convert, "build", logp)
    cv.add_argument("out", type=Path, help="a built dataset folder (every shard complete)")
    cv.add_argument("--images", choices=["png", "sga1"], required=True,
                    help="png: what `datasets` and any Parquet viewer show as images; sga1: "
                         "the default, fastest to read")
    _wait_flag(cv)
    q = _command(sub, "qa", "dataset QA report: OUT/qa/report.html and qa.json", _qa, "qa", logp)
    q.add_argument("out", type=Path, help="a dataset folder (scenegen build --out)")
    q.add_argument("--sample", type=int, default=300,
                   help="rows decoded and reprojected for the expensive checks (default 300)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--out", type=Path, dest="report_dir",
                   help="folder for report.html and qa.json (default OUT/qa)")
    mat = sub.add_parser("materials", help="material library")
    matsub = mat.add_subparsers(dest="materials_cmd", required=True)
    prev = _command(matsub, "preview", "render a swatch sheet of every material", _preview,
                    "build", logp)
    prev.add_argument("--out", type=Path, default=Path("materials_sheet.png"))
    prev.add_argument("--size", type=int, default=96, help="swatch size in pixels")
    prev.add_argument("--spp", type=int, default=8, help="Cycles samples per pixel")


def main(argv: list[str] | None = None) -> int:
    """Parse, check the extra the command needs, run it; every way it ends is one exit code
    and, on error, one line on stderr: ScenegenError (1 or 2), a disk that is full or
    read-only (2), SIGTERM / SIGINT (143 / 130, after a clean stop)."""
    from .extras import require
    from .logs import configure
    from .stopping import Stopped, deferred, run_temp_dir, stop_on_signals

    try:
        with stop_on_signals():  # from the first step: a SIGINT at any moment is 130
            args = parser().parse_args(argv)
            configure(args.log_level)
            if args.needs:
                require(args.needs, args.command)
            if args.needs != "build":
                return args.func(args)
            with deferred():  # trimesh's optional imports catch (and would swallow) anything
                import trimesh  # noqa: F401  (raised on leaving `deferred`)
            with run_temp_dir():  # Blender's and the workers' temporaries, removed at the end
                return args.func(args)
    except ScenegenError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Stopped as stop:
        stop.detail = stop.detail or "nothing was lost; re-run the same command to resume"
        print(stop, file=sys.stderr)
        return stop.exit_code
    except BrokenPipeError:  # `scenegen status OUT | head`: the reader has gone, so be quiet
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        if exc.errno not in DISK_ERRORS:
            raise
        print(f"error: {exc.filename or 'a file'}: {exc.strerror}; "
              f"{DISK_ERRORS[exc.errno]}", file=sys.stderr)
        # a full disk stopped a run part way (it resumes); a read-only one stops it starting
        return EXIT_PARTIAL if exc.errno in (errno.ENOSPC, errno.EDQUOT) else EXIT_CANNOT_START


def _decided_by(res: dict) -> str:
    """What decided an estimate, per symmetry-frame axis: the outlier fraction and the
    farthest move at the order found (or at the half turn when none was), and for a round
    axis at the test angles: the numbers the rule compares with its limits."""
    import json

    rec = res.get("residuals") or {}
    rec = json.loads(rec) if isinstance(rec, str) else rec
    parts = []
    for ax, r in rec.get("axes", {}).items():
        if "outliers" in r:
            parts.append(f"{ax}: {r['outliers']:.2%} of the surface off, farthest "
                         f"{r.get('move', 0):.2%} of the diameter at the order found, "
                         f"{r.get('outliers_next', 0):.2%} off one order up")
        else:
            parts.append(f"{ax}: {r.get('outliers_half_turn', 0):.2%} off at the half turn, "
                         f"round test {r.get('inf_outliers_max', 0):.2%} off / farthest "
                         f"{r.get('inf_move_max', 0):.2%}")
    limits = (f"limits: {rec.get('outlier_fraction', 0):.2%} off beyond "
              f"{rec.get('tolerance', 0):.2%}, farthest {rec.get('outlier_max_move', 0):.2%}")
    return "; ".join(parts + [limits])


def _export_bop_eval(args) -> int:
    from .export import bop_eval

    scores = bop_eval.evaluate(args.dest, args.results, args.python, eval_dir=args.eval_dir,
                               errors=tuple(e.strip() for e in args.errors.split(",") if e),
                               workers=args.workers, renderer=args.renderer)
    bop_eval.main_print(scores)
    return 0


def _export_bop(args) -> int:
    from .export.bop import export_bop
    from .export.bop_params import registration_lines
    from .pipeline.plan import read_plan

    check_writable(args.dest.parent, "give a DEST in a folder you can write")
    counts = export_bop(args.dataset, args.dest, rgb_format=args.rgb, force=args.force,
                        complete_only=args.complete_only, wait=args.wait)
    removed = f", {counts['removed']} removed (no longer in the dataset)" if counts["removed"] else ""
    for line in counts.get("left_out", [])[:20]:
        print(f"  left out (--complete-only): {line}", file=sys.stderr)
    print(f"BOP dataset: {args.dest} ({counts['scenes']} scenes written, {counts['skipped']} "
          f"already there{removed}; {counts['images']} images, {counts['gt']} object instances; "
          f"{counts['targets']} test targets)")
    print(f"to register it with the BOP toolkit, add these two lines at the end of "
          f"bop_toolkit_lib/dataset_params.py (dataset name {args.dest.resolve().name!r}, "
          f"split train, split type pbr; {counts['params'].name} says more):")
    for line in registration_lines(args.dest):
        print("    " + line)
    policy = read_plan(args.dataset)["config"]["catalog"]["scale_policy"]
    if policy != "none":
        print(f"note: catalog.scale_policy = {policy}: the models were scaled (fit: to a 20 cm "
              f"diagonal), so sizes and translations are not the CAD's own; build with "
              f"--set catalog.scale_policy=none for metric size")
    return EXIT_OK


def _preview(args) -> int:
    from .render.preview import preview_sheet

    check_writable(args.out.parent, "give a writable --out")
    path = preview_sheet(args.out, size=args.size, spp=args.spp)
    print(f"material sheet: {path}")
    return EXIT_OK


def _models_preview(args) -> int:
    from .render.preview import families_sheet

    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: a seed is a whole number >= 0")
    check_writable(args.out.parent, "give a writable --out")
    path = families_sheet(args.out, size=args.size, spp=args.spp, seed=args.seed)
    print(f"families sheet: {path}")
    return EXIT_OK


def _ingest(args) -> int:
    from . import catalog

    cfg = config_from(args)
    check_workers(args)
    check_models(args.dir, "models folder")
    check_out(args.out)
    from .store import locks, paths

    if args.backend is not None:
        return _ingest_on_backend(args, cfg)
    with locks.hold(args.out, "scenegen models ingest", wait=args.wait):
        res = catalog.ingest(args.dir, args.out, cfg.catalog, labels=args.labels,
                             workers=args.workers)
        if (args.out / paths.PLAN).exists():  # a dataset's catalog: its manifest says so
            from .pipeline.plan import manifest_from, read_plan
            from .store.manifest import write_manifest

            write_manifest(args.out, manifest_from(args.out, read_plan(args.out)))
            print(f"{args.out} is a dataset: the shards that drew a changed model are stale "
                  f"now (scenegen status {args.out}); re-run its build command to rebuild them",
                  file=sys.stderr)
    print(res.summary())
    print(f"records: {args.out / 'models.parquet'}")
    if res.rejected:
        print(f"{len(res.rejected)} of {len(res.records)} files rejected (listed above)",
              file=sys.stderr)
    return EXIT_OK if res.ok and not res.rejected else EXIT_PARTIAL


def _ingest_on_backend(args, cfg) -> int:
    from .pipeline import chunks
    from .pipeline.ingest_jobs import submit_ingest
    from .pipeline.submit import check_task_options
    from .store import locks, paths

    check_task_options(args)
    if args.chunk_size is None:
        args.chunk_size = chunks.CHUNK_SIZE
    with locks.hold(args.out, "scenegen models ingest --backend", wait=args.wait):
        plan = chunks.write_chunk_plan(args.dir, args.out, cfg, args.labels, args.chunk_size)
    files = sum(map(len, plan["chunks"]))
    print(f"ingest plan: {paths.ingest_plan_path(args.out)}: {plan['files']} files, "
          f"{plan['cached']} in the cache already, {files} to read in {len(plan['chunks'])} "
          f"chunk(s)")
    if not files:
        from .store.ingest_plan import merge_command

        print(f"nothing to read: the merge is next: {merge_command(plan, args.out)}")
        return EXIT_OK
    return submit_ingest(args.out, plan, args)


def _ingest_chunk(args) -> int:
    from .pipeline import chunks
    from .pipeline.backends import task_index, task_threads

    index = args.index if args.index is not None else task_index(what="chunk")
    args.workers = args.workers or task_threads()
    from .pipeline.ingest_jobs import print_skipped

    rec = chunks.run_chunk(args.out, index, workers=args.workers)
    if rec["status"] == "busy":
        print(f"chunk {index}: another process runs it; left to it")
        return EXIT_OK
    skipped = print_skipped(index, rec)
    print(f"chunk {index}: {rec['read']} of {rec['files']} files read "
          f"({rec['files'] - rec['read'] - len(skipped)} cached already, {len(skipped)} skipped), "
          f"{rec['usable']} usable, {rec['seconds']} s")
    return EXIT_PARTIAL if skipped else EXIT_OK


def _export_hf(args) -> int:
    from .export.hf import export_hf, read_citation

    citation = read_citation(args.citation) if args.citation else None
    check_writable(args.dest.parent, "give a DEST in a folder you can write")
    rep = export_hf(args.dataset, args.dest, split_file=args.split_file,
                    split_seed=args.split_seed, license=args.license, citation=citation,
                    force=args.force, wait=args.wait, complete_only=args.complete_only)
    for line in rep.left_out[:20]:
        print(f"  left out (--complete-only): {line}", file=sys.stderr)
    counts = ", ".join(f"{s} {n} crops of {rep.models[s]} models" for s, n in rep.rows.items())
    print(f"Hugging Face dataset: {args.dest} ({counts}; {rep.files} files, "
          f"{rep.bytes / 1e6:.1f} MB); load it with datasets.load_dataset({str(args.dest)!r}), "
          f"or upload it: huggingface-cli upload NAME {args.dest} --repo-type dataset")
    return EXIT_OK


def _convert(args) -> int:
    from .pipeline.convert import convert
    from .pipeline.plan import read_plan

    read_plan(args.out)  # a folder that is no planned build: one line, nothing created
    check_writable(args.out, "convert rewrites the dataset in place: run it where it is writable")
    rep = convert(args.out, args.images, progress=True, wait=args.wait)
    if not rep.shards and not rep.views:
        print(f"{args.out}: already output.images = {args.images} ({rep.shards_before} shards); "
              f"nothing to do")
        return EXIT_OK
    ratio = f" ({rep.bytes_after / rep.bytes_before:.2f}x)" if rep.bytes_before else ""
    print(f"{args.out}: output.images = {args.images}: {rep.shards} shards and {rep.views} depth "
          f"views files converted ({rep.shards_before} already converted), "
          f"{rep.bytes_before / 1e6:.1f} MB -> {rep.bytes_after / 1e6:.1f} MB{ratio}, "
          f"{rep.seconds:.1f} s; every image read back equal")
    return EXIT_OK


def _qa(args) -> int:
    from .qa.report import run_qa
    from .store import paths

    if not (args.out / paths.MANIFEST).exists():
        raise UsageError(f"{args.out}: no manifest.json; is this a scenegen build output?")
    if args.sample < 1:
        raise UsageError(f"--sample {args.sample}: the rows to check are at least 1")
    report_dir = args.report_dir or args.out / "qa"
    check_writable(report_dir, f"write the report elsewhere: scenegen qa {args.out} --out DIR")
    path, doc, ok = run_qa(args.out, sample_size=args.sample, seed=args.seed,
                           report_dir=report_dir)
    for c in doc["checks"]:
        print(f"  {'pass' if c['passed'] else 'FAIL'}  {c['name']}: {c['detail']}")
    if doc["missing"]:
        print(f"  partial: {doc['missing']}")
    print(f"QA report: {path} ({doc['seconds']} s); figures and checks: {path.parent / 'qa.json'}")
    return EXIT_OK if ok else EXIT_PARTIAL


def _generate(args) -> int:
    from .catalog.generate import generate

    path = generate(args.count, args.seed, args.out, threads=args.threads,
                    formats=tuple(f.strip() for f in args.formats.split(",") if f.strip()),
                    random_orientation=args.random_orientation,
                    families=args.families.split(",") if args.families else None)
    print(f"{args.count} parts in {args.out}; labels: {path}")
    print(f"next: scenegen build --models {args.out} --labels {path} --out DATASET")
    return EXIT_OK


def _symmetry(args) -> int:
    import json

    from .catalog import estimate_catalog, load_labels
    from .catalog.symmetry import evaluate, score_lines
    from .errors import ModelLoadError
    from .store import paths

    cfg = config_from(args)
    if not (args.catalog_dir / paths.MODELS).exists():
        raise ModelLoadError(args.catalog_dir, "not a catalog (no models.parquet); run "
                             "`scenegen models ingest DIR --out CATALOG_DIR` first")
    table = estimate_catalog(args.catalog_dir, cfg.catalog)
    print(f"{'model':<40} {'used':<14} {'estimated':<14} source")
    for src, (rec, res) in table.items():
        mark = "" if res["orders"] == rec.sym_orders else "  <- differs"
        print(f"{src[:40]:<40} {str(rec.sym_orders):<14} {str(res['orders']):<14} "
              f"{rec.sym_source}{mark}")
    secs = sorted(res["seconds"] for _, res in table.values() if "seconds" in res)
    doc = {"models": {src: {"orders_used": rec.sym_orders, "orders_estimated": res["orders"],
                            "sym_source": rec.sym_source, "note": res["note"]}
                      for src, (rec, res) in table.items()}}
    if secs:
        print(f"median estimate time {secs[len(secs) // 2]:.2f} s per model")
    if args.eval is not None:
        truth = {k: v["sym_orders"] for k, v in load_labels(args.eval).items() if "sym_orders" in v}
        from .posemath.symmetry import orders_to_ints

        truth = {k: orders_to_ints(v) for k, v in truth.items()}
        score = evaluate({src: res["orders"] for src, (_, res) in table.items()}, truth)
        doc["eval"] = score
        print(f"\nagainst {args.eval}: " + "\n".join(score_lines(
            score, about=lambda src: _decided_by(table[src][1]))))
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return EXIT_OK


def _build(args) -> int:
    from .pipeline import build

    cfg = dataset_config(args)
    if cfg is None:
        return EXIT_OK
    rep = build(cfg, args.out, models_dir=args.models, labels_path=args.labels,
                workers=args.workers, force=args.force, dry_run=args.dry_run,
                run=run_options(args), wait=args.wait)
    what = "planned (dry run)" if args.dry_run else "built"
    stale = (f" ({rep.shards_stale} of them stale: built from another config or catalog)"
             if rep.shards_stale else "")
    print(f"{what}: {rep.shards_built} shards built{stale}, {rep.shards_skipped} already complete, "
          f"{rep.shards_failed} failed; {rep.samples} samples; {rep.scenes_failed} scenes "
          f"failed; {rep.seconds:.1f} s")
    if args.dry_run:
        print_estimate(cfg, rep.scenes_to_do, args.workers)
    if rep.shards_busy:
        print(f"{rep.shards_busy} shard(s) are being built by another process"
              + ("; nothing is complete yet" if not rep.shards_skipped + rep.shards_built else
                 "; the dataset is not complete until they finish")
              + f" (scenegen status {args.out}; or re-run with --wait)", file=sys.stderr)
    for f in rep.failures[:20]:
        print(f"  failed: {f}")
    if rep.models_rejected:
        print(f"{len(rep.models_rejected)} model file(s) rejected, the dataset has none of them:",
              file=sys.stderr)
        for r in rep.models_rejected[:20]:
            print(f"  rejected: {r}", file=sys.stderr)
    if rep.models_without_samples:
        print(f"{len(rep.models_without_samples)} model(s) gave no samples:", file=sys.stderr)
        for r in rep.models_without_samples[:20]:
            print(f"  no samples: {r}", file=sys.stderr)
    if rep.shards_built and rep.samples == 0:
        print("error: the build produced no samples: every object view was below "
              "crops.min_visib_fract / crops.min_px_visib, or every scene failed",
              file=sys.stderr)
    if not args.dry_run:  # a dry run made no folder
        print(f"dataset: {rep.out.resolve()}  (manifest.json, crops/, scenes/, models.parquet, "
              f"views.parquet, depth_views/, logs/)")
    return EXIT_OK if rep.ok else EXIT_PARTIAL


if __name__ == "__main__":
    sys.exit(main())
