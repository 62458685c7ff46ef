"""Decoded samples per second from one process (the trainer's reader).

    .venv/bin/python benchmarks/reader/bench_reader.py OUT [--json FILE]

Last result: none committed (run it with --json FILE to keep one).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report, timer  # noqa: E402


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("out", help="a built dataset folder")
    args = ap.parse_args(argv)
    from scenegen import dataset

    ds = dataset.open(args.out)
    n = len(ds)
    import pyarrow.parquet as pq

    first = pq.read_table(ds.shard_paths[0], columns=["rgb"]).column(0)[0].as_py()[:4]
    figures0 = {"codec": "SGA1 (schema >= 2)" if first == b"SGA1" else "PNG (schema 1)"}
    for i in range(min(n, 64)):
        ds[i]  # warm the shard cache
    reps = max(1, 3000 // n)
    with timer() as t:
        for _ in range(reps):
            for i in range(n):
                ds[i]
    figures = {**figures0, "samples": n * reps, "crop_px": int(ds[0]["rgb"].shape[0]),
               "getitem_per_s": round(n * reps / t(), 1)}
    print(f"{n * reps} decoded samples ({figures['crop_px']} px crops) in {t():.2f} s: "
          f"{n * reps / t():.0f} samples/s")
    with timer() as t:
        for i in range(n):
            ds.row(i)
    figures["raw_rows_per_s"] = round(n / t(), 1)
    print(f"row access without decoding: {n / t():.0f} rows/s")
    for threads in (1, 2, 4):
        k = 0
        with timer() as t:
            for _ in range(reps):
                for _ in ds.iter(threads=threads):
                    k += 1
        figures[f"iter_threads{threads}_per_s"] = round(k / t(), 1)
        print(f"iter(threads={threads}): {k / t():.0f} samples/s")
    import numpy as np

    rng = np.random.default_rng(0)
    for bs in (64, 256):
        k = 0
        with timer() as t:
            for _ in range(reps):
                for _ in range(0, n, bs):
                    b = ds.batch(rng.permutation(n)[:bs] if bs < n else np.arange(n))
                    k += len(b["rgb"])
        figures[f"batch{bs}_per_s"] = round(k / t(), 1)
        print(f"batch({bs}) random indices: {k / t():.0f} samples/s")
        k = 0
        with timer() as t:
            for _ in range(reps):
                for _ in range(0, n, bs):
                    b = ds.batch(rng.permutation(n)[:bs] if bs < n else np.arange(n), raw_depth=True)
                    k += len(b["rgb"])
        figures[f"batch{bs}_raw_depth_per_s"] = round(k / t(), 1)
        print(f"batch({bs}, raw_depth=True) random indices: {k / t():.0f} samples/s")
    for bs in (64, 256):
        k = 0
        with timer() as t:
            for _ in range(reps):
                for start in range(0, n, bs):
                    b = ds.batch(np.arange(start, min(start + bs, n)))
                    k += len(b["rgb"])
        figures[f"batch{bs}_in_order_per_s"] = round(k / t(), 1)
        print(f"batch({bs}) consecutive indices: {k / t():.0f} samples/s")
    cold = dataset.open(args.out)  # an epoch from cold caches: Parquet read + decode
    with timer() as t:
        for start in range(0, n, 256):
            cold.batch(np.arange(start, min(start + 256, n)))
    figures["batch256_cold_epoch_per_s"] = round(n / t(), 1)
    print(f"batch(256) one epoch from cold caches (reads the shards): {n / t():.0f} samples/s")
    return report(figures, args.json)


if __name__ == "__main__":
    main()
