"""Samples per second through a torch DataLoader, side by side in one run: over the README's
old per-sample `Crops` dataset (batch 32; 0 workers with torch's default threads and with
one thread, 2 workers by spawn and by fork), and over batches (scenegen.dataset.loader,
--loader-batch 256: 0, 1 and 2 workers by fork, 2 by spawn).

    python benchmarks/reader/bench_dataloader.py DATASET [--seconds 20] [--batch 32]

Needs PyTorch (pip install torch==2.13.0). Each setting runs for about --seconds after its
first batch (worker start-up is reported apart), twice, in alternating order; the median is
printed, with the JSON line at the end. Nothing is written.

Last result: benchmarks/results/dataloader-ring-2026-12-25.json (--only-loader, against the
loader before the ring; the whole table: benchmarks/results/dataloader-2026-12-20.json).
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import scenegen.dataset  # noqa: E402


class Crops(torch.utils.data.Dataset):  # the README's, as written there
    def __init__(self, root, split="train"):
        self.ds = scenegen.dataset.open(root, split=split)

    def __len__(self):
        return len(self.ds)

    def __getitem__(self, i):
        s = self.ds[i]
        img = torch.from_numpy(s["rgb"]).permute(2, 0, 1).float() / 255
        return img, torch.tensor(s["view_dist_80"]), s["view_80"]


def rate(root: str, workers: int, method: str | None, threads: int | None, batch: int,
         seconds: float) -> tuple[float, float]:
    """(samples/s after the first batch, seconds to the first batch)."""
    saved = torch.get_num_threads()
    if threads:
        torch.set_num_threads(threads)
    try:
        ctx = mp.get_context(method) if workers else None
        dl = torch.utils.data.DataLoader(Crops(root, split=None), batch_size=batch,
                                         shuffle=True, num_workers=workers,
                                         multiprocessing_context=ctx,
                                         persistent_workers=bool(workers))
        t0 = time.perf_counter()
        n, first, t1 = 0, None, None
        while True:
            for x, _, _ in dl:
                if first is None:
                    first, t1 = time.perf_counter() - t0, time.perf_counter()
                    continue
                n += len(x)
                if time.perf_counter() - t1 >= seconds:
                    return n / (time.perf_counter() - t1), first
    finally:
        torch.set_num_threads(saved)


def loader_rate(root: str, workers: int, method: str | None, batch: int, seconds: float
                ) -> tuple[float, float]:
    """(samples/s after the first batch, seconds to the first batch) of
    scenegen.dataset.loader: batches of `batch` cross the DataLoader, epoch after epoch."""
    from scenegen.dataset.loader import loader

    kw = {"multiprocessing_context": mp.get_context(method)} if workers else {}
    dl = loader(scenegen.dataset.open(root), batch, seed=0, num_workers=workers, **kw)
    t0 = time.perf_counter()
    n, first, t1 = 0, None, None
    while True:
        for b in dl:
            if first is None:
                first, t1 = time.perf_counter() - t0, time.perf_counter()
                continue
            n += len(b["sample_id"])
            if time.perf_counter() - t1 >= seconds:
                return n / (time.perf_counter() - t1), first


def main() -> dict:
    ap = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--loader-batch", type=int, default=256)
    ap.add_argument("--only-loader", action="store_true", help="the loader's rows alone")
    args = ap.parse_args()
    settings = {} if args.only_loader else {
        "0 workers, torch threads": (0, None, None),
        "0 workers, 1 torch thread": (0, None, 1),
        "2 workers, spawn": (2, "spawn", None),
        "2 workers, fork": (2, "fork", None)}
    lb = args.loader_batch
    settings.update({f"loader {lb}, 0 workers": ("loader", 0, None),
                     f"loader {lb}, 1 worker, fork": ("loader", 1, "fork"),
                     f"loader {lb}, 2 workers, fork": ("loader", 2, "fork"),
                     f"loader {lb}, 2 workers, spawn": ("loader", 2, "spawn")})
    got: dict = {k: [] for k in settings}
    start: dict = {k: [] for k in settings}
    for rep in range(2):
        for name in (list(settings) if rep % 2 == 0 else list(settings)[::-1]):
            spec = settings[name]
            if spec[0] == "loader":
                r, first = loader_rate(args.dataset, spec[1], spec[2], lb, args.seconds)
            else:
                r, first = rate(args.dataset, *spec, args.batch, args.seconds)
            got[name].append(r)
            start[name].append(first)
    out = {"dataset": args.dataset, "rows": len(scenegen.dataset.open(args.dataset)),
           "batch": args.batch, "torch_threads": torch.get_num_threads(),
           "samples_per_s": {k: round(float(np.median(v))) for k, v in got.items()},
           "first_batch_s": {k: round(float(np.median(v)), 2) for k, v in start.items()}}
    for k in settings:
        print(f"{k:34s} {out['samples_per_s'][k]:6d} samples/s (first batch after "
              f"{out['first_batch_s'][k]:.1f} s)")
    print(json.dumps(out))
    return out


if __name__ == "__main__":
    main()
