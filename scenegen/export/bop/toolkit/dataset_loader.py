"""A scenegen export's entry for the BOP toolkit (bop_toolkit_lib/dataset_params.py),
written by `scenegen export bop`: this loader is the same file in every export; the values
are this folder's bop_dataset_params.json. `scenegen export bop-eval` registers it for its
run; to use the toolkit's scripts directly, add the two lines that `scenegen export bop`
printed (also in the JSON, "registration") at the end of that file:

    import runpy
    runpy.run_path("<this folder>/bop_dataset_params.py")["register"](globals())

then use the folder's name as the dataset name, split "train" with split type "pbr" (the
folder train_pbr) or none, and for VSD pass --vsd_deltas NAME:15 to eval_calc_errors.py.
The datasets path is the folder above this one (BOP_PATH, as for every BOP dataset).

cam_K puts pixel centres at integer coordinates (cx = (width - 1) / 2 for a centred
camera), as OpenCV and BlenderProc do, and mask/ and mask_visib/ sample them there; the
toolkit's renderer samples half a pixel off that (with cx, cy + 0.5 its masks are ours).
"""

import json
import math
from os.path import dirname, join

AZIMUTH_RANGE = (0.0, 2 * math.pi)
VSD_DELTA = 15  # mm, as for most BOP datasets
SUPPORTED_ERROR_TYPES = ["ad", "add", "adi", "vsd", "mssd", "mspd", "cus", "proj"]


def values(folder=None):
    """This export's values: bop_dataset_params.json beside this file (name, obj_ids,
    symmetric_obj_ids, scene_ids, im_size, rgb_ext, depth_range, elev_range)."""
    with open(join(folder or dirname(__file__), "bop_dataset_params.json")) as f:
        return json.load(f)


def model_params(datasets_path, model_type=None, v=None):
    """get_model_params for this dataset: models/ (models_eval/ for model_type "eval")."""
    v = v or values()
    folder = "models" + ("_" + model_type if model_type else "")
    path = join(datasets_path, v["name"], folder)
    return {"obj_ids": list(v["obj_ids"]), "symmetric_obj_ids": list(v["symmetric_obj_ids"]),
            "model_tpath": join(path, "obj_{obj_id:06d}.ply"),
            "models_info_path": join(path, "models_info.json")}


def split_params(datasets_path, split, split_type=None, v=None):
    """get_split_params for this dataset's one split, train_pbr (classic BOP format)."""
    v = v or values()
    if split != "train" or split_type not in ("pbr", None):
        raise ValueError(f"{v['name']} has one split, train with split type pbr (or none: the "
                         f"toolkit's results files name it so), not {split!r} / {split_type!r}")
    split_type = "pbr"
    base = join(datasets_path, v["name"])
    sp = join(base, "train_pbr", "{scene_id:06d}")
    p = {"name": v["name"], "split": split, "split_type": split_type, "base_path": base,
         "depth_range": tuple(v["depth_range"]) if v["depth_range"] else None,
         "azimuth_range": AZIMUTH_RANGE,
         "elev_range": tuple(v["elev_range"]) if v["elev_range"] else None,
         "im_modalities": ["rgb", "depth"], "eval_sensor": None, "eval_modality": None,
         "scene_ids": list(v["scene_ids"]), "im_size": tuple(v["im_size"]),
         "split_path": join(base, "train_pbr"),
         "supported_error_types": list(SUPPORTED_ERROR_TYPES)}
    p.update({"gray_tpath": join(sp, "gray", "{im_id:06d}.png"),
              "rgb_tpath": join(sp, "rgb", "{im_id:06d}" + v["rgb_ext"]),
              "depth_tpath": join(sp, "depth", "{im_id:06d}.png"),
              "scene_camera_tpath": join(sp, "scene_camera.json"),
              "scene_gt_tpath": join(sp, "scene_gt.json"),
              "scene_gt_info_tpath": join(sp, "scene_gt_info.json"),
              "scene_gt_coco_tpath": join(sp, "scene_gt_coco.json"),
              "mask_tpath": join(sp, "mask", "{im_id:06d}_{gt_id:06d}.png"),
              "mask_visib_tpath": join(sp, "mask_visib", "{im_id:06d}_{gt_id:06d}.png")})
    return p


def register(namespace):
    """Put this dataset in front of the toolkit's get_model_params and get_split_params
    (the namespace of bop_toolkit_lib/dataset_params.py); other datasets go on to them."""
    v = values()
    get_model, get_split = namespace["get_model_params"], namespace["get_split_params"]

    def get_model_params(datasets_path, dataset_name, model_type=None):
        if dataset_name == v["name"]:
            return model_params(datasets_path, model_type, v)
        return get_model(datasets_path, dataset_name, model_type)

    def get_split_params(datasets_path, dataset_name, split, split_type=None):
        if dataset_name == v["name"]:
            return split_params(datasets_path, split, split_type, v)
        return get_split(datasets_path, dataset_name, split, split_type)

    namespace["get_model_params"], namespace["get_split_params"] = (get_model_params,
                                                                    get_split_params)
