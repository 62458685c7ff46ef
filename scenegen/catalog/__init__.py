"""The model catalog: CAD and mesh files in, normalised models with collision shapes out.

    cad.py          reading STEP / IGES (OpenCASCADE through cascadio) and meshes (trimesh)
    normalise.py    cleaning, centring, scaling, decimation, diameter
    symmetry.py     rotational symmetry estimated from the surface; the symmetry frame
    collision.py    collision shapes (convex hull or V-HACD)
    ingest.py       a folder -> models.parquet, models/, collision/: the orchestration
    discover.py     which files of a folder are candidate models
    labels.py       hand symmetry labels, checked
    cache.py        records cached by file content and ingest parameters
    obj_ids.py      the obj_id registry (BOP object ids, never reused)
    bop_models.py   a BOP model folder's ids and symmetries
    models_info.py  BOP's models_info.json
    records.py      ModelRecord, IngestResult, the model id, read_catalog
    estimate.py     re-estimating a catalog's symmetry (`scenegen models estimate`)
    generate/       the generated parametric catalog (its families and solids), apart from
                    the ingest of files
    demo_models/    the bundled demo parts

The model frame (its origin, axes and units) is stated once, in docs/SCHEMA.md.
"""

from .discover import DEMO_DIR, DEMO_LABELS, discover
from .estimate import estimate_catalog
from .ingest import ingest, reject_models
from .labels import load_labels
from .models_info import write_models_info
from .normalise import decimate, diameter, normalise
from .records import IngestResult, ModelRecord, model_id_for, read_catalog, read_records, usable_pool

__all__ = ["DEMO_DIR", "DEMO_LABELS", "IngestResult", "ModelRecord", "decimate", "diameter",
           "discover", "estimate_catalog", "ingest", "load_labels", "model_id_for", "normalise",
           "read_catalog", "read_records", "reject_models", "usable_pool", "write_models_info"]
