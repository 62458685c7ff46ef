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
The images cross in shared memory (`_Rings`): before its workers start, the training
process allocates each worker a ring of buffers (prefetch_factor + 2 batches) in the shapes
of the dataset's first sample; a worker decodes a batch's images straight into its next
slot and hands over only the slot's number, and the training process, whose mappings of the
buffers were made once, copies the images out (a memcpy, a few MB a batch) before it asks
for the next batch, which is what keeps a slot from being written while it is read (a
worker is at most `prefetch_factor` batches ahead). A fresh shared tensor a batch cost four
times the decoding (3,795 against 16,086 samples/s decoded in one process); a worker's own
ring handed over by descriptor each batch (mapped again by the training process each
time) cost 1.2x to 1.4x of this one's rate (benchmarks/reader/bench_dataloader.py). Images
of another shape (a shard of other crops) travel pickled. The label arrays (30 of them, a
few KB each) travel pickled in the batch and become tensors in the training process (a
tensor each would cost a descriptor each).
torch is imported here only (not a scenegen dependency).
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import NamedTuple

import numpy as np
import torch
from torch.utils.data import DataLoader, IterableDataset, get_worker_info

from .epochs import Batches


class _Rings:
    """Each worker's ring of image buffers, allocated in shared memory by the training
    process before the workers start (module docstring): `slots` batches of `batch_size`
    samples a worker, one array a name (rgb, mask, depth) in the shapes the dataset's
    first sample has. A worker writes a batch into its next slot (`empty`, Dataset.batch's
    argument) and hands over only the slot's number; the training process's mappings of
    the buffers are made once, so a batch costs it one copy and no mapping."""

    NAMES = ("rgb", "mask", "depth")

    def __init__(self, ds, batch_size: int, workers: int, slots: int):
        first = ds.batch([0]) if len(ds) else {}
        self.slots = slots
        self.tensors = [[{n: torch.from_numpy(np.empty((batch_size, *first[n].shape[1:]),
                                                         first[n].dtype)).share_memory_()
                          for n in self.NAMES if isinstance(first.get(n), np.ndarray)}
                         for _ in range(slots)] for _ in range(workers)]
        self.worker = None  # in a worker: its ring (arrays over the tensors) and turn
        self.turn = 0

    def start(self, w: int) -> None:
        """In worker w: its ring's buffers as arrays."""
        self.worker = [{n: t.numpy() for n, t in slot.items()} for slot in self.tensors[w]]
        self.turn = -1

    def next_slot(self) -> None:
        self.turn = (self.turn + 1) % self.slots

    def __call__(self, shape, dtype) -> np.ndarray:
        for a in self.worker[self.turn].values():
            if a.shape[1:] == tuple(shape[1:]) and a.dtype == dtype and shape[0] <= len(a):
                return a[:shape[0]]
        return np.empty(shape, dtype)  # another shape (a shard of other crops): pickled

    def hand_over(self, w: int, batch: dict) -> dict:
        """The batch with each array that lies in the ring replaced by its place in it."""
        slot = self.worker[self.turn]
        for key, v in batch.items():
            for name, a in slot.items():  # a view of a slot's buffer starts where it does
                if isinstance(v, np.ndarray) and v.ctypes.data == a.ctypes.data:
                    batch[key] = _InRing(w, self.turn, name, len(v))
        return batch

    def taken(self, v: _InRing) -> torch.Tensor:
        """In the training process: a copy of what a worker's batch holds in its ring."""
        return self.tensors[v.worker][v.slot][v.name][:v.n].clone()


class _InRing(NamedTuple):
    """A batch's array, where it lies in its worker's ring."""

    worker: int
    slot: int
    name: str
    n: int


class _BatchItems(IterableDataset):
    """Every batch of the rank from its state on, epoch after epoch, numbered globally: a
    worker yields the batches j = worker (mod workers), so one DataLoader (its workers kept
    across epochs) returns them in order."""

    def __init__(self, batches: Batches, rings: _Rings | None = None):
        self.batches = batches
        self.rings = rings

    def __iter__(self) -> Iterator[dict]:
        b = self.batches
        info = get_worker_info()
        w, n = (info.id, info.num_workers) if info is not None else (0, 1)
        rings = self.rings if info is not None else None
        if rings is not None:
            rings.start(w)
        j, epoch, history, read = 0, b.epoch, b.history, b.read
        while True:
            order = b.order(epoch, history)
            for a in range(read, len(order), b.batch_size):
                if j % n == w:
                    rows = order[a:a + b.batch_size]
                    if rings is None:
                        yield b.ds.batch(rows)
                    else:
                        rings.next_slot()
                        yield rings.hand_over(w, b.ds.batch(rows, empty=rings))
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
        self._rings = None

    def __len__(self) -> int:
        return len(self.batches)

    def __iter__(self) -> Iterator[dict]:
        b = self.batches
        order_len = len(b.order())
        workers = self._kwargs.get("num_workers") or 0
        if self._it is None:
            slots = (self._kwargs.get("prefetch_factor") or 2) + 2
            self._rings = _Rings(b.ds, b.batch_size, workers, slots) if workers else None
            self._it = iter(DataLoader(_BatchItems(b, self._rings), **self._kwargs))
        while b.read < order_len:
            item = _tensors(next(self._it), self._rings)  # out of the ring before the next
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
    """A worker's batch as it is (its images in its ring: `_Rings`)."""
    return batch


def _tensors(batch: dict, rings: _Rings | None = None) -> dict:
    """Every numpy array of a batch as a tensor over the same memory (sample_id: strings);
    what a worker left in its ring (`rings`) copied into the process's own memory."""
    return {k: torch.from_numpy(v) if isinstance(v, np.ndarray) and v.dtype != object
            else rings.taken(v) if isinstance(v, _InRing) else v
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
