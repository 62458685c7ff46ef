"""Importing a BOP model folder (`models_info.json` beside `obj_NNNNNN.ply`): its obj ids
and its symmetries as hand labels."""

from __future__ import annotations

import json
import logging
import re
from pathlib import Path

from ..errors import ModelLoadError
from ..posemath import symmetry

log = logging.getLogger(__name__)


def bop_folder(root: Path) -> dict | None:
    """A BOP model folder (`models_info.json` beside `obj_NNNNNN.ply`): obj ids by file name,
    and the symmetries of models_info.json as hand labels about the file's own axes (BOP
    models are expressed in their symmetry frame); None for any other folder."""
    info_path = root / "models_info.json"
    plys = sorted(root.glob("obj_*.ply"))
    if not info_path.exists() or not plys:
        return None
    try:
        info = json.loads(info_path.read_text())
    except ValueError as exc:
        raise ModelLoadError(info_path, f"not valid JSON ({exc}); a BOP models_info.json is "
                                        f"{{obj_id: {{diameter, symmetries_*...}}}}") from None
    out = {"obj_ids": {}, "labels": {}}
    for p in plys:
        m = re.fullmatch(r"obj_(\d+)\.ply", p.name)
        if not m:
            continue
        obj_id = int(m.group(1))
        out["obj_ids"][p.name] = obj_id
        entry = info.get(str(obj_id))
        if entry is None:
            continue
        try:
            orders = symmetry.orders_to_ints(symmetry.from_bop(entry))
        except ValueError as exc:  # a symmetry about an axis that is not a model axis
            log.warning("%s: its BOP symmetries are not used (%s); estimated instead", p, exc)
            continue
        out["labels"][p.name] = {"sym_orders": orders, "source": "BOP models_info.json"}
    return out
