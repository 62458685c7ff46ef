"""What several commands check in their arguments before any work: the config built from
files, `--set` and flags; the models folder; the output folder."""

from __future__ import annotations

import os
from pathlib import Path

from ..config import Config, RunOptions
from ..errors import UsageError


def config_from(args) -> Config:
    cfg = Config.load(args.config) if getattr(args, "config", None) else Config()
    cfg.apply_overrides(getattr(args, "set", None) or [])
    for flag, key in (("scenes", "dataset.scenes"), ("seed", "dataset.seed"),
                      ("shard_size", "dataset.shard_size"), ("preset", "render.preset"),
                      ("units", "catalog.units")):
        value = getattr(args, flag, None)
        if value is not None:
            cfg.set(key, value, source=f"--{flag.replace('_', '-')}")
    return cfg.validate()


def run_options(args, threads: int | None = None) -> RunOptions:
    """How this command runs its shards (none of it changes the data): `--keep-frames` keeps
    the pass files in OUT/passes; `--gpus` (else SCENEGEN_GPUS) the GPUs it renders on;
    bars are drawn when stderr is a terminal or a log."""
    from ..render.devices import gpus_from_env, parse_gpus
    from ..store import paths

    if threads is not None and threads < 0:
        raise UsageError(f"--threads {threads}: must be 0 (automatic) or more")
    from ..render.devices import GPUS_ENV

    given = getattr(args, "gpus", None)
    gpus = parse_gpus(given) if given is not None else gpus_from_env()
    return RunOptions(threads=threads or None, gpus=gpus,
                      gpus_from="--gpus" if given is not None else f"{GPUS_ENV} (environment)",
                      accept_environment=getattr(args, "accept_environment", False),
                      passes_dir=(Path(args.out) / paths.PASSES
                                  if getattr(args, "keep_frames", False) else None))


def check_workers(args) -> None:
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise UsageError(f"--workers {args.workers}: must be at least 1")


def check_out(path: Path, flag: str = "--out") -> None:
    """OUT must be a folder or creatable as one; nothing is written here."""
    if path.exists() and not path.is_dir():
        raise UsageError(f"{flag} {path}: exists and is not a folder; give a folder path")
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: {parent} is not a folder, so it cannot be created")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: {parent} is not writable")


def check_models(path: Path, flag: str) -> None:
    """A readable folder holding at least one file the catalog can read."""
    from ..catalog import cad, discover

    if not path.is_dir():
        raise UsageError(f"{flag} {path}: no such folder")
    if not os.access(path, os.R_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: folder is not readable")
    if not any(p is not None and cad.format_of(p) for _, p, _ in discover(path)):
        raise UsageError(f"{flag} {path}: no CAD or mesh file in it (readable: "
                         f"{', '.join(sorted(cad.FORMATS))})")


def dataset_config(args) -> Config | None:
    """`build` and `plan`: the config, with --workers, --models and --out checked before any
    work; None when --print-config printed it (nothing else to do)."""
    cfg = config_from(args)
    if args.print_config:
        print(cfg.to_toml(), end="")
        return None
    check_workers(args)
    if args.models is not None:
        check_models(args.models, "--models")
    check_out(args.out)
    return cfg


def check_writable(folder: Path, fix: str) -> None:
    """`folder` can be created and written (tried for real: permission bits do not stop root,
    a read-only mount does); else UsageError naming it and `fix`."""
    import tempfile

    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=folder):
            pass
    except OSError as exc:
        raise UsageError(f"{folder}: cannot write there ({exc.strerror or exc}); {fix}") from None


def print_estimate(cfg, scenes: int, workers: int | None) -> None:
    """The planned build's expected crops and core-hours (pipeline.cost), or why there is none."""
    import os

    from ..pipeline.cost import estimate, no_estimate

    est = estimate(cfg, scenes)
    if est is None:
        print(f"no cost estimate: {no_estimate(cfg)}")
        return
    gpu = est.unit == "GPU"
    for line in est.lines(workers or (1 if gpu else os.cpu_count() or 1)):
        print(line)
