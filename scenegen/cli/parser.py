"""What every command family's parser shares: the flags several commands take (declared
once) and `command` (one subcommand with its handler and the extra it needs)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..config import PRESETS


def flags(*add) -> argparse.ArgumentParser:
    """A parent parser holding flags that several commands share (declared once)."""
    p = argparse.ArgumentParser(add_help=False)
    for f in add:
        f(p)
    return p


def log_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--log-level", default="WARNING",
                   choices=["DEBUG", "INFO", "WARNING", "ERROR"], help="stderr log level")


def config_flags(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", type=Path, help="TOML config file (see --print-config)")
    p.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override one config field; repeatable")
    p.add_argument("--units", choices=["mm", "cm", "m", "inch"],
                   help="units of files that declare none (default mm)")
    p.add_argument("--labels", type=Path,
                   help="hand symmetry labels JSON for the models folder "
                        "(see manifests/demo_symmetry_labels.json)")


def dataset_flags(b: argparse.ArgumentParser) -> None:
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


def wait_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--wait", action="store_true",
                   help="wait for another command writing the folder (default: refused at once, "
                        "naming it)")


def accept_environment_flag(p) -> None:
    p.add_argument("--accept-environment", action="store_true",
                   help="build shards where package versions or CPU kernels differ from the "
                        "plan's (their pixels may differ; each shard records its environment)")


def command(parent, name: str, help: str, func, needs: str | None, parents
            ) -> argparse.ArgumentParser:
    """A subcommand of `parent` with its handler (`func`) and the extra it needs."""
    p = parent.add_parser(name, help=help, parents=list(parents))
    p.set_defaults(func=func, needs=needs, command=p.prog.split(" ", 1)[1])
    return p
