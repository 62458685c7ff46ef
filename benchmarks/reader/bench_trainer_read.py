"""The trainer's read paths side by side in one run: `Dataset.batch`, `Dataset.iter`, and a
torch DataLoader over whole shards per worker (examples/read_distributed.py's way) with 0
and with 2 workers.

    python benchmarks/reader/bench_trainer_read.py DATASET [--seconds 10] [--batch 256] [--rounds 3]
        [--shrink 32] [--json FILE]

Each path runs for about --seconds, --rounds times in alternating order (these machines
are shared: a ratio is only worth the rounds measured beside each other); the median of
the rounds is printed with its range. Samples are the README's crops as the reader gives
them (rgb uint8, mask bool, depth float32 metres, every label column), decoded each pass
from the shards' encoded columns (what the reader's shard cache holds, as in an epoch).
Nothing is written but --json.

- batch: `ds.batch(idx)` over shuffled chunks of --batch indices, a shard at a time;
- iter: `ds.iter(shuffle=True)`, sample by sample;
- loader-0 / loader-2: DataLoader(batch_size=None) over an IterableDataset whose workers
  each take their own shards of the epoch (`ds.epoch(seed, epoch, worker=, workers=)`) and
  yield `ds.batch` of --batch samples as tensors; fork workers, persistent, one torch
  thread each;
- loader-0@S / loader-2@S (--shrink S, 0: none): the same, the workers also making the
  network's input of S px (RGB, mask and depth as float32 channels, area-averaged), so the
  tensors sent to the main process are (S / 128)^2 of the crops'.
Needs PyTorch (pip install torch==2.13.0); without it the loader rows are left out, saying
so.

Last result: benchmarks/results/trainer-read-2026-12-22.json.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402


def _batch_pass(ds, batch: int, seed: int) -> int:

    order = ds.epoch(seed=seed)
    n = 0
    for a in range(0, len(order), batch):
        n += len(ds.batch(order[a:a + batch])["rgb"])
    return n


def _iter_pass(ds, seed: int) -> int:
    n = 0
    for _ in ds.iter(shuffle=True, seed=seed):
        n += 1
    return n


def _timed(fn, seconds: float) -> float:
    """Samples a second of repeated fn(epoch) -> samples, for about `seconds`."""
    fn(0)  # warm: shard caches, imports
    n, epoch, t0 = 0, 1, time.perf_counter()
    while time.perf_counter() - t0 < seconds:
        n += fn(epoch)
        epoch += 1
    return n / (time.perf_counter() - t0)


def _shrink(b: dict, size: int | None) -> dict:
    """The batch as a network taking `size`-px inputs gets it (scenegen.learn takes 32):
    float32 (B, 5, size, size) tensors, RGB in [0, 1], mask and depth (metres) channels,
    area-averaged (torch's avg_pool2d); None: the images as read, as tensors."""
    import torch
    import torch.nn.functional as F

    t = {k: torch.from_numpy(b[k]) for k in ("rgb", "mask", "depth")}
    if not size:
        return {**t, "view_80": torch.from_numpy(b["view_80"])}
    x = torch.cat([t["rgb"].permute(0, 3, 1, 2).float() / 255, t["mask"][:, None].float(),
                   t["depth"][:, None]], dim=1)
    return {"x": F.avg_pool2d(x, x.shape[-1] // size), "view_80": torch.from_numpy(b["view_80"])}


def _loader(root: str, workers: int, batch: int, size: int | None = None):
    import torch
    from torch.utils.data import DataLoader, IterableDataset, get_worker_info

    class Batches(IterableDataset):
        def __init__(self):
            self.epoch, self._ds = 0, None

        def __iter__(self):
            from scenegen import dataset

            if self._ds is None:
                self._ds = dataset.open(root)
            info = get_worker_info()
            w, k = (info.id, info.num_workers) if info is not None else (0, 1)
            if info is not None:
                torch.set_num_threads(1)
            order = self._ds.epoch(seed=0, epoch=self.epoch, worker=w, workers=k)
            for a in range(0, len(order), batch):
                yield _shrink(self._ds.batch(order[a:a + batch]), size)

    data = Batches()
    import multiprocessing as mp

    loader = DataLoader(data, batch_size=None, num_workers=workers,
                        multiprocessing_context=mp.get_context("fork") if workers else None,
                        persistent_workers=bool(workers), prefetch_factor=4 if workers else None)

    def one(epoch: int) -> int:
        data.epoch = epoch  # seen by fork workers only at their start: the order is theirs
        return sum(len(b["view_80"]) for b in loader)

    return one


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("dataset", help="a built dataset folder (e.g. demo_out from make demo)")
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--batch", type=int, default=256)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--shrink", type=int, default=32, help="also the loaders whose workers "
                    "average the images down to this many px (0: not)")
    args = ap.parse_args(argv)
    from scenegen import dataset

    ds = dataset.open(args.dataset)
    paths = {"batch": lambda e: _batch_pass(ds, args.batch, e),
             "iter": lambda e: _iter_pass(ds, e)}
    try:
        import torch

        torch.set_num_threads(1)
        paths["loader-0"] = _loader(args.dataset, 0, args.batch)
        paths["loader-2"] = _loader(args.dataset, 2, args.batch)
        if args.shrink:
            paths[f"loader-0@{args.shrink}"] = _loader(args.dataset, 0, args.batch, args.shrink)
            paths[f"loader-2@{args.shrink}"] = _loader(args.dataset, 2, args.batch, args.shrink)
    except ImportError:
        print("no torch: the DataLoader rows are left out (pip install torch==2.13.0)")
    rates: dict[str, list[float]] = {k: [] for k in paths}
    for r in range(args.rounds):
        names = list(paths) if r % 2 == 0 else list(reversed(paths))
        for name in names:
            rates[name].append(_timed(paths[name], args.seconds))
        print(f"round {r + 1}: " + ", ".join(f"{k} {rates[k][-1]:,.0f}/s" for k in paths))
    s = ds[0]
    figures = {"dataset": str(args.dataset), "samples": len(ds), "crop_px": int(s["rgb"].shape[0]),
               "batch": args.batch, "seconds": args.seconds, "rounds": args.rounds,
               "samples_per_s": {k: {"median": round(statistics.median(v)), "min": round(min(v)),
                                     "max": round(max(v)), "runs": [round(x) for x in v]}
                                 for k, v in rates.items()}}
    for k, v in figures["samples_per_s"].items():
        print(f"  {k:<9} {v['median']:>8,} samples/s [{v['min']:,}-{v['max']:,}]")
    for suffix in ("", f"@{args.shrink}"):
        a, b = f"loader-0{suffix}", f"loader-2{suffix}"
        if a in rates and b in rates:
            r = [y / x for x, y in zip(rates[a], rates[b])]
            figures[f"{b}_over_0"] = {"median": round(statistics.median(r), 2),
                                      "min": round(min(r), 2), "max": round(max(r), 2)}
            print(f"  2 workers / 0 workers{suffix}: {statistics.median(r):.2f}x "
                  f"[{min(r):.2f}-{max(r):.2f}] (same round)")
    report(figures, args.json)
    return figures


if __name__ == "__main__":
    main()
