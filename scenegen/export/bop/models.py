"""models/ and models_eval/ of a BOP export (export/bop.py): the catalog's meshes in
millimetres, and the same surfaces with vertices evenly spaced about every 1/60 of the
diameter, as BOP's own models_eval (remeshed by voxels) are."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ...store.manifest import atomic_write_bytes
from .scenes import write_json


def export_models(source, dest: Path, done: dict) -> dict:
    """models/obj_OOOOOO.ply in mm and models_info.json, read through the export's `source`
    (every byte checked against its record, export/publish.py); returns the usable catalog
    records by model_id (obj_id, mesh_path). A model whose catalog entry changed since
    `done` (the export record's fingerprints by obj_id) is written again, and meshes of obj
    ids the catalog no longer holds are removed."""
    import dataclasses

    from ...store.built_from import model_fingerprint

    (dest / "models").mkdir(parents=True, exist_ok=True)
    (dest / "models_eval").mkdir(parents=True, exist_ok=True)
    records = source.catalog()
    info = source.models_info()
    eval_current = done.get("models_eval") == EVAL_VERSION  # models_eval/ made as now
    prints: dict = {}
    for r in records.values():
        fp = model_fingerprint(dataclasses.asdict(r))
        prints[str(r.obj_id)] = fp
        target = dest / "models" / f"obj_{r.obj_id:06d}.ply"
        if not target.exists() or done.get(str(r.obj_id)) != fp:
            mesh = source.mesh(r)
            mesh.apply_scale(1000.0)  # metres -> millimetres
            atomic_write_bytes(target, mesh.export(file_type="ply"))
        evaluated = dest / "models_eval" / target.name
        if not evaluated.exists() or done.get(str(r.obj_id)) != fp or not eval_current:
            _write_eval_model(target, evaluated, info[str(r.obj_id)]["diameter"])
    for sub in ("models", "models_eval"):
        for old in (dest / sub).glob("obj_*.ply"):
            if old.stem.removeprefix("obj_").lstrip("0") not in prints:
                old.unlink()
    write_json(dest / "models" / "models_info.json", info)
    write_json(dest / "models_eval" / "models_info.json", info)
    done.clear()
    done.update(prints)
    done["models_eval"] = EVAL_VERSION
    return records


EVAL_EDGES = 60  # models_eval's vertex spacing: the diameter / EVAL_EDGES
EVAL_VERSION = 2  # 1: CAD triangles split to edges under the spacing (slivers, 4-9x the vertices)


def _write_eval_model(model: Path, target: Path, diameter_mm: float) -> None:
    """models_eval/: the model remeshed with vertices evenly spaced at `diameter /
    EVAL_EDGES` (the errors MSSD, MSPD and ADD take their maxima and means over the
    vertices; a CAD mesh has them only at its corners and along its slivers), by
    `even_remesh`; a mesh that is not closed has its triangles split instead.

    The remesh (seconds a model) is a function of the models/ file's bytes and the
    diameter alone, so it is kept in the user's cache (`cache_dir()`/models_eval/, one PLY
    a model) and a later export of the same model copies it."""
    import hashlib

    data = model.read_bytes()
    key = hashlib.sha256(data + f"|{diameter_mm!r}|{EVAL_EDGES}|{EVAL_VERSION}".encode())
    cached = cache_dir() / "models_eval" / f"{key.hexdigest()[:32]}.ply"
    try:
        atomic_write_bytes(target, cached.read_bytes())
        return
    except OSError:
        pass
    ply = _eval_ply(model, diameter_mm)
    atomic_write_bytes(target, ply)
    try:
        cached.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_bytes(cached, ply)
    except OSError:  # a read-only or full home: computed again next time
        pass


def cache_dir() -> Path:
    """Where results that depend on input bytes alone are kept between runs:
    $SCENEGEN_CACHE, else $XDG_CACHE_HOME/scenegen, else ~/.cache/scenegen."""
    import os

    if os.environ.get("SCENEGEN_CACHE"):
        return Path(os.environ["SCENEGEN_CACHE"])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "scenegen"


def _eval_ply(model: Path, diameter_mm: float) -> bytes:
    import trimesh

    mesh = trimesh.load(model, process=False)
    spacing = diameter_mm / EVAL_EDGES
    if mesh.is_watertight:
        v, f = even_remesh(mesh, spacing)
    else:
        v, f = trimesh.remesh.subdivide_to_size(np.asarray(mesh.vertices),
                                                np.asarray(mesh.faces), max_edge=spacing,
                                                max_iter=12)
    return trimesh.Trimesh(v, f, process=False).export(file_type="ply")


def even_remesh(mesh, spacing: float) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, faces) of a closed mesh remeshed at `spacing`: the naive surface net of its
    filled voxels of that pitch (a vertex in each voxel cell the surface crosses, a quad per
    crossing, split along its shorter diagonal), each vertex then moved to its closest point
    on the mesh, so every vertex lies on the surface. Wound outwards like the mesh."""
    import trimesh

    vox = mesh.voxelized(pitch=spacing).fill()
    cells, quads = surface_net(vox.matrix)
    v, _, _ = trimesh.proximity.closest_point(mesh, trimesh.transform_points(cells, vox.transform))
    d02 = np.linalg.norm(v[quads[:, 0]] - v[quads[:, 2]], axis=1)
    d13 = np.linalg.norm(v[quads[:, 1]] - v[quads[:, 3]], axis=1)
    a = (d02 <= d13)[:, None]
    f = np.concatenate([np.where(a, quads[:, [0, 1, 2]], quads[:, [0, 1, 3]]),
                        np.where(a, quads[:, [0, 2, 3]], quads[:, [1, 2, 3]])])
    return v, f


def surface_net(occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices in voxel index coordinates, quads) of the naive surface net of a boolean
    grid: a vertex at the centre of each cell (8 neighbouring voxels) whose voxels disagree,
    and for each pair of neighbouring voxels one in and one out, the quad of the 4 cells
    around their shared face, wound counter-clockwise seen from outside."""
    occ = np.pad(occ, 1)
    c = occ.astype(np.int8)
    n = sum(c[i:c.shape[0] - 1 + i, j:c.shape[1] - 1 + j, k:c.shape[2] - 1 + k]
            for i in (0, 1) for j in (0, 1) for k in (0, 1))
    cells = np.argwhere((n > 0) & (n < 8))
    index = np.full(n.shape, -1, np.int64)
    index[tuple(cells.T)] = np.arange(len(cells))
    quads = []
    for a in range(3):
        b, c_ = (a + 1) % 3, (a + 2) % 3
        lo = occ[tuple(slice(0, -1) if ax == a else slice(None) for ax in range(3))]
        hi = occ[tuple(slice(1, None) if ax == a else slice(None) for ax in range(3))]
        p = np.argwhere(lo != hi)  # voxel p and p + e_a differ
        ring = []
        for db, dc in ((-1, -1), (0, -1), (0, 0), (-1, 0)):  # counter-clockwise about +a
            off = np.zeros(3, np.int64)
            off[b], off[c_] = db, dc
            ring.append(index[tuple((p + off).T)])
        q = np.stack(ring, 1)
        inward = ~lo[tuple(p.T)]  # p outside: the face looks down -a
        q[inward] = q[inward][:, ::-1]
        quads.append(q)
    return cells - 0.5, np.concatenate(quads)  # padded cell i: centre at voxel i - 0.5
