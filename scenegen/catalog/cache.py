"""The ingest cache (CATALOG/cache/): one JSON record per (ingest parameters, file path,
file bytes, hand label), so a second ingest of an unchanged folder only hashes files; a dry
run reads another catalog's cache and links its meshes in."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
from pathlib import Path

from ..config import CatalogConfig
from ..store.manifest import atomic_write_text
from .records import ModelRecord

log = logging.getLogger(__name__)

CATALOG_VERSION = "2"  # bump when normalisation changes, to invalidate caches


def from_cache(cache_file: Path, out: Path, stat_cache=None,
               write_back: bool = True) -> ModelRecord | None:
    """The cached record, or None when absent, unreadable, or its mesh files are gone or are
    not the bytes the ingest wrote (then the file is ingested again and writes them anew).
    A record of an older scenegen, which holds no digests, is given those of the files
    there, and written back (`write_back`: not into a catalog that is only read), so that
    is the only time a file is taken as it is. `stat_cache`: a store.assets.StatCache of
    `out` the caller saves (one per ingest, not one per file)."""
    from ..store import assets

    if not cache_file.exists():
        return None
    try:
        rec = ModelRecord(**json.loads(cache_file.read_text()))
    except (ValueError, TypeError):
        return None
    if rec.status != "ok":
        return rec
    if not ((out / rec.mesh_path).is_file() and (out / rec.collision_path).is_file()):
        return None
    if not (rec.mesh_sha256 and rec.collision_sha256):  # written back: taken as it is once
        mesh, coll = assets.mesh_digests(out, rec.mesh_path, rec.collision_path)
        rec = dataclasses.replace(rec, mesh_sha256=mesh, collision_sha256=coll)
        if write_back:
            try:
                atomic_write_text(cache_file, json.dumps(dataclasses.asdict(rec)))
            except OSError:  # a read-only cache: taken as it is again next time
                pass
        return rec
    for rel, sha in ((rec.mesh_path, rec.mesh_sha256), (rec.collision_path, rec.collision_sha256)):
        if not assets.matches(out, rel, sha, stat_cache):
            log.warning("%s: its bytes are not those the ingest wrote (changed after it was "
                        "written): %s is ingested again", out / rel, rec.source_path)
            return None
    return rec


def link_or_copy(src: Path, dst: Path) -> None:
    import shutil

    dst.unlink(missing_ok=True)
    try:
        os.link(src, dst)
    except OSError:  # another file system
        shutil.copyfile(src, dst)


def params(cfg: CatalogConfig) -> str:
    """The ingest parameters as the cache keys and models.parquet's metadata hold them."""
    return json.dumps({"v": CATALOG_VERSION, **dataclasses.asdict(cfg)}, sort_keys=True)


def key(params_json: str, rel: str, digest: str, label: dict | None) -> str:
    """The cache key of one file: its parameters, path, bytes and hand label."""
    return hashlib.sha256(f"{params_json}\0{rel}\0{digest}\0{json.dumps(label)}".encode()).hexdigest()
