"""Ranks and workers (dataset/indexing.py partition, Dataset.epoch): every task of an epoch
reads disjoint whole shards, their union is the dataset exactly once for worlds of 1, 2 and 3
ranks of 2 DataLoader workers, and the epoch's order depends on (seed, epoch) alone."""

import numpy as np
import pytest

from scenegen.dataset.indexing import partition


def _index(sizes) -> np.ndarray:
    return np.array([(k, r) for k, n in enumerate(sizes) for r in range(n)], dtype=np.int64)


SIZES = [7, 30, 1, 12, 12, 40, 3, 9, 25, 18, 5, 11, 22]  # 13 shards of uneven sizes


@pytest.mark.parametrize("world", [1, 2, 3])
def test_every_sample_is_read_exactly_once_by_disjoint_shards(world):
    index = _index(SIZES)
    for epoch in (0, 1):
        got, owner = [], {}
        for rank in range(world):
            for worker in range(2):
                mine = partition(index, len(SIZES), seed=5, epoch=epoch, rank=rank,
                                 world=world, worker=worker, workers=2)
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
            mine = partition(index, len(SIZES), seed=5, epoch=3, rank=rank, world=world)
            by_shard = {}
            for p in mine:
                by_shard.setdefault(int(index[p, 0]), []).append(rank_of[int(p)])
            assert all(v == sorted(v) for v in by_shard.values())  # a shard's rows keep their order
    plain = partition(index, len(SIZES), shuffle=False)
    assert plain.tolist() == list(range(len(index)))
    with pytest.raises(ValueError, match="out of range"):
        partition(index, len(SIZES), rank=2, world=2)
