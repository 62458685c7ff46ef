"""`scenegen models ingest / ingest-chunk / generate / preview / symmetry`: the catalog."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..errors import EXIT_OK, EXIT_PARTIAL, UsageError
from .args import (
    check_models,
    check_out,
    check_workers,
    check_writable,
    config_from,
)
from .parser import command, wait_flag


def _ingest(args) -> int:
    from .. import catalog

    cfg = config_from(args)
    check_workers(args)
    check_models(args.dir, "models folder")
    check_out(args.out)
    from ..store import locks, paths

    if args.backend is not None:
        return _ingest_on_backend(args, cfg)
    with locks.hold(args.out, "scenegen models ingest", wait=args.wait):
        res = catalog.ingest(args.dir, args.out, cfg.catalog, labels=args.labels,
                             workers=args.workers)
        if (args.out / paths.PLAN).exists():  # a dataset's catalog: its plan records the
            _record_catalog(args.out)  # files this wrote, its manifest the stale shards
            print(f"{args.out} is a dataset: the shards that drew a changed model are stale "
                  f"now (scenegen status {args.out}); re-run its build command to rebuild them",
                  file=sys.stderr)
    print(res.summary())
    print(f"records: {args.out / 'models.parquet'}")
    if res.rejected:
        print(f"{len(res.rejected)} of {len(res.records)} files rejected (listed above)",
              file=sys.stderr)
    return EXIT_OK if res.ok and not res.rejected else EXIT_PARTIAL


def _record_catalog(out: Path) -> None:
    """A dataset's plan and manifest once `models ingest` wrote its catalog again: the
    plan's record of the files the ingest wrote (models.parquet, models_info.json) taken
    anew, every other file's kept (store/assets.py)."""
    from ..pipeline.plan import manifest_from, read_plan, recorded_assets
    from ..store import assets, paths
    from ..store.manifest import atomic_write_text, write_manifest

    plan = read_plan(out)
    plan["assets"] = {**recorded_assets(out, plan),
                      **assets.record(out, only=(paths.MODELS, assets.MODELS_INFO))}
    atomic_write_text(out / paths.PLAN, json.dumps(plan, indent=1, sort_keys=True))
    write_manifest(out, manifest_from(out, plan))


def _ingest_on_backend(args, cfg) -> int:
    from ..pipeline.jobs import chunks
    from ..pipeline.jobs.ingest import submit_ingest
    from ..pipeline.jobs.submit import check_task_options
    from ..store import locks, paths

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
        from ..store.ingest_plan import merge_command

        print(f"nothing to read: the merge is next: {merge_command(plan, args.out)}")
        return EXIT_OK
    return submit_ingest(args.out, plan, args)


def _ingest_chunk(args) -> int:
    from ..pipeline.backends import task_index, task_threads
    from ..pipeline.jobs import chunks

    index = args.index if args.index is not None else task_index(what="chunk")
    args.workers = args.workers or task_threads()
    from ..pipeline.jobs.ingest import print_skipped

    rec = chunks.run_chunk(args.out, index, workers=args.workers)
    if rec["status"] == "busy":
        print(f"chunk {index}: another process runs it; left to it")
        return EXIT_OK
    skipped = print_skipped(index, rec)
    print(f"chunk {index}: {rec['read']} of {rec['files']} files read "
          f"({rec['files'] - rec['read'] - len(skipped)} cached already, {len(skipped)} skipped), "
          f"{rec['usable']} usable, {rec['seconds']} s")
    return EXIT_PARTIAL if skipped else EXIT_OK


def _generate(args) -> int:
    from ..catalog.generate import generate

    path = generate(args.count, args.seed, args.out, threads=args.threads,
                    formats=tuple(f.strip() for f in args.formats.split(",") if f.strip()),
                    random_orientation=args.random_orientation,
                    families=args.families.split(",") if args.families else None)
    print(f"{args.count} parts in {args.out}; labels: {path}")
    print(f"next: scenegen build --models {args.out} --labels {path} --out DATASET")
    return EXIT_OK


def _models_preview(args) -> int:
    from ..render.preview import families_sheet

    if args.seed < 0:
        raise UsageError(f"--seed {args.seed}: a seed is a whole number >= 0")
    check_writable(args.out.parent, "give a writable --out")
    path = families_sheet(args.out, size=args.size, spp=args.spp, seed=args.seed)
    print(f"families sheet: {path}")
    return EXIT_OK


def _symmetry(args) -> int:

    from ..catalog import estimate_catalog, load_labels
    from ..catalog.symmetry import evaluate, score_lines
    from ..errors import ModelLoadError
    from ..store import paths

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
        from ..posemath.symmetry import orders_to_ints

        truth = {k: orders_to_ints(v) for k, v in truth.items()}
        score = evaluate({src: res["orders"] for src, (_, res) in table.items()}, truth)
        doc["eval"] = score
        print(f"\nagainst {args.eval}: " + "\n".join(score_lines(
            score, about=lambda src: _decided_by(table[src][1]))))
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return EXIT_OK


def _decided_by(res: dict) -> str:
    """What decided an estimate, per symmetry-frame axis: the outlier fraction and the
    farthest move at the order found (or at the half turn when none was), and for a round
    axis at the test angles: the numbers the rule compares with its limits."""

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


def add(sub, parents: dict) -> None:
    """models ingest / ingest-chunk / generate / preview / symmetry."""
    m = sub.add_parser("models", help="model catalog")
    msub = m.add_subparsers(dest="models_cmd", required=True)
    _add_ingest(msub, parents)
    _add_generate(msub, parents)
    sym = command(msub, "symmetry", "estimate (and evaluate) the symmetry of a catalog",
                  _symmetry, "build", (parents["config"],))
    sym.add_argument("catalog_dir", type=Path)
    sym.add_argument("--eval", type=Path, metavar="LABELS",
                     help="labels JSON to score the estimates against (precision/recall/F1)")
    sym.add_argument("--json", type=Path, help="write the table and scores to this file")


def _add_ingest(msub, parents: dict) -> None:
    from ..pipeline.backends import BACKENDS, index_help

    ing = command(msub, "ingest", "ingest a folder of CAD files into a catalog", _ingest,
                  "build", (parents["config"],))
    ing.add_argument("dir", type=Path)
    ing.add_argument("--out", type=Path, required=True, help="catalog folder")
    ing.add_argument("--workers", type=int, help="processes (default: one per core)")
    wait_flag(ing)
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
    chk = command(msub, "ingest-chunk", "read one chunk of an ingest plan (a scheduler task "
                  "of `models ingest --backend`)", _ingest_chunk, "build", (parents["log"],))
    chk.add_argument("out", type=Path, help="the catalog (or dataset) folder")
    chk.add_argument("--index", type=int, help=index_help("chunk"))
    chk.add_argument("--workers", type=int, help="reader processes (default: one per core)")


def _add_generate(msub, parents: dict) -> None:
    gen = command(msub, "generate", "write a procedural hardware catalog with labels",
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
    pv = command(msub, "preview", "render a sheet of one generated part per family",
                 _models_preview, "build", (parents["log"],))
    pv.add_argument("--out", type=Path, default=Path("families_sheet.png"))
    pv.add_argument("--size", type=int, default=176, help="tile size in pixels")
    pv.add_argument("--spp", type=int, default=8, help="Cycles samples per pixel")
    pv.add_argument("--seed", type=int, default=0, help="models generate --seed of the parts")
