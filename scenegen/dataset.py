"""Reading a built dataset, for the trainer (no torch dependency).

    ds = scenegen.dataset.open("dataset/", split="train")
    len(ds); s = ds[0]; s["rgb"] (S, S, 3) uint8, s["mask"] (S, S) bool, s["depth"] float32 m
    for s in ds.iter(shuffle=True, seed=0): ...
    ds.depth_views(model_id, 80) -> (80, S, S) float32 normalised depth

Splits are object-disjoint: by model, from `manifests/splits.json`-style files
({"train": [...], "val": [...], "test": [...]} of model ids or source paths), or else a seeded
split by model id (default fractions 0.8 / 0.1 / 0.1).
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from collections.abc import Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from .errors import DamagedFileError, StaleShardError
from .store import parquet, paths
from .store.built_from import CatalogState
from .store.images import (
    decode_arrays,
    decode_depth,
    decode_mask,
    decode_rgb,
    decode_unit_depth,
    is_array,
)
from .store.manifest import file_problem, read_manifest
from .store.schema import CROP_COLUMNS, IMAGE_COLUMNS, LABEL_FIELDS, SCHEMA_VERSION

_ARRAYS = {"cam_K": (3, 3), "crop_K": (3, 3), "cam_R_m2c": (3, 3), "cam_R_w2c": (3, 3)}


def seeded_split(model_ids: list[str], seed: int = 0,
                 fractions: tuple[float, float, float] = (0.8, 0.1, 0.1)) -> dict[str, str]:
    """model id -> 'train' | 'val' | 'test', stable for a given seed and id."""
    out = {}
    for mid in sorted(set(model_ids)):
        h = int(hashlib.sha256(f"{seed}:{mid}".encode()).hexdigest()[:8], 16) / 0xFFFFFFFF
        out[mid] = "train" if h < fractions[0] else ("val" if h < fractions[0] + fractions[1]
                                                     else "test")
    return out


class Dataset:
    def __init__(self, root: str | Path, split: str | None = None,
                 split_file: str | Path | None = None, split_seed: int = 0,
                 cache_shards: int = 4, on_error: str = "raise", verify: bool = False):
        """`on_error="skip"` leaves out shard files that cannot be read (listed in
        `unreadable`) instead of raising: what the QA report uses on a damaged dataset.
        `verify`: hash every crop shard and compare it with the sha256 the manifest records
        (DamagedFileError on a mismatch); without it, every page read is still checked
        against its own CRC, so damaged bytes raise instead of decoding wrong."""
        self.root = Path(root)
        manifest = read_manifest(self.root)
        if manifest is None:
            raise FileNotFoundError(f"{self.root}: no manifest.json; is this a scenegen build "
                                    f"output? (scenegen build --out {self.root})")
        self.manifest = manifest
        self.models = {r["model_id"]: r for r in parquet.read(self.root / paths.MODELS)}
        catalog = CatalogState(self.models.values())
        self.split_of = self._splits(split_file, split_seed)
        self._shards: list[Path] = []
        self._digests: list[dict] = []  # each shard's {"bytes", "sha256"} when opened
        self.unreadable: list[Path] = []
        self.stale: list[Path] = []
        index: list[tuple[int, int]] = []
        for e in sorted(self.manifest["shards"], key=lambda e: e["index"]):
            if e.get("status") != "complete":
                continue
            path = paths.shard_path(self.root, paths.CROPS, e["index"])
            want = e.get("files", {}).get(paths.CROPS, {})
            if verify:
                _verify_file(path, want)
            try:
                mids = _open_shard(path, e, manifest, catalog, self.models)
            except StaleShardError:
                if on_error != "skip":
                    raise
                self.stale.append(path)
                continue
            except Exception:
                if on_error != "skip":
                    raise
                self.unreadable.append(path)
                continue
            k = len(self._shards)
            self._shards.append(path)
            self._digests.append(want)
            index += [(k, i) for i, mid in enumerate(mids)
                      if split is None or self.split_of.get(mid) == split]
        self._index = np.asarray(index, dtype=np.int64).reshape(-1, 2)
        self._cache_size = cache_shards
        self._fresh_caches()

    def _fresh_caches(self) -> None:
        """Per-process state: decoded shard columns, depth views, the lock guarding them, and
        the shards whose bytes this process has checked against the digests of `open`."""
        self._cache: OrderedDict[int, dict] = OrderedDict()
        self._depth_views: dict[tuple[str, int], dict] = {}
        self._lock = threading.Lock()
        self._checked: set[int] = set()

    def __getstate__(self) -> dict:
        """Paths, the index and the shards' digests only: a DataLoader with spawned workers
        pickles the dataset (no open handles or locks travel; each process rebuilds its
        caches lazily, and checks each shard's bytes against the digests the dataset was
        opened with before it serves a row of it: a file replaced since is refused)."""
        state = self.__dict__.copy()
        for k in ("_cache", "_depth_views", "_lock", "_checked"):
            state.pop(k, None)
        return state

    def _check_once(self, k: int) -> None:
        """Shard k's bytes against the digest it was opened with, once per process (the
        whole-file sha256: page CRCs do not cover page headers or the footer)."""
        if k in self._checked:
            return
        _verify_file(self._shards[k], self._digests[k],
                     fix="or it was replaced since this dataset was opened: nothing of it is "
                         "served (open the dataset again; re-running the build rebuilds a "
                         "damaged shard)")
        self._checked.add(k)

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._fresh_caches()

    def _splits(self, split_file, seed: int) -> dict[str, str]:
        if split_file is not None:
            doc = json.loads(Path(split_file).read_text())
            by_source = {r["source_path"]: mid for mid, r in self.models.items()}
            out = {}
            for name, ids in doc.items():
                if name not in ("train", "val", "test"):
                    continue
                for x in ids:
                    out[by_source.get(x, x)] = name
            return out
        return seeded_split(list(self.models), seed)

    def __len__(self) -> int:
        return len(self._index)

    def _shard(self, k: int) -> dict:
        with self._lock:
            if k in self._cache:
                self._cache.move_to_end(k)
                return self._cache[k]
            self._check_once(k)
            cols = parquet.columns(self._shards[k])
            validate_columns(self._shards[k], cols)
            self._cache[k] = cols
            if len(self._cache) > self._cache_size:
                self._cache.popitem(last=False)
            return cols

    def row(self, i: int) -> dict:
        """The raw row (encoded images as bytes) of sample i."""
        row = self._raw(i)
        for name in IMAGE_COLUMNS:
            if isinstance(row.get(name), np.ndarray):
                row[name] = row[name].tobytes()
        return row

    def _raw(self, i: int) -> dict:
        """The row as cached: fixed-size encoded images are uint8 rows of the shard's buffer."""
        k, r = self._index[i]
        cols = self._shard(int(k))
        return {name: col[r] for name, col in cols.items()}

    def __getitem__(self, i: int) -> dict:
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return self.decode(self._raw(i))

    @staticmethod
    def decode(row: dict) -> dict:
        out = {k: row[k] for k in LABEL_FIELDS if k in row}
        out["rgb"] = decode_rgb(row["rgb"])
        out["mask"] = decode_mask(row["mask_visib"])
        out["depth"] = decode_depth(row["depth"], row["depth_scale_mm"])
        for k, shape in _ARRAYS.items():
            out[k] = np.asarray(row[k], dtype=np.float64).reshape(shape)
        return out

    def rows_sampled(self, indices) -> list[dict]:
        """Raw rows of samples `indices`, reading only the row groups that hold them (cheap
        random access on a large dataset: no whole shard is loaded)."""
        by_shard: dict[int, list[tuple[int, int]]] = {}
        for pos, i in enumerate(indices):
            k, r = self._index[int(i)]
            by_shard.setdefault(int(k), []).append((pos, int(r)))
        out: list[dict | None] = [None] * len(indices)
        for k, items in by_shard.items():
            with self._lock:
                self._check_once(k)
            rows = parquet.read_rows(self._shards[k], [r for _, r in items])
            for row in rows:
                validate_row(self._shards[k], row)
            for (pos, _), row in zip(items, rows):
                out[pos] = row
        return out

    def batch(self, indices, threads: int = 0, raw_depth: bool = False) -> dict[str, np.ndarray]:
        """Samples `indices` stacked: rgb (B, S, S, 3) uint8, mask (B, S, S) bool, depth
        (B, S, S) float32 metres, and every label column as an array (B, ...) or a list of
        strings. Columns are taken from each shard's cache in one pass per shard: schema-2
        images decode as whole arrays (one vectorised filter per column); schema-1 PNGs
        decode per row, on `threads` threads if > 0 (PNG decoding releases the GIL).
        `raw_depth`: depth stays uint16 (mm = value * depth_scale_mm, the label column), half
        the bytes of float32, for a trainer that converts on the GPU."""
        idx = np.asarray(indices, dtype=np.int64).ravel()
        if len(idx) and (idx.min() < -len(self) or idx.max() >= len(self)):
            raise IndexError(f"batch index out of range for {len(self)} samples")
        idx = np.where(idx < 0, idx + len(self), idx)
        if not len(idx):
            return {"rgb": np.zeros((0,), np.uint8), "mask": np.zeros((0,), bool),
                    "depth": np.zeros((0,), np.float32), **{k: [] for k in LABEL_FIELDS}}
        loc = self._index[idx]
        shards = np.unique(loc[:, 0])
        if len(shards) == 1:  # no reordering needed
            return self._shard_batch(int(shards[0]), loc[:, 1], threads, raw_depth)
        out: dict = {}
        for k in shards:
            sel = np.nonzero(loc[:, 0] == k)[0]
            part = self._shard_batch(int(k), loc[sel, 1], threads, raw_depth)
            for key, v in part.items():
                if key not in out:
                    out[key] = ([None] * len(idx) if isinstance(v, list)
                                else np.empty((len(idx),) + v.shape[1:], v.dtype))
                if isinstance(v, list):
                    for j, x in zip(sel, v):
                        out[key][j] = x
                else:
                    out[key][sel] = v
        return out

    def _shard_batch(self, k: int, rows: np.ndarray, threads: int, raw_depth: bool = False) -> dict:
        cols = self._shard(k)
        out: dict = {}
        enc = {name: cols[name] for name in IMAGE_COLUMNS}
        if all(isinstance(c, np.ndarray) for c in enc.values()):  # schema 2: fixed-size arrays
            out["rgb"] = decode_arrays(enc["rgb"][rows], inplace=True)
            out["mask"] = decode_arrays(enc["mask_visib"][rows], inplace=True)
            depth = decode_arrays(enc["depth"][rows], inplace=True)
            if raw_depth:
                out["depth"] = np.ascontiguousarray(depth)
            else:
                scale = (np.asarray(cols["depth_scale_mm"][rows], np.float64) / 1000.0).astype(np.float32)
                depth = depth.astype(np.float32)
                depth *= scale[:, None, None]
                out["depth"] = depth
        else:
            raw = [{n: enc[n][r] for n in IMAGE_COLUMNS} | {"depth_scale_mm": cols["depth_scale_mm"][r]}
                   for r in rows]
            if threads > 0:
                with ThreadPoolExecutor(threads) as pool:
                    images = list(pool.map(_decode_images, raw))
            else:
                images = [_decode_images(r) for r in raw]
            for j, key in enumerate(("rgb", "mask", "depth")):
                out[key] = np.stack([im[j] for im in images])
            if raw_depth:  # back to the stored integers, as schema 2 gives them
                mm = np.asarray(cols["depth_scale_mm"][rows], np.float64)[:, None, None]
                out["depth"] = np.rint(out["depth"] * 1000.0 / mm).astype(np.uint16)
        for key in LABEL_FIELDS:
            col = cols[key]
            out[key] = col[rows] if isinstance(col, np.ndarray) else [col[r] for r in rows]
        for key, shape in _ARRAYS.items():
            out[key] = np.asarray(out[key], dtype=np.float64).reshape((-1,) + shape)
        return out

    def __iter__(self) -> Iterator[dict]:
        return self.iter()

    def iter(self, shuffle: bool = False, seed: int = 0, buffer: int = 1024,
             threads: int = 0, chunk: int = 64) -> Iterator[dict]:
        """In shard order, or shuffled: shards in random order, rows through a shuffle buffer.

        Samples are decoded `chunk` at a time through `batch` (vectorised for schema 2;
        schema-1 PNGs on `threads` threads if > 0) and yielded one by one, in order, each as
        `ds[i]` would give it.
        """
        pending: list[int] = []
        for i in self._order(shuffle, seed, buffer):
            pending.append(i)
            if len(pending) == chunk:
                yield from self._split(self.batch(pending, threads=threads), len(pending))
                pending = []
        if pending:
            yield from self._split(self.batch(pending, threads=threads), len(pending))

    @staticmethod
    def _split(b: dict, n: int) -> Iterator[dict]:
        for j in range(n):
            yield {k: v[j] for k, v in b.items()}

    def _order(self, shuffle: bool, seed: int, buffer: int) -> Iterator[int]:
        if not shuffle:
            yield from range(len(self))
            return
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(self._shards))
        buf: list[int] = []
        by_shard = {k: np.nonzero(self._index[:, 0] == k)[0] for k in order}
        for k in order:
            for i in by_shard[k]:
                buf.append(int(i))
                if len(buf) >= buffer:
                    j = int(rng.integers(len(buf)))
                    buf[j], buf[-1] = buf[-1], buf[j]
                    yield buf.pop()
        rng.shuffle(buf)
        yield from buf

    def depth_views(self, model_id: str, n_views: int) -> np.ndarray:
        """(N, S, S) float32 normalised depth views of a model (see crops/depth_views.py),
        read and decoded once per process, then served from memory (read-only array)."""
        return self.depth_view_table(model_id, n_views)["depth"]

    def depth_view_table(self, model_id: str, n_views: int) -> dict:
        key = (model_id, int(n_views))
        with self._lock:
            hit = self._depth_views.get(key)
        if hit is None:
            hit = self._read_depth_views(model_id, n_views)
            for a in hit.values():
                a.setflags(write=False)
            with self._lock:
                self._depth_views[key] = hit
        return hit

    def _read_depth_views(self, model_id: str, n_views: int) -> dict:
        path = paths.depth_view_path(self.root, model_id)
        if not path.exists():
            raise KeyError(f"{model_id}: no depth views in {path.parent}")
        rows = [r for r in parquet.read(path) if r["n_views"] == n_views]
        rows.sort(key=lambda r: r["view_index"])
        depth = np.stack([decode_unit_depth(r["depth"]) for r in rows])
        return {"depth": depth, "depth_min_m": np.array([r["depth_min_m"] for r in rows]),
                "depth_max_m": np.array([r["depth_max_m"] for r in rows])}


def open(root: str | Path, **kwargs) -> Dataset:  # noqa: A001 - the documented entry point
    return Dataset(root, **kwargs)


_FIXED = {n: int(t[t.rindex("[") + 1:-1]) for n, t, _ in CROP_COLUMNS if t.endswith("]")}
_NAMES = [n for n, _, _ in CROP_COLUMNS]


def _open_shard(path: Path, entry: dict, manifest: dict, catalog: CatalogState,
                models: dict) -> list[str]:
    """A complete shard's model ids, once its footer says it is what the manifest lists:
    the schema's columns, the recorded row count, built with the dataset's config and from
    its catalog (StaleShardError otherwise), and ids the catalog holds."""
    info = parquet.file_info(path)
    meta = info["metadata"]
    version = str(meta.get("schema_version", SCHEMA_VERSION))
    if version == SCHEMA_VERSION and info["columns"] != _NAMES:
        raise DamagedFileError(f"{path}: its columns are not schema {SCHEMA_VERSION}'s (a "
                               f"damaged footer?); re-running the build rebuilds it")
    built_with = {manifest.get("config_hash"), entry.get("file_config_hash")}
    if meta.get("config_hash") not in built_with:
        raise StaleShardError(f"{path}: built with config {meta.get('config_hash')}, the "
                              f"dataset's is {manifest.get('config_hash')}; re-run the build "
                              f"command, which rebuilds it")
    why = catalog.stale_why(meta.get("catalog"))
    if why is not None:
        raise StaleShardError(f"{path}: {why}; re-run the build command, which rebuilds it")
    if "rows" in entry and info["rows"] != entry["rows"]:
        raise DamagedFileError(f"{path}: {info['rows']} rows, the manifest says "
                               f"{entry['rows']}; re-running the build rebuilds it")
    mids = parquet.read_table(path, columns=["model_id"]).column(0).to_pylist()
    unknown = {m for m in mids if m not in models}
    if unknown:
        raise StaleShardError(f"{path}: its rows name {len(unknown)} model(s) the catalog "
                              f"(models.parquet) does not hold ({sorted(unknown)[0]}); re-run "
                              f"the build command, which rebuilds it")
    return mids


def validate_columns(path: Path, cols: dict) -> None:
    """Decoded shard columns against the schema (the column set was checked when the shard
    was opened; older schemas lack some columns): fixed-length lists of their length in
    every row, every image of one column with the same array header (DamagedFileError
    naming the column otherwise)."""
    for name in IMAGE_COLUMNS:
        if name not in cols:
            raise DamagedFileError(f"{path}: column {name} is missing (a damaged footer?); "
                                   f"re-running the build rebuilds it")
    for name, n in _FIXED.items():
        if name not in cols:
            continue
        col = cols[name]
        if not (isinstance(col, np.ndarray) and col.ndim == 2 and col.shape[1] == n):
            raise DamagedFileError(f"{path}: column {name} has rows of other lengths than {n}; "
                                   f"re-running the build rebuilds it")
    for name in IMAGE_COLUMNS:
        col = cols[name]
        if isinstance(col, np.ndarray) and len(col) and is_array(col[0]):
            if not (col[:, :16] == col[0, :16]).all():
                raise DamagedFileError(f"{path}: column {name} holds images of other "
                                       f"headers; re-running the build rebuilds it")


def validate_row(path: Path, row: dict) -> None:
    """One row read on its own (`rows_sampled`) against the schema, as validate_columns."""
    for name in IMAGE_COLUMNS:
        if name not in row:
            raise DamagedFileError(f"{path}: column {name} is missing; re-running the build "
                                   f"rebuilds it")
    for name, n in _FIXED.items():
        if name in row and (row[name] is None or len(row[name]) != n):
            raise DamagedFileError(f"{path}: a row's {name} does not have {n} values; "
                                   f"re-running the build rebuilds it")


def _verify_file(path: Path, want: dict, fix: str = "re-running the build rebuilds it") -> None:
    """Every byte of a crop shard against the manifest's record of it (`fix`: what the
    error says to do)."""
    if want.get("sha256") is None:
        raise DamagedFileError(f"{path}: the manifest records no checksum for it; run "
                               f"`scenegen finalize` on the dataset first")
    problem, _ = file_problem(path, want)
    if problem is not None:
        raise DamagedFileError(f"{path}: {problem}; {fix}")


def _decode_images(row: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (decode_rgb(row["rgb"]), decode_mask(row["mask_visib"]),
            decode_depth(row["depth"], row["depth_scale_mm"]))
