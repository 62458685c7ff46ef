"""The toolkit's dataset entry of a BOP export (export/bop.py), written as data: this
export's values in DEST/bop_dataset_params.json, read by a fixed loader,
DEST/bop_dataset_params.py (a copy of export/bop/toolkit/dataset_loader.py, the same bytes in every
export), which the toolkit's dataset_params.py runs (`registration_lines`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ...store.manifest import atomic_write_bytes, atomic_write_text

PARAMS = "bop_dataset_params.py"  # in DEST: the loader the toolkit's dataset_params runs
PARAMS_JSON = "bop_dataset_params.json"  # in DEST: the values it reads
LOADER = Path(__file__).parent / "toolkit" / "dataset_loader.py"


def registration_lines(dest: Path) -> list[str]:
    """The two lines a user adds at the end of bop_toolkit_lib/dataset_params.py."""
    return [f"import runpy  # the scenegen export {dest.resolve().name}",
            f"runpy.run_path({str(dest.resolve() / PARAMS)!r})['register'](globals())"]


def write_dataset_params(folder: Path, folders, records: dict, camera: dict,
                         rgb_format: str, dest: Path) -> Path:
    """FOLDER/bop_dataset_params.json and its loader, for the export that FOLDER becomes
    at DEST: every field the toolkit's get_model_params and get_split_params give a
    classic-format dataset (its name is DEST's folder name, BOP's convention). Depth range:
    the camera-object distances of the ground truth; elevation range: the cameras' over
    the table."""
    dists, elevs = [], []
    scene_ids = []
    for scene_id, written in folders.written():
        scene_ids.append(scene_id)
        for cam in written.docs["scene_camera"].values():
            R, t = np.reshape(cam["cam_R_w2c"], (3, 3)), np.asarray(cam["cam_t_w2c"])
            c = -R.T @ t
            elevs.append(float(np.arcsin(c[2] / np.linalg.norm(c))))
        for gts in written.docs["scene_gt"].values():
            dists += [float(np.linalg.norm(g["cam_t_m2c"])) for g in gts]
    info = json.loads((folder / "models" / "models_info.json").read_text())
    symmetric = sorted(int(k) for k, v in info.items()
                       if v.get("symmetries_discrete") or v.get("symmetries_continuous"))
    values = {"name": dest.resolve().name,
              "obj_ids": sorted(int(r.obj_id) for r in records.values()),
              "symmetric_obj_ids": symmetric, "scene_ids": scene_ids,
              "im_size": [int(camera["width"]), int(camera["height"])],
              "rgb_ext": "." + rgb_format,
              "depth_range": [round(min(dists), 2), round(max(dists), 2)] if dists else None,
              "elev_range": [round(min(elevs), 4), round(max(elevs), 4)] if elevs else None,
              "registration": registration_lines(dest)}
    atomic_write_text(folder / PARAMS_JSON, json.dumps(values, indent=1) + "\n")
    path = folder / PARAMS
    atomic_write_bytes(path, LOADER.read_bytes())
    return path
