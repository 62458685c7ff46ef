"""The model catalog: CAD and mesh files in, normalised models with collision shapes out.

    cad.py        reading STEP / IGES (OpenCASCADE through cascadio) and meshes (trimesh)
    normalise.py  cleaning, centring, scaling, decimation, diameter
    symmetry.py   rotational symmetry estimated from the surface; the symmetry frame
    collision.py  collision shapes (convex hull or V-HACD)
    ingest.py     a folder -> models.parquet, models/, collision/, models_info.json, cached
    demo_models/  the bundled demo parts
"""

from .ingest import (
    DEMO_DIR,
    DEMO_LABELS,
    IngestResult,
    ModelRecord,
    discover,
    estimate_catalog,
    ingest,
    load_labels,
    model_id_for,
    read_catalog,
    write_models_info,
)
from .normalise import decimate, diameter, normalise

__all__ = ["DEMO_DIR", "DEMO_LABELS", "IngestResult", "ModelRecord", "decimate", "diameter",
           "discover", "estimate_catalog", "ingest", "load_labels", "model_id_for", "normalise",
           "read_catalog", "write_models_info"]
