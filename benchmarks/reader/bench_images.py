"""Crop images stored as SGA1 (the default) against PNG in the Hugging Face Image layout
(`output.images = png`): bytes and reading speed, side by side on the same scenes.

    python benchmarks/reader/bench_images.py [--scenes 4] [--preset preview] [--json F]

Builds the same scenes twice (same seed and config but output.images), checks that every
decoded crop is identical, then reads both in turn, A, B, A, B: samples a second one by
one (`ds[i]`) and in batches of 64 (`ds.batch`), from a cold open each round.

Last result: benchmarks/results/bench_images-2026-12-17.json.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402


def main() -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--preset", default="preview")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()
    import numpy as np

    from scenegen import dataset

    work = Path(tempfile.mkdtemp(prefix="scenegen-images-"))
    here = Path(__file__).resolve().parents[2]
    outs = {}
    for mode in ("sga1", "png"):
        outs[mode] = work / mode
        subprocess.run([sys.executable, "-m", "scenegen", "build", "--out", str(outs[mode]),
                        "--scenes", str(args.scenes), "--shard-size", str(args.scenes),
                        "--preset", args.preset, "--set", f"output.images={mode}",
                        "--workers", "1"], check=True, capture_output=True, cwd=work,
                       env={**os.environ, "PYTHONPATH": str(here)})
    a, b = dataset.open(outs["sga1"]), dataset.open(outs["png"])
    n = len(a)
    for i in range(n):
        x, y = a[i], b[i]
        for k in ("rgb", "mask", "depth"):
            assert np.array_equal(x[k], y[k]), (i, k)
    out: dict = {"scenes": args.scenes, "preset": args.preset, "samples": n,
                 "crop_size": int(a[0]["rgb"].shape[0])}
    for mode, path in outs.items():
        size = sum(p.stat().st_size for p in (path / "crops").glob("*.parquet"))
        out[mode] = {"bytes_per_sample": round(size / n), "one_s": 0.0, "batch_s": 0.0}
    for _ in range(args.rounds):
        for mode, path in outs.items():
            ds = dataset.open(path)
            t = time.perf_counter()
            for i in range(n):
                ds[i]
            out[mode]["one_s"] += time.perf_counter() - t
            ds = dataset.open(path)
            t = time.perf_counter()
            for k in range(0, n, 64):
                ds.batch(list(range(k, min(n, k + 64))))
            out[mode]["batch_s"] += time.perf_counter() - t
    for mode in outs:
        m = out[mode]
        m["one_per_s"] = round(args.rounds * n / m.pop("one_s"))
        m["batch_per_s"] = round(args.rounds * n / m.pop("batch_s"))
    out["png_bytes_ratio"] = round(out["png"]["bytes_per_sample"] / out["sga1"]["bytes_per_sample"], 2)
    out["png_one_speed_ratio"] = round(out["png"]["one_per_s"] / out["sga1"]["one_per_s"], 2)
    out["png_batch_speed_ratio"] = round(out["png"]["batch_per_s"] / out["sga1"]["batch_per_s"], 2)
    print(f"{n} samples, {out['crop_size']} px crops: all decoded crops identical")
    for mode in outs:
        m = out[mode]
        print(f"  {mode:<5} {m['bytes_per_sample']:>7} bytes a sample, {m['one_per_s']:>6} "
              f"samples/s one by one, {m['batch_per_s']:>6} in batches of 64")
    print(f"  png / sga1: bytes x{out['png_bytes_ratio']}, speed x{out['png_one_speed_ratio']} "
          f"one by one, x{out['png_batch_speed_ratio']} in batches")
    report(out, args.json)
    shutil.rmtree(work, ignore_errors=True)
    return out


if __name__ == "__main__":
    main()
