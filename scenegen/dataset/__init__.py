"""Reading a built dataset, for the trainer (no torch dependency; loader.py uses it if there).

    ds = scenegen.dataset.open("dataset/", split="train")
    ds = scenegen.dataset.open("s3://bucket/dataset", cache="/scratch/mirror")  # a store
    len(ds); s = ds[0]; s["rgb"] (S, S, 3) uint8, s["mask"] (S, S) bool, s["depth"] float32 m
    for s in ds.iter(shuffle=True, seed=0): ...
    ds.depth_views(model_id, 80) -> (80, S, S) float32 normalised depth

Splits are object-disjoint: by model, from files like `manifests/splits.example.json`
({"train": [...], "val": [...], "test": [...]} of model ids or source paths), or else a seeded
split by model id (default fractions 0.8 / 0.1 / 0.1).

    opening.py   which shards are served: footers against the manifest, digests, stale ones
    indexing.py  splits, the (shard, row) index, the visiting order, ranks' equal shares
    epochs.py    Batches: one rank's batches, epoch after epoch, resumable exactly
    loader.py    a torch DataLoader of those batches, at the reader's speed (imports torch)
    decoding.py  encoded image columns to arrays, one row or a shard's rows at once
    reader.py    Dataset: the decoded-shard cache, rows, batches, iteration, depth views
    sources.py   where the files are read from: a folder, or a URL through a local mirror
"""

from .indexing import seeded_split
from .opening import validate_columns, validate_row
from .reader import Dataset, open

__all__ = ["Dataset", "open", "seeded_split", "validate_columns", "validate_row"]
