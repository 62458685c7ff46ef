"""Command line: build, plan / run-shard / status / finalize / submit, models, qa, materials.

`scenegen build`; the cluster steps `plan / run-shard / status / finalize / submit`
(cli_jobs.py); `models ingest / generate / symmetry`; `qa`; `materials preview`.

Exit codes (one place: `main`): 0 done, 1 some scenes, shards or files failed, 2 could not
start. Every `ScenegenError` becomes a one-line message on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from .config import PRESETS, Config
from .errors import EXIT_CANNOT_START, EXIT_OK, EXIT_PARTIAL, ScenegenError, UsageError

log = logging.getLogger(__name__)


def _config_from(args) -> Config:
    cfg = Config.load(args.config) if getattr(args, "config", None) else Config()
    cfg.apply_overrides(getattr(args, "set", None) or [])
    for flag, key in (("scenes", "dataset.scenes"), ("seed", "dataset.seed"),
                      ("shard_size", "dataset.shard_size"), ("preset", "render.preset"),
                      ("units", "catalog.units")):
        value = getattr(args, flag, None)
        if value is not None:
            cfg.set(key, value, source=f"--{flag.replace('_', '-')}")
    return cfg.validate()


def _check_workers(args) -> None:
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")


def _check_out(path: Path, flag: str = "--out") -> None:
    """OUT must be a folder or creatable as one; nothing is written here."""
    import os

    if path.exists() and not path.is_dir():
        raise UsageError(f"{flag} {path}: exists and is not a folder; give a folder path")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: {parent} is not a folder, so it cannot be created")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: {parent} is not writable")


def _check_models(path: Path, flag: str) -> None:
    """A readable folder holding at least one file the catalog can read."""
    import os

    from .catalog import cad, discover

    if not path.is_dir():
        raise UsageError(f"{flag} {path}: no such folder")
    if not os.access(path, os.R_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: folder is not readable")
    if not any(p is not None and cad.format_of(p) for _, p, _ in discover(path)):
        raise UsageError(f"{flag} {path}: no CAD or mesh file in it (readable: "
                         f"{', '.join(sorted(cad.FORMATS))})")


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="TOML config file (see --print-config)")
    p.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override one config field; repeatable")
    p.add_argument("--units", choices=["mm", "cm", "m", "inch"],
                   help="units of files that declare none (default mm)")
    p.add_argument("--labels", type=Path,
                   help="hand symmetry labels JSON for the models folder "
                        "(see manifests/demo_symmetry_labels.json)")
    p.add_argument("--manifest", type=Path, dest="labels", help=argparse.SUPPRESS)  # old name
    p.add_argument("--log-level", default="WARNING",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="stderr log level")


def _dataset_args(b: argparse.ArgumentParser) -> None:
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


def parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="scenegen", description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="cmd", required=True)

    b = sub.add_parser("build", help="build a dataset: catalog, scenes, renders, crops, shards")
    _dataset_args(b)
    b.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    b.add_argument("--dry-run", action="store_true", help="catalog and plan only, no rendering")
    b.add_argument("--keep-frames", action="store_true",
                   help="keep each frame's pass EXR under OUT/frames (debugging)")
    _common(b)

    pl = sub.add_parser("plan", help="ingest the catalog and write OUT/plan.json for a cluster run")
    _dataset_args(pl)
    pl.add_argument("--workers", type=int, help="ingest processes (default: one per core)")
    _common(pl)

    rs = sub.add_parser("run-shard", help="build one planned shard (a scheduler task)")
    rs.add_argument("out", type=Path, help="the planned dataset folder")
    rs.add_argument("--index", type=int, help="shard index (default: SLURM_ARRAY_TASK_ID or "
                                              "JOB_COMPLETION_INDEX)")
    rs.add_argument("--threads", type=int, help="Cycles threads (default: SCENEGEN_THREADS, "
                                                "SLURM_CPUS_PER_TASK, else the config's)")
    rs.add_argument("--keep-frames", action="store_true", help=argparse.SUPPRESS)
    rs.add_argument("--log-level", default="WARNING",
                    choices=["DEBUG", "INFO", "WARNING", "ERROR"])

    st = sub.add_parser("status", help="shards done, running, partial, missing, failed; ETA")
    st.add_argument("out", type=Path)
    st.add_argument("--json", action="store_true", help="print the status as JSON")
    st.add_argument("--log-level", default="WARNING",
                    choices=["DEBUG", "INFO", "WARNING", "ERROR"])

    fz = sub.add_parser("finalize", help="verify every shard, write the final manifest, run QA")
    fz.add_argument("out", type=Path)
    fz.add_argument("--no-qa", action="store_true", help="skip the QA report")
    fz.add_argument("--log-level", default="WARNING",
                    choices=["DEBUG", "INFO", "WARNING", "ERROR"])

    sm = sub.add_parser("submit", help="send a planned build's shards to SLURM, Kubernetes or "
                                       "a local pool")
    sm.add_argument("out", type=Path)
    sm.add_argument("--backend", choices=["slurm", "k8s", "local"], required=True)
    sm.add_argument("--retry-failed", action="store_true",
                    help="only the shards missing, partial or failed (never a running one)")
    sm.add_argument("--max-parallel", type=int, help="tasks at a time (SLURM %%M, k8s "
                                                     "parallelism, local workers)")
    sm.add_argument("--cpus-per-task", type=int, default=2,
                    help="CPUs per task; Cycles uses as many threads (default 2)")
    sm.add_argument("--partition", help="SLURM partition")
    sm.add_argument("--time", default="04:00:00", help="SLURM time limit per task (default 04:00:00)")
    sm.add_argument("--sbatch-arg", action="append", metavar="ARG",
                    help="an extra #SBATCH line, e.g. --sbatch-arg=--account=abc; repeatable")
    sm.add_argument("--template", type=Path, help="an edited copy of render_jobs/slurm_array.sbatch")
    sm.add_argument("--scenegen", help="the command tasks run (default: this scenegen, absolute "
                                       "path; set it where nodes see another path)")
    sm.add_argument("--image", help="k8s: container image with scenegen installed")
    sm.add_argument("--pvc", help="k8s: PersistentVolumeClaim holding OUT (mounted at OUT's path)")
    sm.add_argument("--memory", default="8Gi", help="k8s: memory per pod (default 8Gi)")
    sm.add_argument("--dry-run", action="store_true", help="write the script or manifest, submit nothing")
    sm.add_argument("--log-level", default="WARNING",
                    choices=["DEBUG", "INFO", "WARNING", "ERROR"])

    m = sub.add_parser("models", help="model catalog")
    msub = m.add_subparsers(dest="models_cmd", required=True)
    ing = msub.add_parser("ingest", help="ingest a folder of CAD files into a catalog")
    ing.add_argument("dir", type=Path)
    ing.add_argument("--out", type=Path, required=True, help="catalog folder")
    ing.add_argument("--workers", type=int, help="processes (default: one per core)")
    _common(ing)
    gen = msub.add_parser("generate", help="write a procedural hardware catalog with labels")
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
    gen.add_argument("--log-level", default="WARNING",
                     choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    sym = msub.add_parser("symmetry", help="estimate (and evaluate) the symmetry of a catalog")
    sym.add_argument("catalog_dir", type=Path)
    sym.add_argument("--eval", type=Path, metavar="LABELS",
                     help="labels JSON to score the estimates against (precision/recall/F1)")
    sym.add_argument("--json", type=Path, help="write the table and scores to this file")
    _common(sym)

    q = sub.add_parser("qa", help="dataset QA report: OUT/qa/report.html and qa.json")
    q.add_argument("out", type=Path, help="a dataset folder (scenegen build --out)")
    q.add_argument("--sample", type=int, default=300,
                   help="rows decoded and reprojected for the expensive checks (default 300)")
    q.add_argument("--seed", type=int, default=0)
    q.add_argument("--log-level", default="WARNING",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"])

    mat = sub.add_parser("materials", help="material library")
    matsub = mat.add_subparsers(dest="materials_cmd", required=True)
    prev = matsub.add_parser("preview", help="render a swatch sheet of every material")
    prev.add_argument("--out", type=Path, default=Path("materials_sheet.png"))
    prev.add_argument("--size", type=int, default=96, help="swatch size in pixels")
    prev.add_argument("--spp", type=int, default=8, help="Cycles samples per pixel")
    prev.add_argument("--log-level", default="WARNING",
                      choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    return ap


def main(argv: list[str] | None = None) -> int:
    from .logs import configure

    args = parser().parse_args(argv)
    configure(args.log_level)
    try:
        if args.cmd == "build":
            return _build(args)
        if args.cmd in ("plan", "run-shard", "status", "finalize", "submit"):
            from . import cli_jobs

            return cli_jobs.run(args)
        if args.cmd == "models" and args.models_cmd == "symmetry":
            return _symmetry(args)
        if args.cmd == "models" and args.models_cmd == "generate":
            return _generate(args)
        if args.cmd == "models":
            return _ingest(args)
        if args.cmd == "qa":
            return _qa(args)
        if args.cmd == "materials":
            from .render.preview import preview_sheet

            path = preview_sheet(args.out, size=args.size, spp=args.spp)
            print(f"material sheet: {path}")
            return EXIT_OK
    except ScenegenError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    return EXIT_CANNOT_START


def _ingest(args) -> int:
    from . import catalog

    cfg = _config_from(args)
    _check_workers(args)
    _check_models(args.dir, "models folder")
    _check_out(args.out)
    res = catalog.ingest(args.dir, args.out, cfg.catalog, labels=args.labels,
                         workers=args.workers)
    print(res.summary())
    print(f"records: {args.out / 'models.parquet'}")
    return EXIT_OK if res.ok else EXIT_PARTIAL


def _qa(args) -> int:
    from .qa.report import run_qa
    from .store import paths

    if not (args.out / paths.MANIFEST).exists():
        raise UsageError(f"{args.out}: no manifest.json; is this a scenegen build output?")
    path, doc, ok = run_qa(args.out, sample_size=args.sample, seed=args.seed)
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

    cfg = _config_from(args)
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
        print(f"\nagainst {args.eval}: " + "\n".join(score_lines(score)))
    if args.json is not None:
        args.json.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return EXIT_OK


def _dataset_config(args) -> Config | None:
    """`build` and `plan`: the config, with --workers, --models and --out checked before any
    work; None when --print-config printed it (nothing else to do)."""
    cfg = _config_from(args)
    if args.print_config:
        print(cfg.to_toml(), end="")
        return None
    _check_workers(args)
    if args.models is not None:
        _check_models(args.models, "--models")
    _check_out(args.out)
    return cfg


def _build(args) -> int:
    from .pipeline import build

    cfg = _dataset_config(args)
    if cfg is None:
        return EXIT_OK
    rep = build(cfg, args.out, models_dir=args.models, labels_path=args.labels,
                workers=args.workers, force=args.force, dry_run=args.dry_run,
                keep_frames=args.keep_frames)
    what = "planned (dry run)" if args.dry_run else "built"
    print(f"{what}: {rep.shards_built} shards built, {rep.shards_skipped} already complete, "
          f"{rep.shards_failed} failed; {rep.samples} samples; {rep.scenes_failed} scenes "
          f"failed; {rep.seconds:.1f} s")
    for f in rep.failures[:20]:
        print(f"  failed: {f}")
    if rep.shards_built and rep.samples == 0:
        print("error: the build produced no samples: every object view was below "
              "crops.min_visib_fract / crops.min_px_visib, or every scene failed",
              file=sys.stderr)
    print(f"dataset: {rep.out.resolve()}  (manifest.json, crops/, scenes/, models.parquet, "
          f"views.parquet, depth_views/, logs/)")
    return EXIT_OK if rep.ok else EXIT_PARTIAL


if __name__ == "__main__":
    sys.exit(main())
