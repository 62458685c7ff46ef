"""Rendered frames + settled spec -> crop rows (the schema in store/schema.py), with view labels."""

from __future__ import annotations

import numpy as np

from ..catalog import ModelRecord
from ..config import Config
from ..posemath import labels, symmetry
from ..posemath.rotations import allocentric, matrix_to_quat
from ..scene.cameras import camera_arrays
from ..scene.spec import SceneSpec, model_to_camera
from ..store.images import encode_depth, encode_mask, encode_rgb
from . import crop


def scene_rows(spec: SceneSpec, frames: list, models: dict[str, ModelRecord],
               meshes: dict[str, tuple[np.ndarray, np.ndarray]], cfg: Config
               ) -> tuple[list[dict], int]:
    """Crop rows for every visible object in every frame; returns (rows, skipped)."""
    cc = cfg.crops
    rows: list[dict] = []
    pending: list[tuple[dict, np.ndarray, str]] = []
    skipped = 0
    cams = {c["index"]: c for c in spec["cameras"]}
    for fr in frames:
        cam = cams[fr.camera_index]
        K, R_wc, t_wc = camera_arrays(cam)
        W, H = cam["width"], cam["height"]
        for obj in spec["objects"]:
            rec = models[obj["model_id"]]
            verts, faces = meshes[obj["model_id"]]
            R, t = model_to_camera(obj, cam)
            amodal, uvz = crop.amodal_mask(verts, faces, K, R, t, W, H)
            visible = fr.instance == obj["instance_index"] + 1
            vis = crop.visibility(visible, amodal)
            if vis["px_count_all"] == 0:
                continue  # not in this frame at all
            if vis["visib_fract"] < cc.min_visib_fract or vis["px_count_visib"] < cc.min_px_visib:
                skipped += 1
                continue
            box = crop.bbox_of_points(uvz[:, :2], W, H, clip=False)
            c = crop.make_crop(fr.rgb, fr.depth, visible, K, box, cc)
            q = matrix_to_quat(R)
            q_allo = matrix_to_quat(allocentric(R, t))
            row = {
                "sample_id": f"{spec['scene_id']}-c{cam['index']:02d}-i{obj['instance_index']:02d}",
                "scene_id": spec["scene_id"], "scene_index": spec["scene_index"],
                "dataset_seed": spec["dataset_seed"], "camera_index": cam["index"],
                "camera_kind": cam["kind"], "instance_index": obj["instance_index"],
                "model_id": obj["model_id"], "image_size": [W, H],
                "cam_K": K.ravel().tolist(), "crop_box": c.crop_box,
                "crop_K": c.crop_K.ravel().tolist(), "crop_size": cc.size,
                "rgb": encode_rgb(c.rgb),
                "mask_visib": encode_mask(c.mask),
                "depth": encode_depth(c.depth, cc.depth_scale_mm),
                "depth_scale_mm": cc.depth_scale_mm,
                "cam_R_m2c": R.ravel().tolist(), "cam_t_m2c": t.tolist(),
                "quat_m2c": q.tolist(), "quat_allo": q_allo.tolist(),
                "cam_R_w2c": R_wc.ravel().tolist(), "cam_t_w2c": t_wc.tolist(),
                "bbox_obj": crop.bbox_of_points(uvz[:, :2], W, H, clip=True),
                "bbox_visib": vis["bbox_visib"], "px_count_all": vis["px_count_all"],
                "px_count_visib": vis["px_count_visib"], "visib_fract": vis["visib_fract"],
                "sym_orders": list(rec.sym_orders), "sym_source": rec.sym_source,
                "material_id": obj["material_id"],
                "table_material_id": spec["table_material_id"],
            }
            pending.append((row, q_allo, obj["model_id"]))
    # labels in one vectorised pass per model (one symmetry group each)
    by_model: dict[str, list[int]] = {}
    for i, (_, _, mid) in enumerate(pending):
        by_model.setdefault(mid, []).append(i)
    for mid, idx in by_model.items():
        g = symmetry.group(models[mid].sym_orders)
        q = np.stack([pending[i][1] for i in idx])
        for n in (80, 168):
            lab = labels.view_labels(q, g, n, cfg.labels.equal_tolerance_deg)
            for k, i in enumerate(idx):
                pending[i][0][f"view_{n}"] = int(lab["nearest"][k])
                pending[i][0][f"view_dist_{n}"] = lab["dist_deg"][k].tolist()
    rows = [p[0] for p in pending]
    return rows, skipped
