"""The trainer's reader: a built dataset as indexable samples (no torch dependency).

Four steps, one module each: opening.py (which shards are served, each checked), indexing.py
(splits and the (shard, row) index), decoding.py (encoded columns to arrays), and this
module's `Dataset`, which caches decoded shards and batches rows across them.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from ..store import parquet, paths
from ..store.images import decode_unit_depth, is_array, row_shape
from ..store.schema import IMAGE_COLUMNS, LABEL_FIELDS
from . import decoding, indexing, sources
from .opening import fill_absent, fill_absent_row, open_shards, validate_columns, validate_row

# the columns of the shared files the reader uses: a file without one of them is damaged
MODEL_COLUMNS = ("model_id", "source_path", "status", "sym_orders", "sym_source", "obj_id",
                 "mesh_path", "scale", "extents", "diameter", "n_hulls", "sym_note",
                 "source_to_model", "sha256")
VIEW_COLUMNS = ("n_views", "view_index", "quat_m2c", "direction")
DEPTH_VIEW_NEEDS = ("n_views", "view_index", "depth", "depth_min_m", "depth_max_m")


def read_checked(files, rel: str, manifest: dict, needs: tuple[str, ...]) -> list[dict]:
    """The rows of a file the shards share (models.parquet, views.parquet, a model's depth
    views), once its bytes are those the manifest records and it has the columns `needs`:
    DamagedFileError naming it otherwise, never a KeyError or a column silently gone.
    `files`: where the dataset's files are (sources.py: a folder, or a URL's mirror)."""
    from ..errors import DamagedFileError
    from ..store.assets import verify

    want = (manifest.get("assets") or {}).get(rel)
    if isinstance(files, sources.Folder) or want is None:
        path = files.path(rel) if isinstance(files, sources.Folder) else \
            files.remote.fetch(rel, None)  # (a manifest of an older scenegen records none)
        verify(files.root, rel, manifest.get("assets"))
    else:
        path = files.checked(rel, want)
    try:
        table = parquet.read_table(path)
    except FileNotFoundError:
        raise DamagedFileError(f"{path}: missing; re-run the build command, which writes it "
                               f"again") from None
    except (DamagedFileError, OSError) as exc:  # a damaged footer or page (parquet's verified reads)
        raise DamagedFileError(f"{path}: unreadable ({type(exc).__name__}: {str(exc)[:80]}); "
                               f"re-run the build command, which writes it again") from None
    lost = [c for c in needs if c not in table.column_names]
    if lost:
        raise DamagedFileError(f"{path}: has no column {', '.join(lost)} (a damaged footer?); "
                               f"re-run the build command, which writes it again")
    return table.to_pylist()


class Dataset:
    def __init__(self, root: str | Path, split: str | None = None,
                 split_file: str | Path | None = None, split_seed: int = 0,
                 cache_shards: int = 4, on_error: str = "raise", verify: bool = False,
                 cache: str | Path | None = None):
        """`on_error="skip"` leaves out shard files that cannot be read (listed in
        `unreadable`) or were built from another config or catalog (`stale`) instead of
        raising: what the QA report uses on a damaged dataset. `verify`: hash every crop
        shard and compare it with the sha256 the manifest records (DamagedFileError on a
        mismatch); without it, every page read is still checked against its own CRC, and
        each shard's whole file against its digest before its first row is served.

        `root` may be a URL (s3://, gs://, any pyarrow or fsspec filesystem's): its files are
        read through a local mirror, `cache` (a folder kept between runs and safe to share
        between processes; default a temporary one), each checked against the manifest's
        digest before it is used (store/remote.py)."""
        self._files = sources.source(root, cache)
        self.root = self._files.root
        self.url = str(root) if isinstance(self._files, sources.Mirrored) else None
        self._refuse_if_converting()
        manifest = self._files.manifest()
        if manifest is None:
            raise FileNotFoundError(f"{root}: no manifest.json; is this a scenegen build "
                                    f"output? (scenegen build --out {root})")
        self.manifest = manifest
        self.models = {r["model_id"]: r for r in read_checked(
            self._files, paths.MODELS, manifest, MODEL_COLUMNS)}
        self.split_of = indexing.read_splits(split_file, self.models, split_seed)
        opened = open_shards(self._files, manifest, self.models, on_error, verify)
        self._shards, self._digests, self._rels = opened.paths, opened.digests, opened.rels
        self.unreadable, self.stale = opened.unreadable, opened.stale
        self._index = indexing.build_index(opened.model_ids, self.split_of, split)
        self._model_ids = opened.model_ids
        self._cache_size = cache_shards
        self._fresh_caches()

    def _refuse_if_converting(self) -> None:
        from ..store import complete

        if isinstance(self._files, sources.Folder):
            complete.refuse_if_converting(self.root, "reading")
        elif self._files.exists(f"{paths.STATUS}/{paths.CONVERT_JOURNAL}"):
            from ..errors import BuildError

            raise BuildError(f"{self.url}: reading refused: it was uploaded mid-conversion "
                             f"(status/convert.json); finish `scenegen convert` where it was "
                             f"built, then upload it again")

    def model_ids(self) -> list[str]:
        """The model id of every sample, in order (read when the dataset was opened: no
        image is decoded)."""
        return [self._model_ids[k][r] for k, r in self._index]

    @property
    def shard_paths(self) -> list[Path]:
        """The crop shard files this dataset serves, in index order (QA reads their label
        columns)."""
        return list(self._shards)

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
        self._files.checked(self._rels[k], self._digests[k],
                            fix="or it was replaced since this dataset was opened: nothing of "
                                "it is served (open the dataset again; re-running the build "
                                "rebuilds a damaged shard)")
        self._checked.add(k)

    def _read(self, k: int, read, *args):
        """read(shard k's file, *args); a page that fails its checksum is named as its
        source names it (a mirror's copy is removed from the mirror, to be fetched again)."""
        from ..errors import DamagedFileError

        try:
            return read(self._shards[k], *args)
        except DamagedFileError as exc:
            raise self._files.damaged(self._rels[k], exc) from None

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._fresh_caches()

    def __len__(self) -> int:
        return len(self._index)

    def _shard(self, k: int) -> dict:
        with self._lock:
            if k in self._cache:
                self._cache.move_to_end(k)
                return self._cache[k]
            self._check_once(k)
            cols = self._read(k, parquet.columns)
            validate_columns(self._shards[k], cols)
            fill_absent(cols, len(cols["sample_id"]))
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

    decode = staticmethod(decoding.decode)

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
            rows = self._read(k, parquet.read_rows, [r for _, r in items])
            for row in rows:
                validate_row(self._shards[k], row)
                fill_absent_row(row)
            for (pos, _), row in zip(items, rows):
                out[pos] = row
        return out

    def batch(self, indices, threads: int = 0, raw_depth: bool = False,
              empty=None) -> dict[str, np.ndarray]:
        """Samples `indices` stacked: rgb (B, S, S, 3) uint8, mask (B, S, S) bool, depth
        (B, S, S) float32 metres, and every label column as an array (B, ...) or a list of
        strings. Columns are taken from each shard's cache in one pass per shard: schema-2
        images decode as whole arrays (one vectorised filter per column); schema-1 PNGs
        decode per row, on `threads` threads if > 0 (PNG decoding releases the GIL).
        `raw_depth`: depth stays uint16 (mm = value * depth_scale_mm, the label column), half
        the bytes of float32, for a trainer that converts on the GPU. `empty(shape, dtype)`:
        where the images are decoded (a DataLoader worker's shared memory: loader.py), in
        place of np.empty."""
        idx = np.asarray(indices, dtype=np.int64).ravel()
        if len(idx) and (idx.min() < -len(self) or idx.max() >= len(self)):
            raise IndexError(f"batch index out of range for {len(self)} samples")
        idx = np.where(idx < 0, idx + len(self), idx)
        if not len(idx):
            return {"rgb": np.zeros((0,), np.uint8), "mask": np.zeros((0,), bool),
                    "depth": np.zeros((0,), np.float32), **{k: [] for k in LABEL_FIELDS}}
        loc = self._index[idx]
        shards = np.unique(loc[:, 0])
        if len(shards) == 1 and empty is None:  # no reordering needed
            return decoding.decode_columns(self._shard(int(shards[0])), loc[:, 1], threads,
                                            raw_depth)
        out = self._images_out(len(idx), loc, raw_depth, empty or np.empty)
        for k in shards:
            sel = np.nonzero(loc[:, 0] == k)[0]
            # a shard's run of positions (as an epoch's order gives): decoded in place
            into = ({n: out[n][sel[0]:sel[-1] + 1] for n in ("rgb", "mask", "depth")}
                    if out and sel[-1] - sel[0] + 1 == len(sel) else None)
            part = decoding.decode_columns(self._shard(int(k)), loc[sel, 1], threads, raw_depth,
                                           into=into)
            _scatter(out, part, sel, len(idx), into)
        return out

    def _images_out(self, n: int, loc: np.ndarray, raw_depth: bool, empty=np.empty) -> dict:
        """Empty rgb, mask and depth arrays (`empty`'s) for a batch of `n` from schema-2
        shards of one image size (from the first row's headers), or {} (the images are then
        stacked)."""
        shapes = set()
        for k in np.unique(loc[:, 0]):
            cols = self._shard(int(k))
            if not all(isinstance(cols[c], np.ndarray) and len(cols[c]) and is_array(cols[c][0])
                       for c in IMAGE_COLUMNS):  # PNG cells (schema 1, output.images = png)
                return {}
            shapes.add(tuple(row_shape(cols[c][0]) for c in ("rgb", "mask_visib", "depth")))
        if len(shapes) != 1:
            return {}
        (rgb, rdt), (mask, mdt), (depth, ddt) = shapes.pop()
        return {"rgb": empty((n, *rgb), rdt), "mask": empty((n, *mask), mdt),
                "depth": empty((n, *depth), ddt if raw_depth else np.float32)}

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
        for i in indexing.order(self._index, len(self._shards), shuffle, seed,
                                 buffer):
            pending.append(i)
            if len(pending) == chunk:
                yield from self._split(self.batch(pending, threads=threads), len(pending))
                pending = []
        if pending:
            yield from self._split(self.batch(pending, threads=threads), len(pending))

    def epoch(self, seed: int = 0, epoch: int = 0, rank: int = 0, world: int = 1,
              worker: int = 0, workers: int = 1, shuffle: bool = True, balance: str = "pad",
              history: list | None = None) -> np.ndarray:
        """The sample indices that task (rank, worker) of a distributed run reads in epoch
        `epoch`, in order (indexing.partition): every rank as many as every other
        (`balance` "pad": the epoch's first samples repeated to fill, as torch's
        DistributedSampler pads; "drop": the remainder left out; "shards": whole shards,
        uneven), each rank a contiguous run of the one epoch order, which depends on
        (seed, epoch) alone; `history`: what a resumed epoch has read (`Batches`). README
        "On many GPUs"."""
        return indexing.partition(self._index, len(self._shards), seed, epoch, rank, world,
                                  worker, workers, shuffle, balance, history)

    def batches(self, batch_size: int, seed: int = 0, rank: int = 0, world: int = 1,
                shuffle: bool = True, balance: str = "pad", epoch: int = 0):
        """A resumable stream of one rank's batches, epoch after epoch (`Batches`: its
        state_dict() and load_state_dict() resume an epoch at the next unread sample, under
        any world size)."""
        from .epochs import Batches

        return Batches(self, batch_size, seed=seed, rank=rank, world=world, shuffle=shuffle,
                       balance=balance, epoch=epoch)

    def iter_epoch(self, seed: int = 0, epoch: int = 0, rank: int = 0, world: int = 1,
                   worker: int = 0, workers: int = 1, shuffle: bool = True,
                   chunk: int = 64, balance: str = "pad") -> Iterator[dict]:
        """The samples of `epoch(...)`, decoded `chunk` at a time, as `ds[i]` gives them."""
        order = self.epoch(seed, epoch, rank, world, worker, workers, shuffle, balance)
        for a in range(0, len(order), chunk):
            part = order[a:a + chunk]
            yield from self._split(self.batch(part), len(part))

    @staticmethod
    def _split(b: dict, n: int) -> Iterator[dict]:
        for j in range(n):
            yield {k: v[j] for k, v in b.items()}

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

    def views(self, n_views: int) -> dict:
        """The view sphere of `n_views` (80 or 168) as views.parquet holds it, checked
        against the manifest's digest: {"quat_m2c": (N, 4) (w, x, y, z), "direction": (N, 3)}
        in view_index order."""
        rows = [r for r in read_checked(self._files, paths.VIEWS, self.manifest, VIEW_COLUMNS)
                if r["n_views"] == n_views]
        if not rows:
            raise KeyError(f"{self.root / paths.VIEWS}: no sphere of {n_views} views (80 or 168)")
        rows.sort(key=lambda r: r["view_index"])
        return {"quat_m2c": np.array([r["quat_m2c"] for r in rows]),
                "direction": np.array([r["direction"] for r in rows])}

    def _read_depth_views(self, model_id: str, n_views: int) -> dict:
        path = paths.depth_view_path(self.root, model_id)
        rel = f"{paths.DEPTH_VIEWS}/{path.name}"
        if rel not in (self.manifest.get("assets") or {}) and not self._files.exists(rel):
            raise KeyError(f"{model_id}: no depth views in {self._files.name(paths.DEPTH_VIEWS)}")
        from ..crops.depth_views import expand_rolls, roll_image

        rows = [r for r in read_checked(self._files, rel, self.manifest, DEPTH_VIEW_NEEDS)
                if r["n_views"] == n_views]
        views = sorted(expand_rolls(rows, n_views), key=lambda v: v[0])
        decoded = {id(r): decode_unit_depth(r["depth"]) for r in rows}
        depth = np.stack([roll_image(decoded[id(r)], k) for _, r, k in views])
        return {"depth": np.ascontiguousarray(depth),
                "depth_min_m": np.array([r["depth_min_m"] for _, r, _ in views]),
                "depth_max_m": np.array([r["depth_max_m"] for _, r, _ in views])}


def open(root: str | Path, **kwargs) -> Dataset:  # noqa: A001 - the documented entry point
    return Dataset(root, **kwargs)


def _scatter(out: dict, part: dict, sel: np.ndarray, n: int, into: dict | None) -> None:
    """One shard's decoded columns `part` put at the batch positions `sel` of `out` (n
    samples; a column is made on first sight); those decoded in place (`into`) are there."""
    for key, v in part.items():
        if into is not None and v is into.get(key):  # decoded in place
            continue
        if key not in out:
            out[key] = ([None] * n if isinstance(v, list)
                        else np.empty((n,) + v.shape[1:], v.dtype))
        if isinstance(v, list):
            for j, x in zip(sel, v):
                out[key][j] = x
        else:
            out[key][sel] = v
