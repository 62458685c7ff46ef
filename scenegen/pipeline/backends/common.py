"""What the backends share, and nothing of shards or chunks: the command a task runs, SLURM's
array ranges and time forms, and the log of what was submitted."""

from __future__ import annotations

import json
import math
import re
import shlex
import shutil
import sys
import time
from pathlib import Path

from ...errors import UsageError
from ...store import paths

TASK_LIST_ENV = "SCENEGEN_TASK_LIST"  # "3,7,9": task k does index 3/7/9 (a retry of a few)
SHARD_LIST_ENV = "SCENEGEN_SHARD_LIST"  # its name before chunks ran as tasks too (still read)


def scenegen_command() -> str:
    """The executable that runs this process, absolute, so tasks run the same install."""
    argv0 = Path(sys.argv[0])
    if argv0.name == "scenegen":
        exe = argv0 if argv0.exists() else shutil.which("scenegen")
        if exe is not None:
            return shlex.quote(str(Path(exe).resolve()))
    return f"{shlex.quote(sys.executable)} -m scenegen"


def array_spec(indices: list[int], max_parallel: int | None = None) -> str:
    """SLURM's --array value: ranges "0-3,7,9-11", throttled with "%M"."""
    parts, run = [], []
    for i in sorted(indices):
        if run and i == run[-1] + 1:
            run.append(i)
            continue
        if run:
            parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
        run = [i]
    if run:
        parts.append(f"{run[0]}-{run[-1]}" if len(run) > 1 else str(run[0]))
    return ",".join(parts) + (f"%{max_parallel}" if max_parallel else "")


def slurm_seconds(limit: str) -> float | None:
    """SLURM's --time ("MM", "MM:SS", "HH:MM:SS", "D-HH", "D-HH:MM", "D-HH:MM:SS") in
    seconds; inf for UNLIMITED / INFINITE; None for what it is not (a typo). The one parser
    of --time: every backend's tasks and the cost model's warning take their seconds."""
    text = limit.strip()
    if text.upper() in ("UNLIMITED", "INFINITE"):
        return math.inf
    m = re.fullmatch(r"(?:(\d+)-)?(\d+(?::\d+){0,2})", text)
    if m is None:
        return None
    days = m.group(1)
    parts = [int(x) for x in m.group(2).split(":")]
    d = int(days) if days else 0
    if days:  # D-HH[:MM[:SS]]
        parts = (parts + [0, 0])[:3]
        return float(d * 86400 + parts[0] * 3600 + parts[1] * 60 + parts[2])
    if len(parts) == 1:
        return parts[0] * 60.0
    if len(parts) == 2:
        return parts[0] * 60.0 + parts[1]
    if len(parts) == 3:
        return parts[0] * 3600.0 + parts[1] * 60 + parts[2]
    return None


def time_limit_s(limit: str) -> float:
    """--time in seconds (inf for UNLIMITED), or the UsageError every backend gives for a
    limit SLURM's forms do not parse."""
    seconds = slurm_seconds(limit)
    if seconds is None:
        raise UsageError(f"--time {limit}: use SLURM's forms, e.g. 04:00:00, 1-00:00:00, "
                         f"90 (minutes) or UNLIMITED")
    return seconds


def slurm_time(seconds: float) -> str:
    """Seconds in SLURM's --time form: "H:MM:SS", "D-HH:MM:SS" past a day, UNLIMITED."""
    if math.isinf(seconds):
        return "UNLIMITED"
    s = int(math.ceil(seconds))
    d, s = divmod(s, 86400)
    h, s = divmod(s, 3600)
    m, s = divmod(s, 60)
    return f"{d}-{h:02d}:{m:02d}:{s:02d}" if d else f"{h}:{m:02d}:{s:02d}"


def log_submission(out: Path, entry: dict) -> None:
    """OUT/jobs/submissions.json gains `entry` (what was submitted, when)."""
    from ...store.manifest import atomic_write_text

    p = out / paths.JOBS / "submissions.json"
    doc = json.loads(p.read_text()) if p.exists() else []
    doc.append({**entry, "submitted": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
    atomic_write_text(p, json.dumps(doc, indent=1))


def last_backend(out: Path) -> str | None:
    """The backend OUT was last submitted to (OUT/jobs/submissions.json), or None."""
    try:
        return json.loads((out / paths.JOBS / "submissions.json").read_text())[-1]["backend"]
    except (OSError, ValueError, IndexError, KeyError, TypeError):
        return None
