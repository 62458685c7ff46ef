"""A torch DataLoader at the reader's speed: batches, not samples, cross the DataLoader.

    from scenegen.dataset.loader import loader
    ds = scenegen.dataset.open("dataset/", split="train")
    dl = loader(ds, 256, seed=0, rank=rank, world=world, num_workers=2)
    for epoch in range(epochs):
        for b in dl: ...                     # dicts of tensors (sample_id: strings), 256 each
    ckpt["data"] = dl.state_dict()           # resume: dl.load_state_dict(ckpt["data"])

The DataLoader's dataset is batch-level (`batch_size=None`): each item is one `ds.batch` of
the rank's order (epochs.Batches), so a worker decodes a whole batch with the reader's
vectorised path and collation is only numpy to torch. A rank's batches are dealt to its
workers in turn (batch j to worker j mod workers), and a DataLoader returns its workers'
items in that same turn, so the stream is the rank's order whatever the worker count, and
the state counts what the training loop has been handed (not what workers prefetched).
In a worker the images are decoded straight into shared memory (`_SharedImages`): a ring
of buffers per worker, allocated once (a fresh shared tensor a batch cost four times the
decoding: 3,795 against 16,086 samples/s decoded in one process), so handing a batch to the
training process is three file descriptors; the training process copies the images out of
the ring (a memcpy, a few MB a batch) before it asks for the next batch, which is what
keeps a slot from being written while it is read (a worker is at most `prefetch_factor`
batches ahead). The label arrays (30 of them, a few KB each) travel pickled in the batch
and become tensors in the training process (a tensor each would cost a descriptor each).
torch is imported here only (not a scenegen dependency).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import torch
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from .epochs import Batches


class _SharedImages:
    """`Dataset.batch`'s `empty` in a worker: arrays over tensors in shared memory, which
    `swap` puts in the batch in place of their arrays (a tensor already shared crosses to
    the training process without a copy). The tensors are a ring of `slots` a shape (one
    batch's images a slot), allocated once each and reused in turn: the training process
    copies a batch out before asking for the next (`Loader.__iter__`), and a worker is at
    most `prefetch_factor` batches ahead, so `slots` = prefetch_factor + 2 never writes a
    slot that is still to be read."""

    def __init__(self, slots: int = 4):
        self.slots = slots
        self.made: list[tuple[np.ndarray, torch.Tensor]] = []
        self.ring: dict[tuple, list[tuple[np.ndarray, torch.Tensor]]] = {}
        self.turn: dict[tuple, int] = {}

    def __call__(self, shape, dtype) -> np.ndarray:
        key = (tuple(shape), np.dtype(dtype).str)
        ring = self.ring.setdefault(key, [])
        i = self.turn.get(key, 0)
        self.turn[key] = (i + 1) % self.slots
        if i == len(ring):
            t = torch.empty(shape, dtype=torch.from_numpy(np.empty(0, dtype)).dtype)
            ring.append((t.share_memory_().numpy(), t))
        self.made.append(ring[i])
        return ring[i][0]

    def swap(self, batch: dict) -> dict:
        for key, v in batch.items():
            for a, t in self.made:
                if v is a:
                    batch[key] = t
        self.made = []
        return batch


class _BatchItems(IterableDataset):
    """Every batch of the rank from its state on, epoch after epoch, numbered globally: a
    worker yields the batches j = worker (mod workers), so one DataLoader (its workers kept
    across epochs) returns them in order."""

    def __init__(self, batches: Batches, slots: int = 4):
        self.batches = batches
        self.slots = slots

    def __iter__(self) -> Iterator[dict]:
        b = self.batches
        info = get_worker_info()
        w, n = (info.id, info.num_workers) if info is not None else (0, 1)
        shared = _SharedImages(self.slots) if info is not None else None
        j, epoch, history, read = 0, b.epoch, b.history, b.read
        while True:
            order = b.order(epoch, history)
            for a in range(read, len(order), b.batch_size):
                if j % n == w:
                    rows = order[a:a + b.batch_size]
                    yield (b.ds.batch(rows) if shared is None
                           else shared.swap(b.ds.batch(rows, empty=shared)))
                j += 1
            epoch, history, read = epoch + 1, [], 0
            if not len(order):  # an empty split: nothing, ever
                return


class Loader:
    """One rank's resumable DataLoader (module docstring). Its DataLoader and workers live
    across epochs (workers started once, not once an epoch); `load_state_dict` and
    `set_epoch` start them again from the new position."""

    def __init__(self, batches: Batches, **dataloader_kwargs):
        self.batches = batches
        self._kwargs = {"batch_size": None, "collate_fn": _as_is, **dataloader_kwargs}
        self._it = None

    def __len__(self) -> int:
        return len(self.batches)

    def __iter__(self) -> Iterator[dict]:
        b = self.batches
        order_len = len(b.order())
        if self._it is None:
            slots = (self._kwargs.get("prefetch_factor") or 2) + 2
            self._it = iter(DataLoader(_BatchItems(b, slots), **self._kwargs))
        workers = bool(self._kwargs.get("num_workers"))
        while b.read < order_len:
            item = _tensors(next(self._it), own=workers)  # out of the ring before the next
            b.read = min(order_len, b.read + len(item["sample_id"]))
            yield item
        b.set_epoch(b.epoch + 1)

    def _restart(self) -> None:
        self._it = None  # the old DataLoader's workers end with it

    def set_epoch(self, epoch: int) -> None:
        self.batches.set_epoch(epoch)
        self._restart()

    def state_dict(self) -> dict:
        return self.batches.state_dict()

    def load_state_dict(self, state: dict) -> None:
        self.batches.load_state_dict(state)
        self._restart()


def _as_is(batch: dict) -> dict:
    """A worker's batch as it is (its images already shared tensors: `_SharedImages`)."""
    return batch


def _tensors(batch: dict, own: bool = False) -> dict:
    """Every numpy array of a batch as a tensor over the same memory (sample_id: strings);
    `own`: the shared tensors (a worker's ring) copied into the process's own memory."""
    return {k: torch.from_numpy(v) if isinstance(v, np.ndarray) and v.dtype != object
            else v.clone() if own and isinstance(v, torch.Tensor) and v.is_shared() else v
            for k, v in batch.items()}


def loader(ds, batch_size: int, seed: int = 0, rank: int = 0, world: int = 1,
           shuffle: bool = True, balance: str = "pad", epoch: int = 0, num_workers: int = 0,
           **dataloader_kwargs) -> Loader:
    """A Loader of `ds.batches(...)` through a torch DataLoader with `num_workers` (its
    other arguments as given: multiprocessing_context, pin_memory, prefetch_factor, ...)."""
    return Loader(ds.batches(batch_size, seed=seed, rank=rank, world=world, shuffle=shuffle,
                             balance=balance, epoch=epoch),
                  num_workers=num_workers, **dataloader_kwargs)


__all__ = ["Loader", "loader"]
