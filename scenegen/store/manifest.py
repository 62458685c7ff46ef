"""OUT/manifest.json: the build record. Read, written atomically, and shard completeness.

A shard is complete when its manifest entry says so, covers the planned scene range, and both
of its files exist with the recorded sizes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from . import paths


def read_manifest(out: str | Path) -> dict | None:
    p = Path(out) / paths.MANIFEST
    return json.loads(p.read_text()) if p.exists() else None


def write_manifest(out: str | Path, manifest: dict) -> None:
    atomic_write_text(Path(out) / paths.MANIFEST, json.dumps(manifest, indent=1, sort_keys=True))


def atomic_write_text(path: Path, text: str) -> None:
    """Write to a temporary name beside `path`, then rename it into place."""
    tmp = paths.temp_beside(path, os.getpid())
    tmp.write_text(text)
    os.replace(tmp, path)


def shard_is_complete(out: str | Path, entry: dict, scene_range: tuple[int, int]) -> bool:
    if entry.get("status") != "complete" or list(entry.get("scenes", [])) != list(scene_range):
        return False
    for kind in paths.SHARD_KINDS:
        f = paths.shard_path(out, kind, entry["index"])
        if not f.exists() or f.stat().st_size != entry.get("files", {}).get(kind, {}).get("bytes"):
            return False
    return True
