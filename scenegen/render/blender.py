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
import math
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..appearance import rig
from ..config import TABLE_HALF_M as TABLE_HALF
from ..config import TABLE_THICKNESS_M as TABLE_THICKNESS
from ..config import RenderPreset, RunOptions
from ..logs import quiet_c_output
from ..stopping import blender_loading, deferred
from . import convert, cycles_setup, lights
from .exr import CLIP_END, read_exr, read_exr_normals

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


class BlenderRenderer:
    def __init__(self, preset: RenderPreset, run: RunOptions | None = None,
                 normals: bool = False):
        """`run`: this run's threads and where pass files are kept (config.RunOptions);
        `normals`: also read back the world-space shading normal pass (tests, QA). The
        scene's fixed settings are cycles_setup.configure's; its world is lights.WorldNodes."""
        bpy = _bpy()
        self.bpy = bpy
        run = run or RunOptions()
        self.preset = preset = run.preset(preset)
        self.passes_dir = Path(run.passes_dir) if run.passes_dir else None
        self._tmp = Path(tempfile.mkdtemp(prefix="scenegen-render-"))
        self._meshes: dict[str, object] = {}
        scene = cycles_setup.configure(bpy, preset, run.gpus, normals)
        self.normals = normals
        self._world = lights.WorldNodes(bpy, scene)
        cam_data = bpy.data.cameras.new("scenegen-camera")
        cam_data.clip_start = 0.01
        cam_data.clip_end = CLIP_END
        self.camera = bpy.data.objects.new("scenegen-camera", cam_data)
        scene.collection.objects.link(self.camera)
        scene.camera = self.camera
        self.scene = scene
        self._scene_objects: list = []
        self.stats = RenderStats()
        self._ids_only = False
        self._plain = None  # the ids-only pass's material override, made on first use

    # ---- scene building ------------------------------------------------------------------
    def _mesh(self, model_id: str, mesh_path: str | Path):
        if model_id not in self._meshes:
            import trimesh

            m = trimesh.load(mesh_path, process=False)
            me = self._mesh_from_arrays(model_id, m.vertices, m.faces)
            # A mesh built with foreach_set has no sharp_face attribute, so Blender shades it
            # smooth everywhere and averages normals across hard edges (a square nut would
            # render as a cushion): split the normals at the crease angle.
            me.set_sharp_from_angle(angle=math.radians(self.preset.crease_angle_deg))
            me.materials.append(None)  # one slot, linked per object to its own material
            self._meshes[model_id] = me
        return self._meshes[model_id]

    def _mesh_from_arrays(self, name: str, vertices: np.ndarray, faces: np.ndarray):
        bpy = self.bpy
        v = np.asarray(vertices, dtype=np.float32)
        f = np.asarray(faces, dtype=np.int32)
        me = bpy.data.meshes.new(name)
        me.vertices.add(len(v))
        me.vertices.foreach_set("co", v.ravel())
        me.loops.add(f.size)
        me.loops.foreach_set("vertex_index", f.ravel())
        me.polygons.add(len(f))
        me.polygons.foreach_set("loop_start", np.arange(0, f.size, 3, dtype=np.int32))
        me.update()
        me.validate()
        return me

    def build(self, spec: dict, mesh_paths: dict[str, str | Path]) -> None:
        """Create the table, objects, materials and lights of a settled spec."""
        from ..appearance.library import library
        from . import materials as node_materials

        bpy = self.bpy
        self.clear()
        lib = library()
        table_mesh = self._mesh_from_arrays("table", *_box(TABLE_HALF, TABLE_THICKNESS))
        table_mesh.shade_flat()
        table = bpy.data.objects.new("table", table_mesh)
        table.pass_index = 0
        table.data.materials.append(node_materials.build(lib.get(spec["table_material_id"]),
                                                         spec["table_jitter"], "table"))
        self._link(table)
        for obj in spec["objects"]:
            self._add(f"obj{obj['instance_index']}", obj["model_id"],
                      mesh_paths[obj["model_id"]], obj, f"mat{obj['instance_index']}")
        for d in spec.get("distractors", []):  # [clutter]: ids after the objects', not cropped
            self._add(f"distractor{d['distractor_index']}", d["key"], mesh_paths[d["key"]], d,
                      f"dmat{d['distractor_index']}")
        self._lights(spec)

    def _add(self, name: str, mesh_key: str, mesh_path, item: dict, material_name: str) -> None:
        """One posed object of the spec (a part or a distractor): its cached mesh, instance id
        `instance_index + 1`, pose and own material."""
        from ..appearance.library import library
        from . import materials as node_materials

        ob = self.bpy.data.objects.new(name, self._mesh(mesh_key, mesh_path))
        ob.pass_index = item["instance_index"] + 1
        ob.rotation_mode = "QUATERNION"
        ob.rotation_quaternion = item["pose"]["q"]
        ob.location = item["pose"]["t"]
        mat = node_materials.build(library().get(item["material_id"]), item["material_jitter"],
                                   material_name)
        ob.material_slots[0].link = "OBJECT"
        ob.material_slots[0].material = mat
        self._link(ob)

    def _lights(self, spec: dict) -> None:
        """The scene's rig (appearance/rig.py): every light, then the world."""
        r = rig.rig_of(spec)
        for k, lt in enumerate(r.lights):
            self._link(lights.light_object(self.bpy, k, lt))
        self._world.set(r.world)

    def _link(self, ob) -> None:
        self.scene.collection.objects.link(ob)
        self._scene_objects.append(ob)

    def clear(self) -> None:
        """Remove the current scene's objects, materials and lights (model meshes stay)."""
        bpy = self.bpy
        for ob in self._scene_objects:
            data = ob.data
            bpy.data.objects.remove(ob, do_unlink=True)
            if isinstance(data, bpy.types.Light):
                bpy.data.lights.remove(data)
            elif isinstance(data, bpy.types.Mesh) and data.name.startswith("table"):
                bpy.data.meshes.remove(data)
        self._scene_objects = []
        for mat in list(bpy.data.materials):
            if mat.name != PLAIN:
                bpy.data.materials.remove(mat)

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
        K = np.asarray(cam["cam_K"]).reshape(3, 3)
        settings = convert.opencv_to_blender_intrinsics(K, cam["width"], cam["height"])
        data = self.camera.data
        data.sensor_fit = settings["sensor_fit"]
        data.sensor_width = settings["sensor_width"]
        data.sensor_height = settings["sensor_height"]
        data.lens = settings["lens"]
        data.shift_x = settings["shift_x"]
        data.shift_y = settings["shift_y"]
        m = convert.opencv_to_blender_matrix_world(cam["cam_R_w2c"], cam["cam_t_w2c"])
        from mathutils import Matrix

        self.camera.matrix_world = Matrix(m.tolist())
        self.scene.render.resolution_x = cam["width"]
        self.scene.render.resolution_y = cam["height"]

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
        if box is None:
            r.use_border = False
        else:
            # Blender truncates border * size to whole pixels: aim at pixel centres, y up
            x0, y0, x1, y1 = box
            r.use_border, r.use_crop_to_border = True, True
            r.border_min_x, r.border_max_x = (x0 + 0.5) / W, min((x1 + 0.5) / W, 1.0)
            r.border_min_y, r.border_max_y = (H - y1 + 0.5) / H, min((H - y0 + 0.5) / H, 1.0)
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


def _box(half: float, thickness: float) -> tuple[np.ndarray, np.ndarray]:
    """The table slab: top face at z = 0."""
    x = np.array([-half, half])
    z = np.array([-thickness, 0.0])
    v = np.array([[x[i & 1], x[(i >> 1) & 1], z[(i >> 2) & 1]] for i in range(8)])
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    f = []
    for a, b, c, d in quads:
        f += [(a, b, c), (a, c, d)]
    return v, np.array(f)
