"""The obj_id registry (CATALOG/obj_ids.json): BOP object ids given once per model and
never reused, so datasets and BOP exports made before stay valid."""

from __future__ import annotations

import json
from pathlib import Path

from ..errors import ModelLoadError
from ..store.manifest import atomic_write_text
from .records import ModelRecord

OBJ_IDS = "obj_ids.json"  # in the catalog folder: {"ids": {model_id: obj_id}}


def assign_obj_ids(out: Path, records: list[ModelRecord], wanted: dict[str, int]) -> list[ModelRecord]:
    """Give every usable model its obj_id: the one it got at its first ingest into this
    catalog (OUT/obj_ids.json), else the next unused one (in model_id order), else the id its
    BOP file name carries (`wanted`, by source path) when no other model holds it. An id,
    once given, is never given to another model, even after its model is removed."""
    reg_path = out / OBJ_IDS
    ids = read_obj_ids(reg_path)
    taken = set(ids.values())  # every id ever given: the registry never forgets a model
    nxt = max(taken, default=0) + 1  # new ids count on from the highest ever given
    for r in sorted((r for r in records if r.status == "ok"), key=lambda r: r.model_id):
        if r.model_id not in ids:
            want = wanted.get(r.source_path)
            if want is not None and want not in taken:
                ids[r.model_id] = want
            else:
                while nxt in taken:
                    nxt += 1
                ids[r.model_id] = nxt
            taken.add(ids[r.model_id])
        r.obj_id = ids[r.model_id]
    atomic_write_text(reg_path, json.dumps({"ids": ids}, indent=1, sort_keys=True) + "\n")
    return records


def read_obj_ids(reg_path: Path) -> dict[str, int]:
    """The obj_id registry ({} before the first ingest), checked: an object {"ids": {model_id:
    id}} of unique positive integers; ModelLoadError naming the file and the entry else."""
    if not reg_path.exists():
        return {}
    fix = ("restore it from a backup or fix the entry; deleting it gives every model a new id, "
           "so datasets and BOP exports made before no longer match")
    try:
        doc = json.loads(reg_path.read_text())
    except (UnicodeDecodeError, ValueError) as exc:
        raise ModelLoadError(reg_path, f"not valid JSON ({str(exc)[:60]}); {fix}") from None
    ids = doc.get("ids") if isinstance(doc, dict) else None
    if not isinstance(ids, dict):
        raise ModelLoadError(reg_path, f'not an obj_id registry ({{"ids": {{model_id: obj_id}}}}); '
                                       f"{fix}")
    seen: dict[int, str] = {}
    for mid, v in ids.items():
        if not (isinstance(v, int) and not isinstance(v, bool) and v > 0):
            raise ModelLoadError(reg_path, f"obj_id of {mid!r} is {v!r}, not a positive "
                                           f"integer; {fix}")
        if v in seen:
            raise ModelLoadError(reg_path, f"obj_id {v} is given to both {seen[v]!r} and "
                                           f"{mid!r} (ids are unique); {fix}")
        seen[v] = mid
    return ids
