"""`scenegen models estimate`: re-estimating the symmetry of a catalog's models from their
meshes, cached by mesh content and the symmetry settings."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

from ..config import CatalogConfig
from ..store.hashing import sha256_file
from ..store.manifest import atomic_write_text
from . import symmetry as estimator
from .records import ModelRecord, read_catalog


def estimate_catalog(catalog_dir: str | Path, cfg: CatalogConfig | None = None,
                     progress: bool = True) -> dict[str, tuple[ModelRecord, dict]]:
    """Re-estimate the symmetry of every usable model of a catalog from its mesh.

    Cached by mesh content and the symmetry settings under CATALOG_DIR/cache/symmetry/.
    Returns source path -> (record, {"orders", "note", "residuals", "seconds"}).
    """
    import trimesh
    from tqdm import tqdm

    cfg = cfg or CatalogConfig()
    out = Path(catalog_dir)
    settings = {k: v for k, v in dataclasses.asdict(cfg).items() if k.startswith("symmetry")}
    cache = out / "cache" / "symmetry"
    cache.mkdir(parents=True, exist_ok=True)
    result = {}
    recs = [r for r in read_catalog(out) if r.status == "ok"]
    for rec in tqdm(recs, desc="symmetry", unit="model", disable=not progress, leave=False):
        mesh_file = out / rec.mesh_path
        key = hashlib.sha256(f"{sha256_file(mesh_file)}\0{json.dumps(settings, sort_keys=True)}"
                             .encode()).hexdigest()[:24]
        path = cache / f"{key}.json"
        if path.exists():
            res = json.loads(path.read_text())
        else:
            m = trimesh.load(mesh_file, process=False)
            t = time.perf_counter()
            est = estimator.estimate(m.vertices, m.faces, cfg)
            res = {"orders": est.orders_int, "note": est.note, "residuals": est.residuals,
                   "seconds": round(time.perf_counter() - t, 3)}
            atomic_write_text(path, json.dumps(res, sort_keys=True))
        result[rec.source_path] = (rec, res)
    return result
