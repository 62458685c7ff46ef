"""Planning, status and finalize at scale: wall time and peak RSS for 10^4..10^6 scenes.

    .venv/bin/python benchmarks/catalog/bench_plan.py [--scenes 10000 100000 1000000] [--shard-size 50]
        [--json FILE]

Each figure is one `scenegen` command in a fresh process on the same output folder (the demo
catalog is ingested once, then taken from its cache); peak RSS is the process's maximum
resident set (getrusage). Targets (issue 23): `build --dry-run --scenes 1000000 --shard-size
50` under 10 s and 500 MB; time and memory linear in the number of shards.

Last result: benchmarks/results/plan.json, benchmarks/results/plan_shard10.json.
"""

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402

SCENEGEN = [sys.executable, "-m", "scenegen"]


def run(args: list[str]) -> tuple[float, float, int]:
    """(seconds, peak RSS MiB, exit code) of one scenegen command in a fresh process."""
    t0 = time.perf_counter()
    with tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(SCENEGEN + args, stdout=subprocess.DEVNULL, stderr=err)
        _, status, usage = os.wait4(proc.pid, 0)  # this child's own peak RSS
        proc.returncode = os.waitstatus_to_exitcode(status)
        seconds = time.perf_counter() - t0
        if proc.returncode not in (0, 1):
            err.seek(0)
            raise SystemExit(f"{' '.join(args)}: exit {proc.returncode}\n"
                             f"{err.read().decode()[-2000:]}")
    return seconds, usage.ru_maxrss / 1024, proc.returncode


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--shard-size", type=int, default=50)
    args = ap.parse_args(argv)
    out = Path(tempfile.mkdtemp(prefix="scenegen-bench-plan-"))
    base = ["--out", str(out), "--preset", "preview", "--shard-size", str(args.shard_size)]
    run(["build", "--dry-run", "--scenes", "10"] + base)  # ingest once (cached from now on)
    figures = {"shard_size": args.shard_size, "runs": []}
    print(f"{'scenes':>10} {'shards':>8} {'plan s':>8} {'plan MiB':>9} {'status s':>9} "
          f"{'finalize s':>11}")
    for n in sorted(args.scenes):
        plan_s, plan_mib, _ = run(["build", "--dry-run", "--scenes", str(n)] + base)
        status_s, _, _ = run(["status", str(out)])
        fin_s, fin_mib, _ = run(["finalize", str(out), "--no-qa"])
        shards = -(-n // args.shard_size)
        figures["runs"].append({"scenes": n, "shards": shards, "plan_s": round(plan_s, 2),
                                "plan_peak_rss_mib": round(plan_mib, 1),
                                "status_s": round(status_s, 2), "finalize_s": round(fin_s, 2),
                                "plan_json_bytes": (out / "plan.json").stat().st_size,
                                "manifest_bytes": (out / "manifest.json").stat().st_size})
        print(f"{n:>10} {shards:>8} {plan_s:>8.2f} {plan_mib:>9.0f} {status_s:>9.2f} {fin_s:>11.2f}")
    return report(figures, args.json)


if __name__ == "__main__":
    main()
