"""How a scene becomes frames and crops: one strategy per `render.region`.

    frame         every camera rendered whole; crops resampled from the frames
    crops         only the pixel windows the crops need (render_regions), camera 0 whole
                  (its frame is the scene thumbnail); crops resampled from the windows
    crop_cameras  every camera's ids and depth at 1 sample choose the crops; each crop is then
                  rendered by its own S x S camera through crop_K; camera 0 at half size and
                  8 spp is the thumbnail

`output.frames` stores every pixel of every camera, so it renders with `frame` whatever the
region. The pipeline asks `strategy_for(cfg)` and calls `render`; the cost model asks the
same strategy what one measured rate is per (`per`: a "view" or a "crop"). A new region mode,
or a renderer on another device, is a new class here and nowhere else.

No Blender at import: the renderer is handed in (render/blender.py's BlenderRenderer).
"""

from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import ClassVar

import numpy as np

from ..appearance import look, sensor
from ..config import Config

THUMB_SPP = 8  # the crop-camera thumbnail's samples


@dataclass
class SceneRender:
    """What rendering one scene gave: its crop rows, the whole frames (only when they are
    stored, output.frames), the thumbnail PNG and the seconds spent."""

    rows: list[dict]
    skipped: int  # objects in view but not cropped (too small, cut by the frame edge)
    thumbnail: bytes
    render_s: float
    crop_s: float
    frames: list = field(default_factory=list)


@dataclass
class SceneInputs:
    """The catalog's side of a scene: model records, mesh files, and the meshes as arrays
    (vertices, faces; loaded once per model per shard, for projection and visibility);
    `root`, the dataset folder, holds the distractors' meshes ([clutter])."""

    models: dict
    mesh_paths: dict
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    root: Path | None = None

    def load(self, spec: dict) -> None:
        import trimesh

        from ..scene import distractors

        for d in spec.get("distractors", []):  # rendered (as occluders), never cropped
            if self.root is None:
                raise ValueError("SceneInputs(root=...) is needed for a scene with distractors")
            self.mesh_paths.setdefault(d["key"], distractors.files(d, self.root)[0])
        for o in spec["objects"]:
            if o["model_id"] not in self.meshes:
                m = trimesh.load(self.mesh_paths[o["model_id"]], process=False)
                self.meshes[o["model_id"]] = (np.asarray(m.vertices), np.asarray(m.faces))


class Strategy:
    """One way of turning a settled scene and its cameras into crop rows."""

    name: ClassVar[str]
    per: ClassVar[str]  # "view" or "crop": what the cost model's measured rate is per

    def __init__(self, cfg: Config):
        self.cfg = cfg
        self.preset = cfg.render.resolved()

    def render(self, renderer, spec: dict, inputs: SceneInputs) -> SceneRender:
        raise NotImplementedError


class WholeFrames(Strategy):
    """`render.region = "frame"` (and any region with output.frames): every pixel."""

    name, per = "frame", "view"

    def regions(self, spec: dict, inputs: SceneInputs) -> dict | None:
        return None

    def render(self, renderer, spec: dict, inputs: SceneInputs) -> SceneRender:
        from ..crops.rows import scene_rows

        inputs.load(spec)
        t1 = time.perf_counter()
        regions = self.regions(spec, inputs)
        frames = renderer.render_scene(spec, inputs.mesh_paths, regions)
        t2 = time.perf_counter()
        frames = camera_frames(spec, frames, regions)
        rows, skipped = scene_rows(spec, frames, inputs.models, inputs.meshes, self.cfg)
        thumb = thumbnail(frames[0].rgb) if frames else b""
        return SceneRender(rows, skipped, thumb, t2 - t1, time.perf_counter() - t2,
                           frames if self.cfg.output.frames else [])


class CropWindows(WholeFrames):
    """`render.region = "crops"`: the windows the crops need, camera 0 whole."""

    name, per = "crops", "view"

    def regions(self, spec: dict, inputs: SceneInputs) -> dict | None:
        from ..crops.rows import render_regions

        return render_regions(spec, inputs.meshes, self.cfg, self.preset.region_margin_px,
                              self.preset.region_merge_px)


class CropCameras(Strategy):
    """`render.region = "crop_cameras"`: ids first, then one S x S render per crop. Crop
    seconds are what is left of the scene's time after the render calls."""

    name, per = "crop_cameras", "crop"

    def render(self, renderer, spec: dict, inputs: SceneInputs) -> SceneRender:
        from ..crops.rows import scene_rows

        inputs.load(spec)
        t1 = time.perf_counter()
        r, scene_id = renderer, spec["scene_id"]
        before = r.stats.render_s + r.stats.readback_s
        n = itertools.count()
        cams = {c["index"]: c for c in spec["cameras"]}
        camera = metered = look.sensor_of(spec)

        def render_crop(crop_cam: dict):
            k = next(n)
            fr = supersampled(r, crop_cam, self.preset.crop_supersample, f"{scene_id}-crop{k}")
            if camera is None:
                return fr
            cam = cams[crop_cam["index"]]
            rng = np.random.default_rng([camera["seed"], cam["index"], 1000 + k])
            crop_K = np.asarray(crop_cam["cam_K"], dtype=np.float64).reshape(3, 3)
            return replace(fr, rgb=sensor.apply_crop(fr, cam, crop_K, metered, rng))

        with r.scene_built(spec, inputs.mesh_paths):
            with r.ids_only():
                frames = [r.render_camera(c, tag=f"{scene_id}-ids{c['index']:02d}")
                          for c in spec["cameras"]]
            thumb, metered = _thumbnail_and_meter(r, spec, camera)
            rows, skipped = scene_rows(spec, frames, inputs.models, inputs.meshes, self.cfg,
                                       render_crop=render_crop)
        total = time.perf_counter() - t1
        render_s = r.stats.render_s + r.stats.readback_s - before
        return SceneRender(rows, skipped, thumb, render_s, max(total - render_s, 0.0))


def _thumbnail_and_meter(r, spec: dict, camera: dict | None) -> tuple[bytes, dict | None]:
    """The crop-camera mode's scene thumbnail (camera 0 at half size, THUMB_SPP) and the
    camera model metered from it (exposed once per scene, from camera 0: sensor.py)."""
    from ..crops.crop import crop_affine

    if not spec["cameras"]:
        return b"", camera
    cam = spec["cameras"][0]
    W, H = cam["width"] // 2, cam["height"] // 2
    K = crop_affine(0.0, 0.0, 2.0, 1) @ np.asarray(cam["cam_K"]).reshape(3, 3)
    with r.samples(THUMB_SPP):
        small = r.render_camera({**cam, "cam_K": K.ravel().tolist(), "width": W,
                                 "height": H}, tag=f"{spec['scene_id']}-thumb")
    if camera is not None:
        camera = {**camera, "auto_ev": sensor.meter_ev(small.linear, small.rgb)}
    return thumbnail(small.rgb, half=False), camera


STRATEGIES: dict[str, type[Strategy]] = {s.name: s for s in (WholeFrames, CropWindows,
                                                              CropCameras)}


def strategy_for(cfg: Config) -> Strategy:
    """The strategy `cfg` renders with: render.region as its preset resolves it, `frame`
    when output.frames stores whole frames."""
    region = "frame" if cfg.output.frames else cfg.render.resolved().region
    return STRATEGIES[region](cfg)


def supersampled(r, crop_cam: dict, factor: float, tag: str):
    """A crop camera's frame at S x S; `factor` f > 1: its RGB rendered at n = round(f S)
    through the same view and reduced by area to S x S (each crop pixel averages about f^2
    rendered pixels, as a resampled window's does), its depth and ids from a 1-sample ids
    render at S x S (exact, as at f = 1)."""
    if factor == 1.0:
        return r.render_camera(crop_cam, tag=tag)
    import cv2

    from ..crops.crop import crop_affine
    from . import exr

    S = crop_cam["width"]
    m = max(int(round(factor * S)), S + 1)
    K = crop_affine(0.0, 0.0, float(S), m) @ np.asarray(crop_cam["cam_K"]).reshape(3, 3)
    big = r.render_camera({**crop_cam, "cam_K": K.ravel().tolist(), "width": m, "height": m},
                          tag=tag)
    with r.ids_only():
        ids = r.render_camera(crop_cam, tag=f"{tag}-ids")
    linear = cv2.resize(big.linear, (S, S), interpolation=cv2.INTER_AREA)  # light adds up
    return replace(ids, rgb=exr.srgb(linear), linear=linear, seconds=ids.seconds + big.seconds)


def camera_frames(spec: dict, frames: list, regions: dict | None = None) -> list:
    """The frames as the scene's camera ([sensor] varied, spec["look"]["sensor"]) records
    them, whole, before anything is cropped (appearance/sensor.py); `regions`, the windows
    each camera rendered (None or a camera's None: all of it). Unchanged without a camera
    look. One generator per camera, seeded from the look's seed and the camera index; one
    exposure for the scene, metered on the first frame."""
    camera = look.sensor_of(spec)
    if camera is None or not frames:
        return frames
    cams = {c["index"]: c for c in spec["cameras"]}
    out = []
    for k, fr in enumerate(frames):
        cam = cams[fr.camera_index]
        valid = None
        boxes = (regions or {}).get(fr.camera_index)
        if boxes:
            valid = np.zeros(fr.depth.shape, dtype=bool)
            for x0, y0, x1, y1 in boxes:
                valid[y0:y1, x0:x1] = True
        if k == 0:  # exposed once per scene, from its first camera (whole in every mode)
            camera = {**camera, "auto_ev": sensor.meter_ev(fr.linear, fr.rgb, valid)}
        rng = np.random.default_rng([camera["seed"], cam["index"]])
        out.append(replace(fr, rgb=sensor.apply_frame(fr, cam, camera, rng, valid)))
    return out


def thumbnail(rgb: np.ndarray, half: bool = True) -> bytes:
    """A frame at half size, PNG (what the QA report draws boxes on); `half=False`: `rgb`
    was rendered at half size already."""
    import cv2

    from ..store.images import encode_png

    small = cv2.resize(rgb, (rgb.shape[1] // 2, rgb.shape[0] // 2),
                       interpolation=cv2.INTER_AREA) if half else rgb
    return encode_png(cv2.cvtColor(small, cv2.COLOR_RGB2BGR), level=6)
