"""Rendered frames + settled spec -> crop rows (the schema in store/schema.py), with view labels."""

from __future__ import annotations

import numpy as np

from ..catalog.records import ModelRecord
from ..config import Config
from ..posemath import labels, symmetry
from ..posemath.rotations import allocentric, matrix_to_quat
from ..scene.cameras import camera_arrays
from ..scene.spec import SceneSpec, model_to_camera
from ..store import images as codec
from . import crop


def scene_rows(spec: SceneSpec, frames: list, models: dict[str, ModelRecord],
               meshes: dict[str, tuple[np.ndarray, np.ndarray]], cfg: Config,
               render_crop=None) -> tuple[list[dict], int]:
    """Crop rows for every visible object in every frame; returns (rows, skipped).

    `frames` decide which objects are cropped (their instance ids give BOP's visibility
    fields in frame pixels). Without `render_crop` each crop is resampled from its frame;
    with it (the crop-camera mode, where frames hold only ids and depth) each crop is
    `render_crop(camera record)`, a render at S x S through crop_K."""
    cc = cfg.crops
    images = _image_cells(cfg)
    pending: list[tuple[dict, np.ndarray, str]] = []
    skipped = 0
    coord_maps = _coord_maps(cfg, meshes)
    cams = {c["index"]: c for c in spec["cameras"]}
    for fr in frames:
        cam = cams[fr.camera_index]
        K, R_wc, t_wc = camera_arrays(cam)
        W, H = cam["width"], cam["height"]
        for obj in spec["objects"]:
            rec = models[obj["model_id"]]
            verts, faces = meshes[obj["model_id"]]
            R, t = model_to_camera(obj, cam)
            amodal, uvz = crop.amodal_mask(verts, faces, K, R, t, W, H, pad=(W, H))
            visible = fr.instance == obj["instance_index"] + 1
            vis = crop.visibility(visible, amodal, pad=(W, H))
            if vis["in_frame"] == 0:
                continue  # not in this frame at all
            if vis["visib_fract"] < cc.min_visib_fract or vis["px_count_visib"] < cc.min_px_visib:
                skipped += 1
                continue
            c = _crop_of(fr, cam, K, visible, crop.bbox_of_points(uvz[:, :2]), obj, cc,
                         render_crop)
            q_allo = matrix_to_quat(allocentric(R, t))
            row = _crop_row(spec, cam, (K, R_wc, t_wc), obj, rec, c, vis, R, t, q_allo, cc,
                            images)
            if coord_maps is not None:
                row.update(coord_maps.cells(obj["model_id"], R, t, c.crop_K, c.mask))
            pending.append((row, q_allo, obj["model_id"]))
    _add_view_labels(pending, models, cfg.labels.equal_tolerance_deg)
    return [p[0] for p in pending], skipped


def _coord_maps(cfg: Config, meshes: dict):
    """The object-coordinate maps' maker where output.object_coords asks for them."""
    if not cfg.output.object_coords:
        return None
    from .coords import CoordMaps

    return CoordMaps(meshes)


def _crop_of(fr, cam: dict, K: np.ndarray, visible: np.ndarray, box, obj: dict, cc,
             render_crop):
    """An object's crop: resampled from its frame, or rendered through its crop camera
    (`render_crop`, the crop-camera mode)."""
    if render_crop is None:
        return crop.make_crop(fr.rgb, fr.depth, visible, K, box, cc)
    crop_box, crop_K, crop_cam = crop.crop_camera(cam, K, box, cc)
    return crop.rendered_crop(render_crop(crop_cam), crop_box, crop_K,
                              obj["instance_index"] + 1, cam["width"], cam["height"])


def _crop_row(spec: SceneSpec, cam: dict, arrays: tuple, obj: dict, rec: ModelRecord, c,
              vis: dict, R: np.ndarray, t: np.ndarray, q_allo: np.ndarray, cc, images) -> dict:
    """One crop's row (its images, camera, pose and visibility; view labels are added
    after, for all of a scene's rows at once); `arrays` the camera's (K, R_wc, t_wc)."""
    K, R_wc, t_wc = arrays
    W, H = cam["width"], cam["height"]
    return {
        "sample_id": f"{spec['scene_id']}-c{cam['index']:02d}-i{obj['instance_index']:02d}",
        "scene_id": spec["scene_id"], "scene_index": spec["scene_index"],
        "dataset_seed": spec["dataset_seed"], "camera_index": cam["index"],
        "camera_kind": cam["kind"], "instance_index": obj["instance_index"],
        "model_id": obj["model_id"], "obj_id": rec.obj_id, "image_size": [W, H],
        "cam_K": K.ravel().tolist(), "crop_box": c.crop_box,
        "crop_K": c.crop_K.ravel().tolist(), "crop_size": cc.size,
        # with the camera look, the frame or crop render carries its effects
        **images(c.rgb, c.mask, c.depth),
        "depth_scale_mm": cc.depth_scale_mm,
        "cam_R_m2c": R.ravel().tolist(), "cam_t_m2c": t.tolist(),
        "quat_m2c": matrix_to_quat(R).tolist(), "quat_allo": q_allo.tolist(),
        "cam_R_w2c": R_wc.ravel().tolist(), "cam_t_w2c": t_wc.tolist(),
        "bbox_obj": vis["bbox_obj"],
        "bbox_visib": vis["bbox_visib"], "px_count_all": vis["px_count_all"],
        "px_count_visib": vis["px_count_visib"], "visib_fract": vis["visib_fract"],
        "sym_orders": list(rec.sym_orders), "sym_source": rec.sym_source,
        "material_id": obj["material_id"],
        "table_material_id": spec["table_material_id"],
    }


def _image_cells(cfg: Config):
    """images(rgb, mask, depth) -> a row's rgb, mask_visib and depth cells in the dataset's
    image encoding (output.images: PNG as Hugging Face Image cells, or the raw codecs)."""
    scale, layout = cfg.crops.depth_scale_mm, cfg.output.images

    def images(rgb, mask, depth):
        return {"rgb": codec.encode_cell("rgb", rgb, layout),
                "mask_visib": codec.encode_cell("mask_visib", mask, layout),
                "depth": codec.encode_cell("depth", codec.depth_to_uint16(depth, scale), layout)}
    return images


def _add_view_labels(pending: list[tuple[dict, np.ndarray, str]], models: dict[str, ModelRecord],
                     equal_tolerance_deg: float) -> None:
    """view_80 / view_168 and their distances into each (row, allocentric quat, model id), in
    one vectorised pass per model (one symmetry group each)."""
    by_model: dict[str, list[int]] = {}
    for i, (_, _, mid) in enumerate(pending):
        by_model.setdefault(mid, []).append(i)
    for mid, idx in by_model.items():
        g = symmetry.group(models[mid].sym_orders)
        q = np.stack([pending[i][1] for i in idx])
        for n in (80, 168):
            lab = labels.view_labels(q, g, n, equal_tolerance_deg)
            for k, i in enumerate(idx):
                pending[i][0][f"view_{n}"] = int(lab["nearest"][k])
                pending[i][0][f"view_dist_{n}"] = lab["dist_deg"][k].tolist()


Box = tuple[int, int, int, int]  # x0, y0, x1, y1 in pixels, y down, end exclusive


def _window(box, W: int, H: int, cfg: Config, margin_px: int) -> Box | None:
    """An object's render window: its crop window joined with its projected `box`, plus
    `margin_px`, clipped to the W x H frame; None where it is not in the frame."""
    if box[0] > W or box[1] > H or box[0] + box[2] < 0 or box[1] + box[3] < 0:
        return None
    x0, y0, side = crop.crop_window(box, W, H, cfg.crops)
    lo = (min(x0, box[0]) - margin_px, min(y0, box[1]) - margin_px)
    hi = (max(x0 + side, box[0] + box[2]) + margin_px,
          max(y0 + side, box[1] + box[3]) + margin_px)
    b = (int(max(np.floor(lo[0]), 0)), int(max(np.floor(lo[1]), 0)),
         int(min(np.ceil(hi[0]) + 1, W)), int(min(np.ceil(hi[1]) + 1, H)))
    return b if b[2] > b[0] and b[3] > b[1] else None


def render_regions(spec: SceneSpec, meshes: dict[str, tuple[np.ndarray, np.ndarray]],
                   cfg: Config, margin_px: int, merge_px: int = 4096,
                   whole: tuple[int, ...] | None = None) -> dict[int, list[Box] | None]:
    """Per camera, the pixel windows holding every crop `scene_rows` can cut from it.

    Each object in the frame gives its crop window joined with its projected box, plus
    `margin_px` (bilinear taps, the denoiser's context), clipped to the frame. Windows are
    then merged greedily while one render of the joined box costs less than two: joined area
    < sum of areas + `merge_px` (what one more render call costs, in pixels of path tracing).
    Cameras in `whole` (default: the first, whose frame is the scene thumbnail) get None,
    the whole frame, as does a camera with an object behind it."""
    from ..posemath.projection import project

    if whole is None:
        whole = (spec["cameras"][0]["index"],) if spec["cameras"] else ()
    out: dict[int, list[Box] | None] = {}
    for cam in spec["cameras"]:
        out[cam["index"]] = None
        if cam["index"] in whole:
            continue
        K, _, _ = camera_arrays(cam)
        W, H = cam["width"], cam["height"]
        boxes: list[Box] = []
        behind = False
        for obj in spec["objects"]:
            R, t = model_to_camera(obj, cam)
            uvz = project(K, R, t, np.asarray(meshes[obj["model_id"]][0], dtype=np.float64))
            if not (uvz[:, 2] > 1e-3).all():
                behind = True
                break
            b = _window(crop.bbox_of_points(uvz[:, :2]), W, H, cfg, margin_px)
            if b is not None:
                boxes.append(b)
        if behind:
            continue
        out[cam["index"]] = merge_boxes(disjoint(boxes), merge_px) or [(0, 0, min(8, W), min(8, H))]
    return out


def disjoint(boxes: list[Box]) -> list[Box]:
    """The union of boxes as non-overlapping boxes (horizontal bands, equal bands joined), so
    no pixel is rendered twice."""
    if not boxes:
        return []
    ys = sorted({b[1] for b in boxes} | {b[3] for b in boxes})
    bands: list[tuple[int, int, tuple]] = []
    for ya, yb in zip(ys[:-1], ys[1:]):
        spans = sorted((b[0], b[2]) for b in boxes if b[1] <= ya and b[3] >= yb)
        merged: list[list[int]] = []
        for x0, x1 in spans:
            if merged and x0 <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], x1)
            else:
                merged.append([x0, x1])
        key = tuple(map(tuple, merged))
        if bands and bands[-1][2] == key and bands[-1][1] == ya:
            bands[-1] = (bands[-1][0], yb, key)
        elif key:
            bands.append((ya, yb, key))
    return [(x0, ya, x1, yb) for ya, yb, key in bands for x0, x1 in key]


def merge_boxes(boxes: list[Box], merge_px: int) -> list[Box]:
    """Join two boxes while their joined box costs less than both (area + merge_px each),
    counting the pixels the joined box shares with the other boxes as extra cost."""
    def area(b: Box) -> int:
        return (b[2] - b[0]) * (b[3] - b[1])

    def overlap(a: Box, b: Box) -> int:
        return max(0, min(a[2], b[2]) - max(a[0], b[0])) * max(0, min(a[3], b[3]) - max(a[1], b[1]))

    boxes = list(boxes)
    while len(boxes) > 1:
        best, pair = 0, None
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                a, b = boxes[i], boxes[j]
                u = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                shared = sum(overlap(u, c) for k, c in enumerate(boxes) if k not in (i, j))
                gain = area(a) + area(b) + merge_px - area(u) - shared
                if gain > best:
                    best, pair = gain, (i, j, u)
        if pair is None:
            break
        i, j, u = pair
        boxes = [b for k, b in enumerate(boxes) if k not in (i, j)] + [u]
    return sorted(boxes)
