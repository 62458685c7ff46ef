"""Cycles rendering of settled scene specs (Blender 5.0 as the `bpy` module).

One `BlenderRenderer` per process. A scene is built once and rendered from each of its
cameras (persistent data on); between scenes its objects, materials and lights are removed,
while the models' mesh datablocks stay cached for reuse. Each camera gives RGB (uint8, sRGB),
z-depth in metres (float32, 0 where nothing was hit) and per-pixel instance ids (int32,
0 = table or background, k + 1 = object k), read back from a multi-layer EXR: neither depth
nor ids are anti-aliased there (Cycles writes the first sample's hit, not a filtered
average), so masks are exact, and the same at 1 sample as at 32: `ids_only()` renders them
cheaply (1 sample, no denoiser, no bounces, one plain material), which is how the crop-camera
mode (`render.region = "crop_cameras"`) finds its crops before rendering each at S x S.
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config import RenderPreset, RunOptions
from ..logs import quiet_c_output
from ..stopping import blender_loading, deferred
from . import cycles_setup
from .camera import Camera, set_window
from .exr import read_exr, read_exr_normals
from .objects import SceneObjects

log = logging.getLogger(__name__)

PLAIN = "scenegen-ids-only"  # the material of ids_only() renders, kept between scenes


@dataclass
class Frame:
    camera_index: int
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres
    instance: np.ndarray  # (H, W) int32
    seconds: float
    normal: np.ndarray | None = None  # (H, W, 3) float32 world-space shading normals
    linear: np.ndarray | None = None  # (H, W, 3) float32 scene-linear RGB, unclipped (rgb's source)


@dataclass
class RenderStats:
    """What a renderer did since it was made (public: the strategies and the shard read it):
    seconds per step, the shard's stage times; render calls and the pixels they traced, at
    the preset's settings and ids-only."""

    scene_build_s: float = 0.0
    render_s: float = 0.0
    readback_s: float = 0.0
    calls: int = 0
    pixels: int = 0
    id_calls: int = 0
    id_pixels: int = 0
    id_s: float = 0.0

    def stages(self) -> dict[str, float]:
        return {"scene_build": self.scene_build_s, "render": self.render_s,
                "readback": self.readback_s}

    def render_calls(self) -> dict[str, float]:
        return {"calls": self.calls, "pixels": self.pixels, "id_calls": self.id_calls,
                "id_pixels": self.id_pixels, "id_s": self.id_s}


def _bpy():
    blender_loading()  # Blender would print and swallow a Stopped raised under its C code
    with deferred():
        import bpy  # the package's only import of bpy (materials.py imports it once this ran)

    return bpy


def available_devices() -> dict[str, list[str]]:
    """Cycles' compute devices here ({"CUDA": [...], ...}, CPU always), Blender loaded."""
    return cycles_setup.available_devices(_bpy())


class BlenderRenderer:
    """Cycles' device and sampling (cycles_setup.py), the scene's objects, materials, lights
    and world (objects.py), the camera and its render windows (camera.py), and the render
    calls with their read-back (here, with `stats`)."""

    def __init__(self, preset: RenderPreset, run: RunOptions | None = None,
                 normals: bool = False):
        """`run`: this run's threads and where pass files are kept (config.RunOptions);
        `normals`: also read back the world-space shading normal pass (tests, QA)."""
        bpy = _bpy()
        self.bpy = bpy
        run = run or RunOptions()
        self.preset = preset = run.preset(preset)
        self.passes_dir = Path(run.passes_dir) if run.passes_dir else None
        self._tmp = Path(tempfile.mkdtemp(prefix="scenegen-render-"))
        scene = cycles_setup.configure(bpy, preset, run.gpus, normals)
        self.normals = normals
        self.objects = SceneObjects(bpy, scene, preset.crease_angle_deg, keep_material=PLAIN)
        self.camera = Camera(bpy, scene)
        self.scene = scene
        self.stats = RenderStats()
        self._ids_only = False
        self._plain = None  # the ids-only pass's material override, made on first use

    # ---- scene building ------------------------------------------------------------------
    def build(self, spec: dict, mesh_paths: dict[str, str | Path]) -> None:
        """Create the table, objects, materials and lights of a settled spec."""
        self.objects.build(spec, mesh_paths)

    def clear(self) -> None:
        """Remove the current scene's objects, materials and lights (model meshes stay)."""
        self.objects.clear()

    @contextmanager
    def scene_built(self, spec: dict, mesh_paths: dict[str, str | Path]):
        """with renderer.scene_built(spec, paths): render its cameras; removed afterwards."""
        t0 = time.perf_counter()
        self.build(spec, mesh_paths)
        self.stats.scene_build_s += time.perf_counter() - t0
        try:
            yield self
        finally:
            self.clear()

    @contextmanager
    def ids_only(self):
        """Renders inside give exact depth and instance ids (the first sample's hit, as at any
        sample count) and a meaningless RGB: 1 sample, no denoiser, no bounces, Blender's plain
        default material on every object (no node graph to shade). Measured on the demo parts at
        640 x 480: 0.36 s a frame against 24 s at `default`, with byte-identical ids and depth."""
        cy, layer = self.scene.cycles, self.scene.view_layers[0]
        saved = (cy.samples, cy.use_adaptive_sampling, cy.use_denoising, cy.max_bounces)
        if self._plain is None:
            self._plain = self.bpy.data.materials.new(PLAIN)
        cy.samples, cy.use_adaptive_sampling, cy.use_denoising, cy.max_bounces = 1, False, False, 0
        layer.material_override = self._plain
        self._ids_only = True
        try:
            yield self
        finally:
            cy.samples, cy.use_adaptive_sampling, cy.use_denoising, cy.max_bounces = saved
            layer.material_override = None
            self._ids_only = False

    @contextmanager
    def samples(self, spp: int):
        """Renders inside use at most `spp` samples (the thumbnail of a crop-camera scene)."""
        cy = self.scene.cycles
        saved = cy.samples
        cy.samples = min(saved, spp)
        try:
            yield self
        finally:
            cy.samples = saved

    # ---- rendering -----------------------------------------------------------------------
    def set_camera(self, cam: dict) -> None:
        self.camera.set(cam)

    def render_camera(self, cam: dict, tag: str = "frame",
                      regions: list[tuple[int, int, int, int]] | None = None) -> Frame:
        """Render one camera; `regions` (boxes x0, y0, x1, y1 in pixels, y down) renders only
        those windows, one render call each: outside them the frame is 0 (no hit, id 0),
        inside them it holds what a whole frame would (the denoiser sees only the window)."""
        t0 = time.perf_counter()
        self.set_camera(cam)
        W, H = cam["width"], cam["height"]
        if not regions:
            rgb, depth, inst, normal, linear = self._render_window(tag, None, W, H)
        else:
            rgb = np.zeros((H, W, 3), np.uint8)
            depth = np.zeros((H, W), np.float32)
            inst = np.zeros((H, W), np.int32)
            normal = np.zeros((H, W, 3), np.float32) if self.normals else None
            linear = np.zeros((H, W, 3), np.float32)
            for k, box in enumerate(regions):
                x0, y0, x1, y1 = box
                parts = self._render_window(f"{tag}-r{k}", box, W, H)
                for full, part in zip((rgb, depth, inst, normal, linear), parts):
                    if full is not None:
                        full[y0:y1, x0:x1] = part
        return Frame(cam["index"], rgb, depth, inst, time.perf_counter() - t0, normal, linear)

    def _render_window(self, tag: str, box, W: int, H: int):
        r = self.scene.render
        set_window(r, box, W, H)
        path = self._tmp / f"{tag}.exr"
        r.filepath = str(path)
        t0 = time.perf_counter()
        with quiet_c_output(), deferred():  # Blender would swallow a Stopped raised inside
            self.bpy.ops.render.render(write_still=True)
        t1 = time.perf_counter()
        rgb, depth, inst, linear = read_exr(path)
        normal = read_exr_normals(path) if self.normals else None
        pixels = rgb.shape[0] * rgb.shape[1]
        if self._ids_only:
            self.stats.id_calls += 1
            self.stats.id_pixels += pixels
            self.stats.id_s += t1 - t0
        else:
            self.stats.calls += 1
            self.stats.pixels += pixels
        if box is not None and rgb.shape[:2] != (box[3] - box[1], box[2] - box[0]):
            raise RuntimeError(f"render window {box}: Cycles wrote {rgb.shape[1]}x{rgb.shape[0]} "
                               f"pixels, expected {box[2] - box[0]}x{box[3] - box[1]}")
        if self.passes_dir is not None:
            self.passes_dir.mkdir(parents=True, exist_ok=True)
            shutil.copy(path, self.passes_dir / f"{tag}.exr")
        path.unlink(missing_ok=True)
        self.stats.render_s += t1 - t0
        self.stats.readback_s += time.perf_counter() - t1
        return rgb, depth, inst, normal, linear

    def render_scene(self, spec: dict, mesh_paths: dict[str, str | Path],
                     regions: dict[int, list[tuple[int, int, int, int]] | None] | None = None
                     ) -> list[Frame]:
        """Every camera of the scene; `regions` maps a camera index to its render windows."""
        regions = regions or {}
        with self.scene_built(spec, mesh_paths):
            return [self.render_camera(c, tag=f"{spec['scene_id']}-cam{c['index']:02d}",
                                       regions=regions.get(c["index"]))
                    for c in spec["cameras"]]

    def close(self) -> None:
        self.clear()
        if self._plain is not None:
            self.bpy.data.materials.remove(self._plain)
            self._plain = None
        shutil.rmtree(self._tmp, ignore_errors=True)

