"""Decoded samples per second from one process (the trainer's reader).

    .venv/bin/python benchmarks/bench_reader.py OUT
"""

import sys
import time

from scenegen import dataset

ds = dataset.open(sys.argv[1])
n = len(ds)
for i in range(min(n, 64)):
    ds[i]  # warm the shard cache
reps = max(1, 3000 // n)
t = time.perf_counter()
for _ in range(reps):
    for i in range(n):
        ds[i]
dt = time.perf_counter() - t
print(f"{n * reps} decoded samples ({ds[0]['rgb'].shape[0]} px crops) in {dt:.2f} s: "
      f"{n * reps / dt:.0f} samples/s")
t = time.perf_counter()
rows = [ds.row(i) for i in range(n)]
dt_raw = time.perf_counter() - t
print(f"row access without decoding: {n / dt_raw:.0f} rows/s")
for threads in (1, 2, 4):
    t = time.perf_counter()
    k = 0
    for _ in range(reps):
        for s in ds.iter(threads=threads):
            k += 1
    dt = time.perf_counter() - t
    print(f"iter(threads={threads}): {k / dt:.0f} samples/s")
