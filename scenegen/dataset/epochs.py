"""One rank's batches, epoch after epoch, resumable at the next unread sample (no torch).

    ds = scenegen.dataset.open("dataset/", split="train")
    stream = ds.batches(256, seed=0, rank=rank, world=world)
    for b in stream: ...                       # one epoch's batches, dicts as ds.batch gives
    torch.save({"data": stream.state_dict(), ...}, "ckpt.pt")
    stream.load_state_dict(ckpt["data"])       # in any world size: the rest of the epoch

The state follows torch's convention (as torchdata's StatefulDataLoader does): a dict of
plain values. It records the epoch, its order's parameters (seed, shuffle, balance) and what
has been read of it: one [world, samples read a rank] per run of the epoch, so a job stopped
at step 9,000 on 8 ranks and resumed on 4 reads every sample the 8 had not, exactly once
each (indexing.remaining), in the epoch's order. Ranks read in step (every rank the same
count, as a collective a step keeps them); where they do not, `merged([state of each
rank])` gives the one state with every rank's own count.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

STATE_VERSION = 1


class Batches:
    def __init__(self, ds, batch_size: int, seed: int = 0, rank: int = 0, world: int = 1,
                 shuffle: bool = True, balance: str = "pad", epoch: int = 0):
        if batch_size < 1:
            raise ValueError(f"batch_size {batch_size}: at least 1")
        if not 0 <= rank < world:
            raise ValueError(f"rank {rank} of {world}: out of range")
        if balance not in ("pad", "drop"):
            raise ValueError(f"balance {balance!r}: pad or drop (whole shards cannot resume)")
        self.ds, self.batch_size = ds, int(batch_size)
        self.seed, self.rank, self.world = int(seed), int(rank), int(world)
        self.shuffle, self.balance, self.epoch = bool(shuffle), balance, int(epoch)
        self.history: list = []  # the earlier runs of this epoch: [[world, read], ...]
        self.read = 0  # samples of this run's order handed out so far

    def order(self, epoch: int | None = None, history: list | None = None) -> np.ndarray:
        """This rank's sample indices for the current run of its epoch (or of `epoch`, after
        the runs `history`)."""
        if epoch is None:
            epoch, history = self.epoch, self.history
        return self.ds.epoch(self.seed, epoch, self.rank, self.world, shuffle=self.shuffle,
                             balance=self.balance, history=history or None)

    def __len__(self) -> int:
        """Batches left in this epoch."""
        return -(-max(0, len(self.order()) - self.read) // self.batch_size)

    def __iter__(self) -> Iterator[dict]:
        order = self.order()
        for a in range(self.read, len(order), self.batch_size):
            idx = order[a:a + self.batch_size]
            batch = self.ds.batch(idx)
            self.read = a + len(idx)
            yield batch
        self.set_epoch(self.epoch + 1)

    def set_epoch(self, epoch: int) -> None:
        """Start epoch `epoch` from its beginning (as DistributedSampler.set_epoch)."""
        self.epoch, self.history, self.read = int(epoch), [], 0

    def state_dict(self) -> dict:
        return {"version": STATE_VERSION, "seed": self.seed, "epoch": self.epoch,
                "shuffle": self.shuffle, "balance": self.balance, "samples": len(self.ds),
                "history": [*self.history, [self.world, self.read]]}

    def load_state_dict(self, state: dict) -> None:
        """Resume where `state` stood, in this stream's world (any size)."""
        if state.get("version") != STATE_VERSION:
            raise ValueError(f"a reader state of version {state.get('version')}; this "
                             f"scenegen reads version {STATE_VERSION}")
        for k in ("seed", "shuffle", "balance"):
            if state[k] != getattr(self, k):
                raise ValueError(f"the state's {k} is {state[k]!r}, this stream's "
                                 f"{getattr(self, k)!r}: resume with the same {k}")
        if state["samples"] != len(self.ds):
            raise ValueError(f"the state is of a split of {state['samples']} samples, this one "
                             f"has {len(self.ds)}: resume on the dataset it was made on")
        self.epoch = int(state["epoch"])
        self.history = [list(h) for h in state["history"]]
        self.read = 0


def merged(states: list[dict]) -> dict:
    """One state from every rank's own (rank order), where ranks read different counts."""
    first = dict(states[0])
    for s in states[1:]:
        if {k: v for k, v in s.items() if k != "history"} != \
                {k: v for k, v in first.items() if k != "history"} or \
                s["history"][:-1] != first["history"][:-1]:
            raise ValueError("the ranks' states are of different epochs or orders")
    world = first["history"][-1][0]
    if len(states) != world:
        raise ValueError(f"{len(states)} states for a world of {world}")
    first["history"] = [*first["history"][:-1], [world, [s["history"][-1][1] for s in states]]]
    return first
