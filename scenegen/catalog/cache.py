"""The ingest cache (CATALOG/cache/): one JSON record per (ingest parameters, file path,
file bytes, hand label), so a second ingest of an unchanged folder only hashes files; a dry
run reads another catalog's cache and links its meshes in."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from pathlib import Path

from ..config import CatalogConfig
from .records import ModelRecord

CATALOG_VERSION = "2"  # bump when normalisation changes, to invalidate caches


def from_cache(cache_file: Path, out: Path) -> ModelRecord | None:
    """The cached record, or None when absent, unreadable, or its mesh files are gone."""
    if not cache_file.exists():
        return None
    try:
        rec = ModelRecord(**json.loads(cache_file.read_text()))
    except (ValueError, TypeError):
        return None
    if rec.status == "ok" and not ((out / rec.mesh_path).exists()
                                   and (out / rec.collision_path).exists()):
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
