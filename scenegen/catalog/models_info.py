"""Writing BOP's models_info.json for a catalog (sizes in mm, symmetries about the model
frame, keyed by the stable obj_id)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..posemath import symmetry
from ..store.manifest import atomic_write_text
from .records import ModelRecord


def write_models_info(out: Path, records: list[ModelRecord]) -> Path:
    """BOP models_info.json for the usable models, keyed by their stable obj_id, sizes in mm,
    symmetries about the model frame (docs/SCHEMA.md, "The model frame")."""
    info = {}
    ok = sorted((r for r in records if r.status == "ok"), key=lambda r: r.obj_id)
    for r in ok:
        e = np.asarray(r.extents) * 1000.0
        entry = symmetry.to_bop(r.sym_orders, r.diameter)
        lo = _model_min_mm(out, r)
        entry.update({"min_x": lo[0], "min_y": lo[1], "min_z": lo[2],
                      "size_x": float(e[0]), "size_y": float(e[1]), "size_z": float(e[2]),
                      "scenegen_model_id": r.model_id, "sym_source": r.sym_source})
        info[str(r.obj_id)] = entry
    path = out / "models_info.json"
    atomic_write_text(path, json.dumps(info, indent=1, sort_keys=True) + "\n")
    return path


def _model_min_mm(out: Path, rec: ModelRecord) -> list[float]:
    import trimesh

    m = trimesh.load(out / rec.mesh_path, process=False)
    return [float(v) * 1000.0 for v in m.bounds[0]]
