"""Opening a dataset's shards: which complete shards of the manifest are served, each once
its footer says it is what the manifest lists, and every byte checked against its digest
before a row of it is served (once per process).

A shard's footer is read once per process (`_FOOTERS`): what it said is kept under the
shard's name, the manifest's digest and the digest the manifest records for the file, so a
second open of the same dataset (a validation split, a worker, a re-open) reads no footer
(only that the file is still there), and a file or manifest that changed is read again (its
bytes are still checked before a row of it is served)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import DamagedFileError, StaleShardError
from ..store import paths, schema
from ..store.built_from import CatalogState, stale_why
from ..store.images import is_array
from ..store.manifest import file_problem
from ..store.schema import ABSENT, CROP_COLUMNS, IMAGE_COLUMNS, SCHEMA_VERSION


@dataclass
class OpenedShards:
    """The crop shards a dataset serves, in index order, with the digest each was opened
    with and its rows' model ids; the ones left out, stale or unreadable (on_error="skip")."""

    paths: list[Path] = field(default_factory=list)
    rels: list[str] = field(default_factory=list)  # each one relative to the dataset
    digests: list[dict] = field(default_factory=list)  # {"bytes", "sha256"} per shard
    model_ids: list[list[str]] = field(default_factory=list)
    unreadable: list[Path] = field(default_factory=list)
    stale: list[Path] = field(default_factory=list)


def open_shards(files, manifest: dict, models: dict, on_error: str = "raise",
                verify: bool = False) -> OpenedShards:
    """Every complete shard of the manifest that `_open_shard` accepts (`verify`: and whose
    bytes hash to the manifest's sha256 now). `files`: where the dataset's files are
    (sources.py: a folder, or a URL read through a mirror; a footer is read in place)."""
    catalog = CatalogState(models.values())
    digest = hashlib.sha256(json.dumps(manifest, sort_keys=True, default=str).encode()).hexdigest()
    out = OpenedShards()
    for e in sorted(manifest["shards"], key=lambda e: e["index"]):
        rel = f"{paths.CROPS}/{paths.shard_name(e['index'])}"
        path = files.path(rel)
        if e.get("status") in ("stale", "corrupt"):  # judged so when the manifest was written
            if on_error != "skip":
                raise _judged_error(files, rel, e)
            (out.stale if e["status"] == "stale" else out.unreadable).append(path)
            continue
        if e.get("status") != "complete":
            continue
        want = e.get("files", {}).get(paths.CROPS, {})
        if verify:
            files.checked(rel, want)
        # cached only where the manifest holds the catalog's digests (its checks read it)
        key = (files.name(rel), digest, want.get("sha256")) if manifest.get("assets") else None
        try:
            mids = _footer(files, rel, e, manifest, catalog, models, key)
        except StaleShardError:
            if on_error != "skip":
                raise
            out.stale.append(path)
            continue
        except Exception:
            if on_error != "skip":
                raise
            out.unreadable.append(path)
            continue
        out.paths.append(path)
        out.rels.append(rel)
        out.digests.append(want)
        out.model_ids.append(mids)
    return out


def _judged_error(files, rel: str, e: dict) -> Exception:
    """The error of a shard the manifest calls stale or corrupt."""
    return (StaleShardError if e["status"] == "stale" else DamagedFileError)(
        f"{files.name(rel)}: {e['status']}: {e.get('reason', '')}; re-run the build "
        f"command, which rebuilds it")


def _footer(files, rel: str, e: dict, manifest: dict, catalog, models: dict, key) -> list:
    """A shard's rows' model ids: from this process's footer cache under `key` (None: not
    cached) while the shard is still there, else read by _open_shard and cached."""
    known = _FOOTERS.get(key) if key is not None else None
    if known is not None and files.exists(rel):  # gone since: said at open
        return known
    mids = _open_shard(files, rel, e, manifest, catalog, models)
    if key is not None:
        if len(_FOOTERS) >= FOOTERS_KEPT:
            _FOOTERS.clear()
        _FOOTERS[key] = mids
    return mids


_FIXED = {n: int(t[t.rindex("[") + 1:-1]) for n, t, _ in CROP_COLUMNS if t.endswith("]")}
# (shard name, manifest digest, the shard's recorded sha256) -> its rows' model ids, as its
# footer and checks gave them in this process (module docstring)
_FOOTERS: dict[tuple[str, str, str | None], list[str]] = {}
FOOTERS_KEPT = 100_000


def _open_shard(files, rel: str, entry: dict, manifest: dict, catalog: CatalogState,
                models: dict) -> list[str]:
    """A complete shard's model ids, once its footer says it is what the manifest lists:
    the schema's columns, the recorded row count, built with the dataset's config and from
    its catalog (StaleShardError otherwise), and ids the catalog holds."""
    path = files.name(rel)
    info = files.footer(rel)
    meta = info["metadata"]
    version = str(meta.get("schema_version", SCHEMA_VERSION))
    _, coords = schema.layout_of(manifest.get("config", {}))
    if version == SCHEMA_VERSION and info["columns"] != schema.shard_column_names(paths.CROPS,
                                                                                  coords):
        raise DamagedFileError(f"{path}: its columns are not schema {SCHEMA_VERSION}'s (a "
                               f"damaged footer?); re-running the build rebuilds it")
    why = stale_why(meta, manifest.get("config_hash"), catalog,
                    also_hashes=[entry.get("file_config_hash")])
    if why is not None:
        raise StaleShardError(f"{path}: {why}; re-run the build command, which rebuilds it")
    if "rows" in entry and info["rows"] != entry["rows"]:
        raise DamagedFileError(f"{path}: {info['rows']} rows, the manifest says "
                               f"{entry['rows']}; re-running the build rebuilds it")
    mids = files.model_ids(rel)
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


def fill_absent(cols: dict, n: int) -> dict:
    """An older schema's shard columns with every column it lacks at its documented value
    (schema.ABSENT), so that `batch()` and `ds[i]` give every label field on any schema."""
    for name, (_, value) in ABSENT.items():
        if name not in cols:
            cols[name] = (np.tile(np.asarray(value), (n, 1)) if isinstance(value, list)
                          else np.full(n, value))
    return cols


def fill_absent_row(row: dict) -> dict:
    for name, (_, value) in ABSENT.items():
        row.setdefault(name, list(value) if isinstance(value, list) else value)
    return row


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


def verify_file(path: Path, want: dict, fix: str = "re-running the build rebuilds it") -> None:
    """Every byte of a crop shard against the manifest's record of it (`fix`: what the
    error says to do)."""
    if want.get("sha256") is None:
        raise DamagedFileError(f"{path}: the manifest records no checksum for it; run "
                               f"`scenegen finalize` on the dataset first")
    problem, _ = file_problem(path, want)
    if problem is not None:
        raise DamagedFileError(f"{path}: {problem}; {fix}")


