#!/usr/bin/env python
"""How much Cycles' CPU kernel family changes a build: the paper look's seed-7 preview scene
(124 crops) built with this machine's AVX2 kernels and with the SSE4.2 ones
(CYCLES_CPU_NO_AVX2=1), compared crop by crop through the reader.

    python benchmarks/render/bench_kernels.py [--json benchmarks/results/kernels-DATE.json]

Prints the share of differing label values, mask pixels, RGB values and depth values, the
distribution of the RGB and depth differences, and the same over 16 x 16 px block means
(the tolerance tests/test_reproducible.py states). Both builds live in a temporary folder
(about 25 MB), removed at the end.

Last result: benchmarks/results/kernels-2026-12-22.json.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

BUILD = ["build", "--scenes", "1", "--seed", "7", "--preset", "preview"]
IMAGES = {"rgb", "mask_visib", "depth", "mask", "xyz", "normals"}


def _build(out: Path, env: dict) -> float:
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-m", "scenegen", *BUILD, "--out", str(out)],
                         capture_output=True, text=True, env=env)
    if res.returncode:
        sys.exit(res.stdout + res.stderr)
    return time.perf_counter() - t0


def compare(a: Path, b: Path) -> dict:
    from scenegen import dataset

    da, db = dataset.open(a), dataset.open(b)
    assert len(da) == len(db)
    rgb, dep, blocks_rgb, blocks_dep = [], [], [], []
    labels_differ = masks_differ = 0
    for i in range(len(da)):
        x, y = da[i], db[i]
        for k in x:
            if k not in IMAGES and not np.array_equal(np.asarray(x[k]), np.asarray(y[k])):
                labels_differ += 1
        masks_differ += int((x["mask"] != y["mask"]).sum())
        r = np.abs(x["rgb"].astype(np.int32) - y["rgb"].astype(np.int32))
        d = np.abs(x["depth"].astype(np.float64) - y["depth"].astype(np.float64)) * 1000.0
        rgb.append(r.ravel())
        dep.append(d.ravel())
        s = r.shape[0] // 8
        blocks_rgb.append(np.abs(x["rgb"].astype(np.float64).reshape(8, s, 8, s, 3).mean((1, 3))
                                 - y["rgb"].astype(np.float64).reshape(8, s, 8, s, 3).mean((1, 3))))
        blocks_dep.append(np.abs(x["depth"].astype(np.float64).reshape(8, s, 8, s).mean((1, 3))
                                 - y["depth"].astype(np.float64).reshape(8, s, 8, s).mean((1, 3)))
                          * 1000.0)
    rgb, dep = np.concatenate(rgb), np.concatenate(dep)
    br, bd = np.stack(blocks_rgb), np.stack(blocks_dep)
    return {"crops": len(da), "label_values_differing": labels_differ,
            "mask_pixels_differing": masks_differ,
            "rgb_values_differing": float(np.mean(rgb > 0)),
            "rgb_values_differing_by_more_than_2": float(np.mean(rgb > 2)),
            "rgb_diff_p99_9": float(np.percentile(rgb, 99.9)), "rgb_diff_max": int(rgb.max()),
            "depth_values_differing": float(np.mean(dep > 0)),
            "depth_diff_max_mm": float(dep.max()),
            "rgb_block_diff_max": float(br.max()), "rgb_block_diff_mean": float(br.mean()),
            "depth_block_diff_max_mm": float(bd.max())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    from scenegen import environment

    if environment.simd_family() not in ("AVX2", "AVX512"):
        sys.exit("this CPU has no AVX2: Cycles has one kernel family here, nothing to compare")
    with tempfile.TemporaryDirectory(prefix="scenegen-kernels-") as tmp:
        env = {k: v for k, v in os.environ.items() if k != environment.NO_AVX2_ENV}
        s_avx2 = _build(Path(tmp) / "avx2", env)
        s_sse = _build(Path(tmp) / "sse42", {**env, environment.NO_AVX2_ENV: "1"})
        doc = compare(Path(tmp) / "avx2", Path(tmp) / "sse42")
    doc.update({"seconds_avx2": round(s_avx2, 1), "seconds_sse42": round(s_sse, 1),
                "environment": environment.fingerprint(), "date": time.strftime("%Y-%m-%d")})
    for k, v in doc.items():
        if k != "environment":
            print(f"{k}: {v}")
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
