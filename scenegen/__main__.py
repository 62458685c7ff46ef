"""`python -m scenegen` and the `scenegen` command: SIGINT and SIGTERM stop it from its first
line (before the CLI's own handling is set up, they end it at once: nothing was done yet).

The process ends without the interpreter's native teardown (`_leave`): pyarrow's thread
pools, torn down while CPython finalises, abort a process now and then on a loaded machine
("terminate called without an active exception", exit -6 / 134, apache/arrow#34314) after
its work and its exit code were done. Python's own exit handlers still run."""

import signal
import sys


def _stopped_early(signum, frame):
    print(f"stopped by {signal.Signals(signum).name}: before any work; nothing was done",
          file=sys.stderr)
    raise SystemExit(128 + signum)


def _leave(code: int) -> None:
    """End the process with `code` after the exit handlers (atexit, logging) and a flush of
    stdout and stderr, skipping the finalisation of native modules."""
    import atexit
    import logging
    import os

    atexit._run_exitfuncs()
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # a reader gone, a stream closed: nothing to flush to
            pass
    os._exit(code)


def main() -> int:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _stopped_early)
    from scenegen.cli import main as cli

    try:
        code = cli()
    except SystemExit as exc:  # argparse's --help and usage errors, a stop before any work
        code = exc.code
        if code is not None and not isinstance(code, int):
            print(code, file=sys.stderr)
            code = 1
    _leave(code or 0)
    return code or 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
