"""`python -m scenegen` and the `scenegen` command: SIGINT and SIGTERM stop it from its first
line (before the CLI's own handling is set up, they end it at once: nothing was done yet)."""

import signal
import sys


def _stopped_early(signum, frame):
    print(f"stopped by {signal.Signals(signum).name}: before any work; nothing was done",
          file=sys.stderr)
    raise SystemExit(128 + signum)


def main() -> int:
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, _stopped_early)
    from scenegen.cli import main as cli

    return cli()


if __name__ == "__main__":
    sys.exit(main())
