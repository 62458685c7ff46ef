"""Workers pinned to their cores against workers on every core: a `learn` build's wall and
CPU seconds, side by side in one run.

    python benchmarks/render/bench_pinning.py [--scenes 4] [--workers 2] [--rounds 3]
        [--json FILE]

Each round builds the demo parts twice into fresh folders, alternating which goes first:
`scenegen build --preset learn --workers W` with W shards (one Cycles thread a worker, the
preset's), once as it runs by default (each worker on its own core where the workers fill
the machine: scenegen/render/cpus.py) and once with SCENEGEN_PIN_CPUS=0 (every worker on
every core, as before). The plan (the catalog's ingest) is made first and not timed. Per
build: wall seconds, the process tree's CPU seconds (rusage), the shards' render seconds
and crops; per mode the median over rounds, and crops a core-hour as wall x cores.
The folders (a few MB) are removed as each build ends.

Last result: benchmarks/results/pinning-2026-12-25.json (two runs: 3 and 4 rounds).
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common

from _common import parser  # noqa: E402

MODES = {"pinned": {}, "every core": {"SCENEGEN_PIN_CPUS": "0"}}


def one(root: Path, mode: str, scenes: int, workers: int) -> dict:
    out = root / mode.replace(" ", "-")
    args = ["--scenes", str(scenes), "--shard-size", str(max(1, scenes // workers)),
            "--out", str(out), "--preset", "learn"]
    scenegen = [sys.executable, "-m", "scenegen"]
    subprocess.run([*scenegen, "plan", *args], check=True, capture_output=True)
    env = {**os.environ, **MODES[mode]}
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([*scenegen, "build", *args, "--workers", str(workers)], check=True,
                   capture_output=True, env=env)
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    recs = [json.loads(p.read_text()) for p in sorted((out / "status").glob("shard-*.json"))]
    shutil.rmtree(out)
    return {"mode": mode, "wall_s": round(wall, 2),
            "cpu_s": round(c1.ru_utime - c0.ru_utime + c1.ru_stime - c0.ru_stime, 2),
            "render_s": round(sum(r["stage_seconds"].get("render", 0.0) for r in recs), 2),
            "crops": sum(r["rows"] for r in recs), "cpus": [r.get("cpus") for r in recs]}


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args(argv)
    runs = []
    with tempfile.TemporaryDirectory(prefix="scenegen-pin-") as tmp:
        for r in range(args.rounds):
            for mode in (list(MODES) if r % 2 == 0 else list(MODES)[::-1]):
                row = {"round": r, **one(Path(tmp), mode, args.scenes, args.workers)}
                print(json.dumps(row), flush=True)
                runs.append(row)
    cores = len(os.sched_getaffinity(0))
    summary = {}
    for mode in MODES:
        rows = [x for x in runs if x["mode"] == mode]
        wall = statistics.median(x["wall_s"] for x in rows)
        summary[mode] = {"wall_s": wall, "cpu_s": statistics.median(x["cpu_s"] for x in rows),
                         "render_s": statistics.median(x["render_s"] for x in rows),
                         "crops": rows[0]["crops"],
                         "crops_per_core_h": round(rows[0]["crops"] * 3600 / (wall * cores))}
    ratio = summary["every core"]["wall_s"] / summary["pinned"]["wall_s"]
    for mode, s in summary.items():
        print(f"{mode:>10}: wall {s['wall_s']:.1f} s, CPU {s['cpu_s']:.1f} s, render "
              f"{s['render_s']:.1f} s, {s['crops']} crops, {s['crops_per_core_h']:,} crops a "
              f"core-hour")
    print(f"pinned: {ratio:.2f}x the crops a core-hour (median of {args.rounds} rounds)")
    res = {"command": "python benchmarks/render/bench_pinning.py "
                      + " ".join(argv if argv is not None else sys.argv[1:]),
           "date": time.strftime("%Y-%m-%d"), "cores": cores, "runs": runs,
           "summary": summary, "pinned_speedup": round(ratio, 3)}
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return res


if __name__ == "__main__":
    main()
