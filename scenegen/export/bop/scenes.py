"""The train_pbr scene folders of a BOP export (export/bop.py): images, depth, masks and
the scene_camera / scene_gt / scene_gt_info files, and the test targets."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...errors import UsageError
from ...store.manifest import atomic_write_bytes, atomic_write_text

SPLIT = "train_pbr"
IMAGES_PER_FOLDER = 1000  # as BOP's own train_pbr groups its images


def write_json(path: Path, doc) -> None:
    atomic_write_text(path, json.dumps(doc, indent=1, sort_keys=True) + "\n")


def bop_ids(scene_index: int, camera_index: int, per_scene: int) -> tuple[int, int]:
    """(BOP scene id, im_id) of scenegen scene s's camera c, P = `per_scene` images a scene:
    folder s // Q at im_id (s mod Q) * P + c, Q = IMAGES_PER_FOLDER // P scenes a folder."""
    per_folder = max(1, IMAGES_PER_FOLDER // per_scene)
    return scene_index // per_folder, (scene_index % per_folder) * per_scene + camera_index


def images_per_scene(man: dict) -> int:
    cams = man["config"]["cameras"]
    return int(cams["n_oblique"]) + int(cams["n_overhead"])


class _Folder:
    """One BOP scene folder of train_pbr: up to IMAGES_PER_FOLDER images of consecutive
    scenegen scenes, scenegen scene s's camera c at im_id (s mod Q) * P + c (P images a
    scene, Q = IMAGES_PER_FOLDER // P scenes a folder), so every id is fixed by the scene's
    index alone and a rebuilt scene's images replace its own."""

    NAMES = ("scene_camera", "scene_gt", "scene_gt_info")

    def __init__(self, path: Path, per_scene: int):
        self.path, self.per_scene = path, per_scene
        self.docs = {n: _read_ids(path / f"{n}.json") for n in self.NAMES}
        self.dirty = False

    def complete(self) -> bool:
        return (self.path / "scene_gt_info.json").exists()

    def ids_of(self, scene_index: int) -> list[int]:
        return [bop_ids(scene_index, c, self.per_scene)[1] for c in range(self.per_scene)]

    def drop(self, im_ids: list[int]) -> None:
        """Every file and entry of these images."""
        for im_id in im_ids:
            for name in self.NAMES:
                self.dirty |= self.docs[name].pop(im_id, None) is not None
            for sub in ("rgb", "depth"):
                for f in (self.path / sub).glob(f"{im_id:06d}.*"):
                    f.unlink()
            for sub in ("mask", "mask_visib"):
                for f in (self.path / sub).glob(f"{im_id:06d}_*.png"):
                    f.unlink()

    def put(self, im_id: int, camera: dict, gt: list, gt_info: list) -> None:
        for name, entry in zip(self.NAMES, (camera, gt, gt_info)):
            self.docs[name][im_id] = entry
        self.dirty = True

    def flush(self) -> None:
        import shutil

        if not self.dirty:
            return
        (self.path / "scene_gt_coco.json").unlink(missing_ok=True)  # made again from these
        if not self.docs["scene_gt"]:  # nothing left in it
            shutil.rmtree(self.path, ignore_errors=True)
        else:
            for name in self.NAMES:  # scene_gt_info.json last: the folder is done when it is
                write_json(self.path / f"{name}.json",
                      {str(k): v for k, v in sorted(self.docs[name].items())})
        self.dirty = False


class Folders:
    """The train_pbr folders an export touches, each read once and kept: every folder of
    DEST's scenes is opened (a skipped scene's too), so the test targets and the dataset
    entry are made from them without reading the files again."""

    def __init__(self, split: Path, per_scene: int):
        self.split, self.per_scene, self.open = split, per_scene, {}

    def of(self, scene_index: int) -> _Folder:
        bop_scene = bop_ids(scene_index, 0, self.per_scene)[0]
        if bop_scene not in self.open:
            self.open[bop_scene] = _Folder(self.split / f"{bop_scene:06d}", self.per_scene)
        return self.open[bop_scene]

    def flush(self) -> None:
        for f in self.open.values():
            f.flush()

    def written(self) -> list[tuple[int, _Folder]]:
        """(BOP scene id, folder) of every folder that holds images, by id."""
        return [(k, f) for k, f in sorted(self.open.items()) if f.docs["scene_gt"]]


def _read_ids(path: Path) -> dict:
    if not path.exists():
        return {}
    return {int(k): v for k, v in json.loads(path.read_text()).items()}


def write_test_targets(dest: Path, folders: Folders, min_visib_fract: float = 0.1) -> int:
    """DEST/test_targets_bop19.json as the toolkit's enumerate_test_targets.py defines it:
    per image, each object id with an instance at least 10 % visible and how many; returns
    the number of targets."""
    targets = []
    for scene_id, folder in folders.written():
        gt, info = folder.docs["scene_gt"], folder.docs["scene_gt_info"]
        for im_id in sorted(gt):
            count: dict[int, int] = {}
            for g, i in zip(gt[im_id], info[im_id]):
                if i["visib_fract"] >= min_visib_fract:
                    count[g["obj_id"]] = count.get(g["obj_id"], 0) + 1
            targets += [{"scene_id": scene_id, "im_id": im_id, "obj_id": oid,
                         "inst_count": n} for oid, n in count.items()]
    write_json(dest / "test_targets_bop19.json", targets)
    return len(targets)


@dataclass
class Image:
    """One camera of one scene in BOP's terms, ready to be written as files (export bop)
    or as a webdataset sample (export webdataset): the image, its uint16 depth, its
    scene_camera / scene_gt / scene_gt_info entries, and per object (gt index order) the
    whole silhouette and the visible mask."""

    camera_index: int
    rgb: np.ndarray  # H x W x 3, RGB
    depth: np.ndarray  # uint16: mm = value * camera["depth_scale"]
    camera: dict
    gt: list[dict]
    gt_info: list[dict]
    masks: list[np.ndarray]  # bool, the whole silhouette within the image
    masks_visib: list[np.ndarray]  # bool, the visible pixels


class SceneWriter:
    """The BOP images of a scenegen scene, from its spec and its whole frames."""

    def __init__(self, source, records: dict, rgb_format: str, per_scene: int):
        self.source, self.records, self.ext = source, records, rgb_format
        self.per_scene = per_scene
        self.meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.camera: dict | None = None  # camera.json, from the first frame made

    def images(self, s_index: int, spec: dict, frames: list[dict]):
        """The scene's images, by camera index (a generator)."""
        from ...store.images import decode_raw, decode_rgb

        cams = {c["index"]: c for c in spec["cameras"]}
        if len(cams) > self.per_scene:
            raise UsageError(f"scene {s_index} has {len(cams)} cameras, its config "
                             f"{self.per_scene}: rebuild the dataset with one config")
        for f in sorted(frames, key=lambda f: f["camera_index"]):
            cam = cams[f["camera_index"]]
            depth, instance = decode_raw(f["depth"]), decode_raw(f["instance"])
            im = Image(f["camera_index"], decode_rgb(f["rgb"]), depth,
                       self._camera(f, cam), [], [], [], [])
            for obj in spec["objects"]:
                g, info, whole, visible = self._object(obj, cam, depth, instance)
                im.gt.append(g)
                im.gt_info.append(info)
                im.masks.append(whole)
                im.masks_visib.append(visible)
            yield im

    def write(self, folder: _Folder, s_index: int, spec: dict, frames: list[dict]
              ) -> tuple[int, int]:
        """One scenegen scene's images and masks into its folder, and their JSON entries
        (written by the folder's flush); returns (images, object instances)."""
        for sub in ("rgb", "depth", "mask", "mask_visib"):
            (folder.path / sub).mkdir(parents=True, exist_ok=True)
        ids = folder.ids_of(s_index)
        images = gts = 0
        for im in self.images(s_index, spec, frames):
            im_id = ids[im.camera_index]
            self._image(folder.path, im_id, im)
            for gt_id, (whole, visible) in enumerate(zip(im.masks, im.masks_visib)):
                name = f"{im_id:06d}_{gt_id:06d}.png"
                _png(folder.path / "mask" / name, whole.astype(np.uint8) * 255)
                _png(folder.path / "mask_visib" / name, visible.astype(np.uint8) * 255)
            folder.put(im_id, im.camera, im.gt, im.gt_info)
            images += 1
            gts += len(im.gt)
        return images, gts

    def encoded(self, im: Image) -> tuple[bytes, bytes]:
        """(rgb file bytes, depth PNG bytes) of an image, as rgb/ and depth/ hold them."""
        import cv2

        params = [cv2.IMWRITE_JPEG_QUALITY, 95] if self.ext == "jpg" else []
        return (_encode(f".{self.ext}", im.rgb[:, :, ::-1], params),
                _encode(".png", im.depth))

    def _image(self, folder: Path, im_id: int, im: Image) -> None:
        """rgb/ and depth/ of one camera."""
        rgb, depth = self.encoded(im)
        atomic_write_bytes(folder / "rgb" / f"{im_id:06d}.{self.ext}", rgb)
        atomic_write_bytes(folder / "depth" / f"{im_id:06d}.png", depth)

    def _camera(self, f: dict, cam: dict) -> dict:
        """One camera's scene_camera.json entry (camera.json from the first)."""
        from ...scene.cameras import camera_arrays

        K, R_wc, t_wc = camera_arrays(cam)
        if self.camera is None:
            self.camera = {"cx": float(K[0, 2]), "cy": float(K[1, 2]), "fx": float(K[0, 0]),
                           "fy": float(K[1, 1]), "width": f["width"], "height": f["height"],
                           "depth_scale": float(f["depth_scale_mm"])}
        return {"cam_K": K.ravel().tolist(), "depth_scale": float(f["depth_scale_mm"]),
                "cam_R_w2c": R_wc.ravel().tolist(), "cam_t_w2c": (t_wc * 1000.0).tolist()}

    def _object(self, obj: dict, cam: dict, depth: np.ndarray, instance: np.ndarray):
        """(scene_gt entry, scene_gt_info entry, whole silhouette, visible mask) of one object
        in one image, in BOP's definitions (millimetres; -1 boxes when not visible)."""
        from ...crops import crop
        from ...scene.cameras import camera_arrays
        from ...scene.spec import model_to_camera

        mid = obj["model_id"]
        if mid not in self.meshes:  # (its bytes checked against its record: export/publish.py)
            m = self.source.mesh(self.records[mid])
            self.meshes[mid] = (np.asarray(m.vertices), np.asarray(m.faces))
        K = camera_arrays(cam)[0]
        W, H = cam["width"], cam["height"]
        R, t = model_to_camera(obj, cam)
        visible = instance == obj["instance_index"] + 1
        amodal, _ = crop.amodal_mask(*self.meshes[mid], K, R, t, W, H, pad=(W, H))
        vis = crop.visibility(visible, amodal, pad=(W, H))
        whole = amodal[H:2 * H, W:2 * W] | visible
        seen = vis["px_count_visib"] > 0
        gt = {"obj_id": int(self.records[mid].obj_id), "cam_R_m2c": R.ravel().tolist(),
              "cam_t_m2c": (t * 1000.0).tolist()}
        info = {"bbox_obj": vis["bbox_obj"] if seen else [-1, -1, -1, -1],
                "bbox_visib": vis["bbox_visib"] if seen else [-1, -1, -1, -1],
                "px_count_all": vis["px_count_all"],
                "px_count_valid": int((depth[whole] > 0).sum()),
                "px_count_visib": vis["px_count_visib"], "visib_fract": vis["visib_fract"]}
        return gt, info, whole, visible


def _encode(suffix: str, img: np.ndarray, params=()) -> bytes:
    import cv2

    ok, buf = cv2.imencode(suffix, img, list(params))
    if not ok:
        raise UsageError(f"OpenCV could not encode a {suffix} image of shape {img.shape}")
    return buf.tobytes()


def _png(path: Path, img: np.ndarray, params=()) -> None:
    """An image file (PNG or JPEG by the name), written atomically (a full disk names it
    and leaves nothing behind), or an error that names it."""
    try:
        data = _encode(path.suffix, img, params)
    except UsageError as e:
        raise UsageError(f"{path}: {e}") from None
    atomic_write_bytes(path, data)
