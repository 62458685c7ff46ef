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
        by_source = {r["source_path"]: mid for mid, r in models.items()}
        out = {}
        for name, ids in doc.items():
            if name not in ("train", "val", "test"):
                continue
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
