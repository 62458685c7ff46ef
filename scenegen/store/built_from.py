"""What a shard was built from, and whether it still is: its config hash and its catalog stamp.

A shard's scenes draw their models from the catalog's usable models sorted by model_id, by
position (`scene.sample.sample_scene`: `rng.choice(len(pool))`); the draws depend on the
dataset seed, the scene index and the pool's size alone. So a shard's data is unchanged by
a catalog change exactly when the pool has the same size and every position its scenes drew
holds a model with the same fingerprint. The stamp records both:

    {"models": N, "used": {"position": "fingerprint", ...}}

A model's fingerprint (`model_fingerprint`) covers what a shard takes from it: its model_id
(which carries the source file's path and the sha256 of its bytes, so new mesh bytes are a
new id), the sha256 itself, the scale and extents, the symmetry orders, the frame
(source_to_model) and the BOP obj_id. The normalised mesh is a pure function of those
bytes and the [catalog] settings, which the config hash covers. A catalog change that
touches no position a shard drew leaves it complete; any other makes it `stale`.

Light on purpose (json, hashlib): `scenegen status` and the reader use it without the
build extra.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable

FINGERPRINT_FIELDS = ("model_id", "sha256", "scale", "extents", "sym_orders", "source_to_model",
                      "obj_id", "mesh_path")


def _plain(v):
    if hasattr(v, "tolist"):
        v = v.tolist()
    if isinstance(v, float):
        return round(v, 12)  # the same float from JSON and from Parquet
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def model_fingerprint(row: dict) -> str:
    """16 hex digits of what a shard takes from one catalog entry (a models.parquet row or
    a ModelRecord as a dict)."""
    doc = {k: _plain(row.get(k)) for k in FINGERPRINT_FIELDS}
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def stamp(pool: list[str], used_model_ids: Iterable[str], print_of,
          positions: dict[str, int] | None = None) -> dict:
    """The stamp of a shard whose scenes drew `used_model_ids` from `pool` (the usable ids
    sorted); `print_of(model_id)` the fingerprint of each of them."""
    pos = positions if positions is not None else {m: i for i, m in enumerate(pool)}
    used = sorted({pos[m] for m in used_model_ids})
    return {"models": len(pool), "used": {str(p): print_of(pool[p]) for p in used}}


class CatalogState:
    """The catalog as a shard sees it: the usable models sorted by model_id (the sampler's
    pool) and each one's fingerprint."""

    def __init__(self, rows: Iterable[dict]):
        ok = sorted((r for r in rows if r.get("status") == "ok"), key=lambda r: r["model_id"])
        self.pool = [r["model_id"] for r in ok]
        self.prints = [model_fingerprint(r) for r in ok]
        self.source = {r["model_id"]: r.get("source_path", r["model_id"]) for r in ok}
        self._pos = {m: i for i, m in enumerate(self.pool)}

    def stamp(self, used_model_ids: Iterable[str]) -> dict:
        """The stamp of a shard whose scenes drew `used_model_ids`."""
        return stamp(self.pool, used_model_ids, lambda m: self.prints[self._pos[m]], self._pos)

    def stale_why(self, stamp: dict | None) -> str | None:
        """None when a shard stamped `stamp` is what this catalog makes, else why not (one
        line naming the models that changed). A shard written before stamps existed
        (`stamp` None) is taken as it is (`plan` stamps such shards from the catalog they
        were built with before it ingests again)."""
        if stamp is None:
            return None
        if not isinstance(stamp, dict) or not isinstance(stamp.get("used"), dict):
            return "its catalog stamp is damaged"
        if stamp.get("models") != len(self.pool):
            return (f"built from a catalog of {stamp.get('models')} usable models, the catalog "
                    f"now has {len(self.pool)} (every scene draws other models)")
        changed = []
        for pos, fp in stamp["used"].items():
            try:
                p = int(pos)
                if self.prints[p] != fp:
                    changed.append(p)
            except (ValueError, IndexError):
                return "its catalog stamp is damaged"
        if not changed:
            return None
        names = ", ".join(self.source[self.pool[p]] for p in changed[:3])
        more = f" and {len(changed) - 3} more" if len(changed) > 3 else ""
        return (f"built from another catalog: {len(changed)} of the {len(stamp['used'])} "
                f"models its scenes use changed ({names}{more})")


def stale_why(rec: dict, config_hash: str, catalog: CatalogState | None,
              also_hashes: Iterable[str | None] = ()) -> str | None:
    """Why a complete shard is not what the plan makes now, or None: another config hash,
    or a catalog entry its scenes use that changed. `rec`: what the shard says it was built
    from (its status record, or its file's footer: both hold "config_hash" and "catalog");
    `also_hashes`: other hashes of the same config (a migrated record's file_config_hash).

    The one rule, with `manifest.file_problem` for the bytes: the status records
    (store/complete.py `judge`: status, finalize, qa, export, resume, --retry-failed)
    and the reader's footers (dataset/opening.py) are both judged by it."""
    if rec.get("config_hash") not in {config_hash, *also_hashes} - {None}:
        return (f"built with config {rec.get('config_hash')}, the plan's is {config_hash} "
                f"(the folder was re-planned with --force)")
    if catalog is None:
        return None
    return catalog.stale_why(rec.get("catalog"))
