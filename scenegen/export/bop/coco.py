"""The files BlenderProc's BOP writer adds beside scene_gt (export/bop.py):
train_pbr/SSSSSS/scene_gt_coco.json (COCO instances, as the toolkit's calc_gt_coco.py makes
them with --use_all_gt: every image), DEST/test_targets_bop24.json and DEST/dataset_info.json.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .scenes import Folders, write_json

COCO = "scene_gt_coco.json"
MIN_VISIB = 0.1  # an instance less visible is marked "ignore", as the toolkit marks it


def rle(mask: np.ndarray) -> dict:
    """COCO's uncompressed run-length encoding of a boolean (H, W) mask: run lengths of 0s
    and 1s alternately, the pixels taken column by column, starting with a run of 0s."""
    flat = np.asarray(mask, bool).ravel(order="F")
    edges = np.flatnonzero(flat[1:] != flat[:-1]) + 1
    runs = np.diff(np.concatenate([[0], edges, [flat.size]])).tolist()
    if flat.size and flat[0]:
        runs = [0] + runs
    return {"counts": runs, "size": list(mask.shape)}


def bbox(mask: np.ndarray) -> list[int]:
    """COCO's [x, y, width, height] of a mask's pixels (width = x_max - x_min + 1)."""
    ys, xs = np.nonzero(mask)
    return [int(xs.min()), int(ys.min()), int(xs.max() - xs.min() + 1),
            int(ys.max() - ys.min() + 1)]


def write_coco(folders: Folders, name: str, obj_ids: list[int], rgb_ext: str,
               size: tuple[int, int]) -> int:
    """scene_gt_coco.json of every folder that lacks one (a folder's flush removes it when
    its images change, so none is stale, even after a stopped export): per
    image, each instance's visible mask (RLE, from mask_visib/), its area, its box (of its
    whole silhouette in the image, from mask/: BOP's "amodal" box), its category (obj_id)
    and "ignore" when under 10 % visible. Returns the folders written."""
    import cv2

    categories = [{"id": int(o), "name": str(o), "supercategory": name} for o in obj_ids]
    written = 0
    for _, folder in folders.written():
        path = folder.path / COCO
        if path.exists():
            continue
        images, annotations = [], []
        for im_id in sorted(folder.docs["scene_gt"]):
            images.append({"id": im_id, "file_name": f"rgb/{im_id:06d}.{rgb_ext}",
                           "width": size[0], "height": size[1], "date_captured": "",
                           "license": 1, "coco_url": "", "flickr_url": ""})
            infos = folder.docs["scene_gt_info"][im_id]
            for gt_id, (g, info) in enumerate(zip(folder.docs["scene_gt"][im_id], infos)):
                png = f"{im_id:06d}_{gt_id:06d}.png"
                visib = cv2.imread(str(folder.path / "mask_visib" / png), cv2.IMREAD_GRAYSCALE) > 0
                whole = cv2.imread(str(folder.path / "mask" / png), cv2.IMREAD_GRAYSCALE) > 0
                if not visib.any() or not whole.any():
                    continue
                annotations.append({
                    "id": len(annotations) + 1, "image_id": im_id, "category_id": g["obj_id"],
                    "iscrowd": 0, "area": int(visib.sum()), "bbox": bbox(whole),
                    "segmentation": rle(visib), "width": size[0], "height": size[1],
                    "ignore": bool(info["visib_fract"] < MIN_VISIB)})
        write_json(path, {"info": {"description": f"{name}_train", "url": "", "version": "",
                                   "year": "", "contributor": "scenegen", "date_created": ""},
                          "licenses": [], "categories": categories, "images": images,
                          "annotations": annotations})
        written += 1
    return written


def write_targets_bop24(dest: Path, folders: Folders) -> int:
    """DEST/test_targets_bop24.json: every image with an instance at least 10 % visible, as
    {"scene_id", "im_id"} (BOP 2024 targets name images, not objects); returns how many."""
    targets = []
    for scene_id, folder in folders.written():
        for im_id in sorted(folder.docs["scene_gt"]):
            if any(i["visib_fract"] >= MIN_VISIB for i in folder.docs["scene_gt_info"][im_id]):
                targets.append({"scene_id": scene_id, "im_id": im_id})
    write_json(dest / "test_targets_bop24.json", targets)
    return len(targets)


def write_dataset_info(dest: Path, folders: Folders, man: dict, obj_ids: list[int],
                       camera: dict, rgb_ext: str, name: str) -> None:
    """DEST/dataset_info.json: what the export holds and where it came from (`name`, the
    export's folder name; split, counts, objects, image size and format, depth scale, the
    scenegen dataset and config)."""
    folders_written = folders.written()
    n_images = sum(len(f.docs["scene_gt"]) for _, f in folders_written)
    n_gt = sum(len(v) for _, f in folders_written for v in f.docs["scene_gt"].values())
    write_json(dest / "dataset_info.json", {
        "name": name, "generator": "scenegen",
        "scenegen_version": man.get("scenegen_version", ""),
        "config_hash": man.get("config_hash"), "dataset_seed": man.get("config", {}).get(
            "dataset", {}).get("seed"),
        "splits": {"train_pbr": {"scenes": len(folders_written), "images": n_images,
                                 "instances": n_gt}},
        "obj_ids": [int(o) for o in obj_ids], "im_size": [camera["width"], camera["height"]],
        "rgb": rgb_ext, "depth_scale": camera["depth_scale"], "units": "mm",
        "files": {"targets_bop19": "test_targets_bop19.json",
                  "targets_bop24": "test_targets_bop24.json", "coco": f"train_pbr/*/{COCO}",
                  "toolkit_entry": "bop_dataset_params.py"}})
