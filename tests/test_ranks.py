"""Ranks and workers (dataset/indexing.py partition, Dataset.epoch): every rank of any world
(1 to 8, and more ranks than shards) reads as many samples as every other, padded or
dropped; their union is the dataset (exactly once with drop); the epoch's order depends on
(seed, epoch) alone; a resumed epoch reads the rest exactly once in another world size; and
the older whole-shard rule ("shards") still deals disjoint whole shards."""

import numpy as np
import pytest

from scenegen.dataset.indexing import partition


def _index(sizes) -> np.ndarray:
    return np.array([(k, r) for k, n in enumerate(sizes) for r in range(n)], dtype=np.int64)


SIZES = [7, 30, 1, 12, 12, 40, 3, 9, 25, 18, 5, 11, 22]  # 13 shards of uneven sizes


@pytest.mark.parametrize("world", [1, 2, 3])
def test_whole_shards_are_read_exactly_once_by_disjoint_tasks(world):
    index = _index(SIZES)
    for epoch in (0, 1):
        got, owner = [], {}
        for rank in range(world):
            for worker in range(2):
                mine = partition(index, len(SIZES), seed=5, epoch=epoch, rank=rank,
                                 world=world, worker=worker, workers=2, balance="shards")
                got.append(mine)
                for k in set(index[mine, 0].tolist()):  # a shard belongs to one task
                    assert owner.setdefault(k, (rank, worker)) == (rank, worker)
        every = np.concatenate(got)
        assert len(every) == len(index) and sorted(every.tolist()) == list(range(len(index)))
        loads = [sum(len(g) for g in got[2 * r:2 * r + 2]) for r in range(world)]
        assert max(loads) - min(loads) <= max(SIZES)  # as even as whole shards allow


def test_the_epochs_order_depends_on_seed_and_epoch_alone():
    index = _index(SIZES)
    one = partition(index, len(SIZES), seed=5, epoch=3)
    assert np.array_equal(one, partition(index, len(SIZES), seed=5, epoch=3))
    assert not np.array_equal(one, partition(index, len(SIZES), seed=5, epoch=4))
    assert not np.array_equal(one, partition(index, len(SIZES), seed=6, epoch=3))
    # every rank of any world reads its samples in the order of the one epoch order
    rank_of = {int(p): i for i, p in enumerate(one)}
    for world in (2, 3):
        for rank in range(world):
            mine = partition(index, len(SIZES), seed=5, epoch=3, rank=rank, world=world,
                             balance="shards")
            by_shard = {}
            for p in mine:
                by_shard.setdefault(int(index[p, 0]), []).append(rank_of[int(p)])
            assert all(v == sorted(v) for v in by_shard.values())  # a shard's rows keep their order
    plain = partition(index, len(SIZES), shuffle=False)
    assert plain.tolist() == list(range(len(index)))
    with pytest.raises(ValueError, match="out of range"):
        partition(index, len(SIZES), rank=2, world=2)


N = sum(SIZES)


@pytest.mark.parametrize("world", [1, 2, 3, 4, 5, 6, 7, 8, 20])  # 20 ranks, 13 shards
@pytest.mark.parametrize("balance", ["pad", "drop"])
def test_every_rank_reads_as_many_samples_as_every_other(world, balance):
    from scenegen.dataset.indexing import epoch_sequence

    index = _index(SIZES)
    seq = epoch_sequence(index, len(SIZES), seed=5, epoch=2)
    per = -(-N // world) if balance == "pad" else N // world
    got = []
    for rank in range(world):
        mine = partition(index, len(SIZES), seed=5, epoch=2, rank=rank, world=world,
                         balance=balance)
        assert len(mine) == per, (rank, len(mine))
        got.append(mine)
        workers = [partition(index, len(SIZES), seed=5, epoch=2, rank=rank, world=world,
                             worker=w, workers=3, balance=balance) for w in range(3)]
        assert np.array_equal(np.concatenate(workers), mine)  # its workers split its run
    every = np.concatenate(got)
    # each rank a contiguous run of the one epoch order (padded from its start)
    assert np.array_equal(every, np.resize(seq, per * world)[:per * world])
    if balance == "pad":
        assert set(every.tolist()) == set(range(N)) and len(every) - N < world
    else:
        assert len(set(every.tolist())) == len(every) == N - N % world


@pytest.mark.parametrize("balance", ["pad", "drop"])
def test_an_epoch_stopped_on_8_ranks_is_read_to_its_end_on_4_exactly_once(balance):
    """8 ranks each read 11 samples, then the job is resumed on 4 (then on 3, after 5
    more each): every sample the 8 had not read is read once, none of theirs again."""
    from scenegen.dataset.indexing import epoch_sequence

    index = _index(SIZES)
    kw = {"seed": 5, "epoch": 1, "balance": balance}
    first = [partition(index, len(SIZES), rank=r, world=8, **kw)[:11] for r in range(8)]
    hist = [[8, 11]]
    second = [partition(index, len(SIZES), rank=r, world=4, history=hist, **kw)[:5]
              for r in range(4)]
    hist.append([4, 5])
    third = [partition(index, len(SIZES), rank=r, world=3, history=hist, **kw)
             for r in range(3)]
    assert len({len(x) for x in third}) == 1  # the last run is even too
    read = np.concatenate(first + second + third).tolist()
    if balance == "drop":  # each dropped run leaves its remainder out, never repeats
        assert len(read) == len(set(read)) and N - len(read) < 8 + 4 + 3
    else:  # pads repeat a few: every sample at least once
        assert set(read) == set(range(N)) and len(read) - N < 8 + 4 + 3
    # what the rest is does not depend on the world it was read in: the same order
    seq = epoch_sequence(index, len(SIZES), seed=5, epoch=1).tolist()
    rest = [p for p in seq if p not in set(np.concatenate(first).tolist())]
    again = np.concatenate([partition(index, len(SIZES), rank=r, world=1, history=[[8, 11]],
                                      **kw) for r in range(1)]).tolist()
    assert again == rest
