"""Indexing a dataset: object-disjoint splits by model, the (shard, row) index of a split,
and the order samples are visited in."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterator
from pathlib import Path

import numpy as np


def seeded_split(model_ids: list[str], seed: int = 0,
                 fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)) -> dict[str, str]:
    """model id -> 'train' | 'val' | 'test', stable for a given seed and id."""
    out = {}
    for mid in sorted(set(model_ids)):
        h = int(hashlib.sha256(f"{seed}:{mid}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
        out[mid] = "train" if h < fractions[0] else ("val" if h < fractions[0] + fractions[1]
                                                     else "test")
    return out


def build_index(model_ids: list[list[str]], split_of: dict[str, str], split: str | None
                ) -> np.ndarray:
    """(N, 2) int64 (shard position, row) of every row of the split (None: every row)."""
    index = [(k, i) for k, mids in enumerate(model_ids) for i, mid in enumerate(mids)
             if split is None or split_of.get(mid) == split]
    return np.asarray(index, dtype=np.int64).reshape(-1, 2)


def read_splits(split_file, models: dict, seed: int) -> dict[str, str]:
    """model id -> split: from a split file (model ids or source paths per split), or seeded."""
    if split_file is not None:
        from ..errors import UsageError

        try:
            doc = json.loads(Path(split_file).read_text())
        except OSError as exc:
            raise UsageError(f"split file {split_file}: cannot be read ({exc.strerror})") from None
        except ValueError as exc:
            raise UsageError(f"split file {split_file}: not JSON ({exc})") from None
        if not (isinstance(doc, dict) and doc.keys() & {"train", "val", "test"}
                and all(isinstance(v, list) for v in doc.values())):
            raise UsageError(f"split file {split_file}: expected "
                             f'{{"train": [...], "val": [...], "test": [...]}} of model ids or '
                             f"source paths")
        unknown = sorted(set(doc) - {"train", "val", "test"})
        if unknown:
            raise UsageError(f"split file {split_file}: key {unknown[0]!r} is not a split "
                             f"(the keys are train, val and test; a misspelt one would leave "
                             f"its models out of every split)")
        by_source = {r["source_path"]: mid for mid, r in models.items()}
        out = {}
        for name, ids in doc.items():
            for x in ids:
                mid = by_source.get(x, x)
                if out.get(mid, name) != name:
                    raise UsageError(f"split file {split_file}: {x} is in both {out[mid]!r} "
                                     f"and {name!r} (splits are by model and disjoint: a "
                                     f"model in two would be trained and tested on); list "
                                     f"it once")
                out[mid] = name
        if not set(out) & set(models):
            listed = [x for v in doc.values() for x in v]
            raise UsageError(f"split file {split_file}: none of its {len(listed)} entries is a "
                             f"model id or source path of this dataset (first: "
                             f"{listed[0] if listed else 'none'}; the dataset's: "
                             f"{sorted(by_source)[:3]})")
        return out
    return seeded_split(list(models), seed)


def order(index: np.ndarray, n_shards: int, shuffle: bool, seed: int, buffer: int
          ) -> Iterator[int]:
    """Sample positions in shard order, or shuffled: shards in random order, rows through a
    shuffle buffer of `buffer`."""
    if not shuffle:
        yield from range(len(index))
        return
    rng = np.random.default_rng(seed)
    order = rng.permutation(n_shards)
    buf: list[int] = []
    by_shard = {k: np.nonzero(index[:, 0] == k)[0] for k in order}
    for k in order:
        for i in by_shard[k]:
            buf.append(int(i))
            if len(buf) >= buffer:
                j = int(rng.integers(len(buf)))
                buf[j], buf[-1] = buf[-1], buf[j]
                yield buf.pop()
    rng.shuffle(buf)
    yield from buf


BALANCES = ("pad", "drop", "shards")


def epoch_sequence(index: np.ndarray, n_shards: int, seed: int = 0, epoch: int = 0,
                   shuffle: bool = True) -> np.ndarray:
    """The epoch's one order of every sample position (into `index`), whatever the world:
    the shards in a seeded random order, each shard's rows in a seeded random order of
    their own (`shuffle`; else shard and row order). O(samples)."""
    index = np.asarray(index).reshape(-1, 2)
    by_shard = np.argsort(index[:, 0], kind="stable")
    starts = np.concatenate([[0], np.cumsum(np.bincount(index[:, 0], minlength=n_shards))])
    shards = _shard_order(n_shards, seed, epoch, shuffle)
    return _in_epoch_order([by_shard[starts[k]:starts[k + 1]] for k in shards], shards, seed,
                           epoch, shuffle)


def _shard_order(n_shards: int, seed: int, epoch: int, shuffle: bool) -> np.ndarray:
    """The epoch's order of the shards: seeded by (seed, epoch), or shard order."""
    if not shuffle:
        return np.arange(n_shards)
    return np.random.default_rng([int(seed), int(epoch)]).permutation(n_shards)


def _in_epoch_order(rows_of: list, shards, seed: int, epoch: int, shuffle: bool) -> np.ndarray:
    """The rows of each of `shards` (`rows_of[i]` those of shards[i]) one shard after the
    other, each shard's in its own seeded order (seed, epoch, shard) when `shuffle`."""
    out = [rows[np.random.default_rng([int(seed), int(epoch), int(k)]).permutation(len(rows))]
           if shuffle else rows for rows, k in zip(rows_of, shards)]
    return np.concatenate(out).astype(np.int64) if out else np.zeros(0, np.int64)


def _slices(seq: np.ndarray, world: int, balance: str) -> tuple[np.ndarray, int]:
    """(the sequence as the world's ranks read it: padded by repeating its start ("pad") or
    cut ("drop") to a multiple of `world`, each rank's share `per` long and contiguous)."""
    n = len(seq)
    per = -(-n // world) if balance == "pad" else n // world
    if balance == "pad" and n:
        seq = np.resize(seq, per * world)  # repeats from the start, as often as it takes
    return seq[:per * world], per


def remaining(seq: np.ndarray, history: list, balance: str) -> np.ndarray:
    """`seq` less what a resumed epoch has read: `history` is [[world, read], ...], each a
    run of the epoch in `world` ranks of which every rank read its first `read` samples (an
    int, or one count a rank), applied in turn; the order of the rest is kept. A sample read
    as another's padding counts as read."""
    for world, read in history:
        world = int(world)
        reads = [int(read)] * world if np.isscalar(read) else [int(x) for x in read]
        if len(reads) != world:
            raise ValueError(f"resume state: {len(reads)} counts for a world of {world}")
        ranks, per = _slices(np.arange(len(seq)), world, balance)
        done = np.zeros(len(seq), bool)
        for r, c in enumerate(reads):
            done[ranks[r * per:r * per + min(max(c, 0), per)]] = True
        seq = seq[~done]
    return seq


def partition(index: np.ndarray, n_shards: int, seed: int = 0, epoch: int = 0, rank: int = 0,
              world: int = 1, worker: int = 0, workers: int = 1, shuffle: bool = True,
              balance: str = "pad", history: list | None = None) -> np.ndarray:
    """The sample positions (into `index`) that task (rank, worker) reads in epoch `epoch`,
    in the order it reads them.

    The epoch's order is a function of (seed, epoch) alone (`epoch_sequence`). Each rank
    reads one contiguous run of it, and every rank as many samples (so as many batches) as
    every other: `balance` "pad" repeats the order's first samples to fill the last ranks
    (as torch's DistributedSampler pads), "drop" leaves the last len % world out; a world
    larger than the shard count works. A run splits at most world - 1 shards between two
    ranks (each such shard is fetched by both: read amplification at most (shards + world
    - 1) / shards). "shards": the older rule, whole shards dealt to the rank with the fewest
    samples so far, uneven counts. A rank's run is split among its `workers` in contiguous
    parts (within one sample of each other). `history` (`remaining`): the runs of a resumed
    epoch already read; the rest is shared out the same way, among any world size."""
    if not (0 <= rank < world and 0 <= worker < workers):
        raise ValueError(f"rank {rank} of {world}, worker {worker} of {workers}: out of range")
    if balance not in BALANCES:
        raise ValueError(f"balance {balance!r}: one of {', '.join(BALANCES)}")
    if balance == "shards":
        if history:
            raise ValueError("balance 'shards' cannot resume mid-epoch: use pad or drop")
        return _whole_shards(index, n_shards, seed, epoch, rank, world, worker, workers, shuffle)
    seq = epoch_sequence(index, n_shards, seed, epoch, shuffle)
    if history:
        seq = remaining(seq, history, balance)
    ranks, per = _slices(seq, world, balance)
    mine = ranks[rank * per:(rank + 1) * per]
    bounds = (np.arange(workers + 1) * len(mine)) // workers
    return mine[bounds[worker]:bounds[worker + 1]].astype(np.int64)


def _whole_shards(index, n_shards, seed, epoch, rank, world, worker, workers, shuffle):
    """The older partition: whole shards to the rank (then the worker) with the fewest
    samples so far, ties to the lowest; uneven counts."""
    rows_of = [np.nonzero(index[:, 0] == k)[0] for k in range(n_shards)]
    mine = _share(_shard_order(n_shards, seed, epoch, shuffle), [len(r) for r in rows_of],
                  world, rank)
    mine = _share(np.asarray(mine, dtype=np.int64), [len(r) for r in rows_of], workers, worker)
    return _in_epoch_order([rows_of[int(k)] for k in mine], mine, seed, epoch, shuffle)


def _share(shards: np.ndarray, sizes: list[int], parts: int, part: int) -> list[int]:
    """The shards of `shards` (in their order) that part `part` of `parts` gets: each in turn
    to the part with the fewest samples so far, ties to the lowest part."""
    load = [0] * parts
    got: list[int] = []
    for k in shards:
        p = min(range(parts), key=lambda j: (load[j], j))
        load[p] += sizes[int(k)]
        if p == part:
            got.append(int(k))
    return got
