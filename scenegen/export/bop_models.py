"""models/ and models_eval/ of a BOP export (export/bop.py): the catalog's meshes in
millimetres, and the same surfaces with vertices about every 1/60 of the diameter."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..store.manifest import atomic_write_bytes
from .bop_scenes import write_json


def export_models(dataset: Path, dest: Path, done: dict) -> dict:
    """models/obj_OOOOOO.ply in mm and models_info.json; returns the usable catalog records
    by model_id (obj_id, mesh_path). A model whose catalog entry changed since `done` (the
    export record's fingerprints by obj_id) is written again, and meshes of obj ids the
    catalog no longer holds are removed."""
    import dataclasses

    import trimesh

    from ..catalog import read_catalog
    from ..store.built_from import model_fingerprint

    (dest / "models").mkdir(parents=True, exist_ok=True)
    (dest / "models_eval").mkdir(parents=True, exist_ok=True)
    records = {r.model_id: r for r in read_catalog(dataset) if r.status == "ok"}
    info = json.loads((dataset / "models_info.json").read_text())
    prints = {}
    for r in records.values():
        fp = model_fingerprint(dataclasses.asdict(r))
        prints[str(r.obj_id)] = fp
        target = dest / "models" / f"obj_{r.obj_id:06d}.ply"
        if not target.exists() or done.get(str(r.obj_id)) != fp:
            mesh = trimesh.load(dataset / r.mesh_path, process=False)
            mesh.apply_scale(1000.0)  # metres -> millimetres
            atomic_write_bytes(target, mesh.export(file_type="ply"))
        evaluated = dest / "models_eval" / target.name
        if not evaluated.exists() or done.get(str(r.obj_id)) != fp:
            _write_eval_model(target, evaluated, info[str(r.obj_id)]["diameter"])
    for sub in ("models", "models_eval"):
        for old in (dest / sub).glob("obj_*.ply"):
            if old.stem.removeprefix("obj_").lstrip("0") not in prints:
                old.unlink()
    write_json(dest / "models" / "models_info.json", info)
    write_json(dest / "models_eval" / "models_info.json", info)
    done.clear()
    done.update(prints)
    return records


def _write_eval_model(model: Path, target: Path, diameter_mm: float, edges: int = 60) -> None:
    """models_eval/: the model with its triangles split until no edge is longer than
    1/`edges` of its diameter, so that its vertices sample the surface about evenly (the
    errors MSSD, MSPD and ADD take their maxima and means over the vertices; a CAD mesh has
    them only at its corners). The surface is the same, to the bit."""
    import trimesh

    mesh = trimesh.load(model, process=False)
    v, f = trimesh.remesh.subdivide_to_size(np.asarray(mesh.vertices), np.asarray(mesh.faces),
                                            max_edge=diameter_mm / edges, max_iter=12)
    atomic_write_bytes(target, trimesh.Trimesh(v, f, process=False).export(file_type="ply"))
