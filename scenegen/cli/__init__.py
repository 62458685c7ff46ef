"""The command line: `scenegen COMMAND ...`.

    parser.py   the flags commands share, `command` (the parser itself: `parser` here)
    args.py     turning flags into a config and run options; checks of folders and counts
    build.py    build, plan
    cluster.py  run-shard, status, finalize, submit
    models.py   models ingest / ingest-chunk / generate / preview / symmetry
    export.py   export bop / hf / bop-eval, convert
    qa.py       qa, materials preview

Exit codes (one place: `main`): 0 done, 1 some scenes, shards or files failed, 2 could not
start. Every `ScenegenError` becomes a one-line message on stderr, never a traceback.
"""

from __future__ import annotations

import argparse
import errno
import sys

from ..errors import EXIT_CANNOT_START, EXIT_OK, EXIT_PARTIAL, ScenegenError
from . import build, cluster, export, models, qa
from .parser import config_flags, dataset_flags, flags, log_flag

# what a disk says, and what to do about it (one line, no traceback)
DISK_ERRORS = {errno.ENOSPC: "the disk is full: free space there (or use another --out) and "
                             "re-run the same command, which resumes",
               errno.EDQUOT: "the disk quota is exceeded: free space and re-run the command",
               errno.EROFS: "the file system is read-only: write elsewhere (--out)",
               errno.EACCES: "permission denied: write elsewhere (--out) or fix the permissions"}


def parser() -> argparse.ArgumentParser:
    """Every command; each sets `func` (its handler) and `needs` (the extra it needs)."""
    ap = argparse.ArgumentParser(prog="scenegen", description=(
        "Command line: build, plan / run-shard / status / finalize / submit, models, qa, "
        "materials."))
    sub = ap.add_subparsers(dest="cmd", required=True)
    parents = {"log": flags(log_flag), "config": flags(config_flags, log_flag),
               "dataset": flags(dataset_flags, config_flags, log_flag)}
    for family in (build, cluster, models, export, qa):
        family.add(sub, parents)
    return ap


def main(argv: list[str] | None = None) -> int:
    """Parse, check the extra the command needs, run it; every way it ends is one exit code
    and, on error, one line on stderr: ScenegenError (1 or 2), a disk that is full or
    read-only (2), SIGTERM / SIGINT (143 / 130, after a clean stop)."""
    from ..stopping import Stopped, stop_on_signals

    try:
        with stop_on_signals():  # from the first step: a SIGINT at any moment is 130
            return _run(parser().parse_args(argv))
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


def _run(args) -> int:
    """The command's handler, with the extra it needs checked first; a build command's
    under trimesh loaded (its optional imports would swallow a signal) and in a temporary
    folder of its own."""
    from ..extras import require
    from ..logs import configure
    from ..stopping import deferred, run_temp_dir

    configure(args.log_level)
    if args.needs:
        require(args.needs, args.command)
    if args.needs != "build":
        return args.func(args)
    with deferred():  # trimesh's optional imports catch (and would swallow) anything
        import trimesh  # noqa: F401  (raised on leaving `deferred`)
    with run_temp_dir():  # Blender's and the workers' temporaries, removed at the end
        return args.func(args)


__all__ = ["DISK_ERRORS", "main", "parser"]
