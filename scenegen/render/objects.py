"""A settled scene's objects in Blender: the table, the parts and distractors with their own
materials, and the rig's lights and world. Model meshes are cached between scenes; everything
else is removed by `clear()`."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..appearance import rig
from ..config import TABLE_HALF_M as TABLE_HALF
from ..config import TABLE_THICKNESS_M as TABLE_THICKNESS
from . import lights


class SceneObjects:
    def __init__(self, bpy, scene, crease_angle_deg: float, keep_material: str):
        """`keep_material`: the one material `clear()` leaves (the ids-only override)."""
        self.bpy = bpy
        self.scene = scene
        self.crease_angle_deg = crease_angle_deg
        self.keep_material = keep_material
        self.world = lights.WorldNodes(bpy, scene)
        self._meshes: dict[str, object] = {}
        self._objects: list = []

    def build(self, spec: dict, mesh_paths: dict[str, str | Path]) -> None:
        """Create the table, objects, materials and lights of a settled spec."""
        from ..appearance.library import library
        from . import materials as node_materials

        self.clear()
        table_mesh = mesh_from_arrays(self.bpy, "table", *_box(TABLE_HALF, TABLE_THICKNESS))
        table_mesh.shade_flat()
        table = self.bpy.data.objects.new("table", table_mesh)
        table.pass_index = 0
        table.data.materials.append(node_materials.build(
            library().get(spec["table_material_id"]), spec["table_jitter"], "table"))
        self._link(table)
        for obj in spec["objects"]:
            self._add(f"obj{obj['instance_index']}", obj["model_id"],
                      mesh_paths[obj["model_id"]], obj, f"mat{obj['instance_index']}")
        for d in spec.get("distractors", []):  # [clutter]: ids after the objects', not cropped
            self._add(f"distractor{d['distractor_index']}", d["key"], mesh_paths[d["key"]], d,
                      f"dmat{d['distractor_index']}")
        self._lights(spec)

    def clear(self) -> None:
        """Remove the current scene's objects, materials and lights (model meshes stay)."""
        bpy = self.bpy
        for ob in self._objects:
            data = ob.data
            bpy.data.objects.remove(ob, do_unlink=True)
            if isinstance(data, bpy.types.Light):
                bpy.data.lights.remove(data)
            elif isinstance(data, bpy.types.Mesh) and data.name.startswith("table"):
                bpy.data.meshes.remove(data)
        self._objects = []
        for mat in list(bpy.data.materials):
            if mat.name != self.keep_material:
                bpy.data.materials.remove(mat)

    def _mesh(self, model_id: str, mesh_path: str | Path):
        if model_id not in self._meshes:
            import trimesh

            m = trimesh.load(mesh_path, process=False)
            me = mesh_from_arrays(self.bpy, model_id, m.vertices, m.faces)
            # A mesh built with foreach_set has no sharp_face attribute, so Blender shades it
            # smooth everywhere and averages normals across hard edges (a square nut would
            # render as a cushion): split the normals at the crease angle.
            me.set_sharp_from_angle(angle=math.radians(self.crease_angle_deg))
            me.materials.append(None)  # one slot, linked per object to its own material
            self._meshes[model_id] = me
        return self._meshes[model_id]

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
        self.world.set(r.world)

    def _link(self, ob) -> None:
        self.scene.collection.objects.link(ob)
        self._objects.append(ob)


def mesh_from_arrays(bpy, name: str, vertices: np.ndarray, faces: np.ndarray):
    """A Blender mesh of triangles (vertices (n, 3), faces (m, 3) indices)."""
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
