"""Reading a scenegen dataset on many GPUs: every rank reads as many samples as every other
(its contiguous run of the epoch's one order, padded as torch's DistributedSampler pads:
`Dataset.iter_epoch`), each DataLoader worker its part of the rank's run, so no sample is
skipped, and the epoch's shuffle is the same for a given (seed, epoch) whatever the number
of ranks. For whole batches and exact resume, see scenegen.dataset.loader.

    torchrun --nproc-per-node 8 examples/read_distributed.py s3://bucket/dataset \
        --cache /scratch/scenegen-mirror --workers 4 --epochs 2
    python examples/read_distributed.py dataset/ --world 3 --rank 1    # one rank, by hand

The dataset may be a folder or a URL (s3://, gs://, ...: credentials from AWS_* or
GOOGLE_APPLICATION_CREDENTIALS; `--cache` is the local mirror, shared by the workers of a
node). Needs PyTorch (pip install torch==2.13.0 for a CPU build); torch.distributed gives
the rank and the world where it is initialised, else --rank and --world.
"""

from __future__ import annotations

import argparse
import sys

try:
    import torch
    from torch.utils.data import DataLoader, IterableDataset, get_worker_info
except ImportError:  # said in main()
    torch = None
    IterableDataset = object


class Shards(IterableDataset):
    """The samples this rank and DataLoader worker read in the current epoch (set_epoch),
    as tensors: rgb (S, S, 3) uint8, mask (S, S) bool, depth (S, S) float32 metres, the
    pose and the view labels, and the sample id."""

    def __init__(self, root, seed: int = 0, cache=None, rank: int | None = None,
                 world: int | None = None, split: str | None = None):
        self.root, self.seed, self.cache, self.split = root, seed, cache, split
        self.rank, self.world, self.epoch = rank, world, 0
        self._ds = None

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _dataset(self):
        if self._ds is None:  # opened in each worker process: its own caches and mirror reads
            from scenegen import dataset

            self._ds = dataset.open(self.root, split=self.split, cache=self.cache)
        return self._ds

    def _rank_world(self) -> tuple[int, int]:
        if self.rank is not None:
            return self.rank, self.world or 1
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            return torch.distributed.get_rank(), torch.distributed.get_world_size()
        return 0, 1

    def __iter__(self):
        info = get_worker_info()
        worker, workers = (info.id, info.num_workers) if info is not None else (0, 1)
        rank, world = self._rank_world()
        for s in self._dataset().iter_epoch(self.seed, self.epoch, rank, world, worker, workers):
            yield {"rgb": torch.from_numpy(s["rgb"]), "mask": torch.from_numpy(s["mask"]),
                   "depth": torch.from_numpy(s["depth"]),
                   "cam_R_m2c": torch.as_tensor(s["cam_R_m2c"]),
                   "cam_t_m2c": torch.as_tensor(s["cam_t_m2c"]),
                   "view_80": int(s["view_80"]), "sample_id": s["sample_id"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", help="a dataset folder or URL (s3://bucket/path, gs://...)")
    ap.add_argument("--cache", help="the local mirror of a URL's files (default: temporary)")
    ap.add_argument("--workers", type=int, default=2, help="DataLoader workers (default 2)")
    ap.add_argument("--epochs", type=int, default=1)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rank", type=int, help="this rank (default: torch.distributed's, else 0)")
    ap.add_argument("--world", type=int, help="ranks in all (default: torch.distributed's, else 1)")
    args = ap.parse_args(argv)
    if torch is None:
        print("examples/read_distributed.py needs PyTorch: pip install torch==2.13.0",
              file=sys.stderr)
        return 2
    shards = Shards(args.dataset, args.seed, args.cache, args.rank, args.world)
    loader = DataLoader(shards, batch_size=32, num_workers=args.workers)
    for epoch in range(args.epochs):
        shards.set_epoch(epoch)
        n = sum(len(b["sample_id"]) for b in loader)
        rank, world = shards._rank_world()
        print(f"rank {rank} of {world}, epoch {epoch}: {n} samples")
    return 0


if __name__ == "__main__":
    sys.exit(main())
