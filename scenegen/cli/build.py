"""`scenegen build` and `scenegen plan`: a dataset, or its plan for a cluster."""

from __future__ import annotations

import sys

from ..errors import EXIT_OK, EXIT_PARTIAL
from .args import (
    dataset_config,
    print_estimate,
    run_options,
)
from .parser import accept_environment_flag, command, wait_flag


def _build(args) -> int:
    from ..pipeline import build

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
    _print_left_out(rep)
    if rep.shards_built and rep.samples == 0:
        print("error: the build produced no samples: every object view was below "
              "crops.min_visib_fract / crops.min_px_visib, or every scene failed",
              file=sys.stderr)
    if not args.dry_run:  # a dry run made no folder
        print(f"dataset: {rep.out.resolve()}  (manifest.json, crops/, scenes/, models.parquet, "
              f"views.parquet, depth_views/, logs/)")
    return EXIT_OK if rep.ok else EXIT_PARTIAL


def _print_left_out(rep) -> None:
    """The scenes that failed, the model files rejected and the models with no sample."""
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


def plan(args) -> int:
    from ..pipeline.plan import make_plan

    cfg = dataset_config(args)
    if cfg is None:
        return EXIT_OK
    plan = make_plan(cfg, args.out, args.models, args.labels, force=args.force,
                     workers=args.workers, wait=args.wait,
                     accept_environment=args.accept_environment)
    n = len(plan["shards"])
    print(f"planned: {plan['scenes_planned']} scenes in {n} shards of {plan['shard_size']}, "
          f"config {plan['config_hash']}, {plan['models']} models: {args.out / 'plan.json'}")
    from ..pipeline.cost import scenes_to_do
    from ..store.manifest import read_manifest

    print_estimate(cfg, scenes_to_do(read_manifest(args.out)), args.workers)
    from ..pipeline.backends import BACKENDS

    first, *others = BACKENDS
    print(f"next: scenegen submit {args.out} --backend {first}   (or {', or '.join(others)}; "
          f"one shard: scenegen run-shard {args.out} --index 0)")
    return EXIT_OK


def add(sub, parents: dict) -> None:
    """build and plan: every config option."""
    b = command(sub, "build", "build a dataset: catalog, scenes, renders, crops, shards",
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
    accept_environment_flag(b)
    pl = command(sub, "plan", "ingest the catalog and write OUT/plan.json for a cluster run",
                 plan, "build", (parents["dataset"],))
    pl.add_argument("--workers", type=int, help="ingest processes (default: one per core)")
    wait_flag(pl)
    accept_environment_flag(pl)
