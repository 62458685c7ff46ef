"""The scene's one camera: a BOP/OpenCV camera dict (K, R_w2c, t_w2c, size) set on Blender's
camera, and render windows (a box of pixels) set as Blender's border."""

from __future__ import annotations

import numpy as np

from . import convert
from .exr import CLIP_END


class Camera:
    def __init__(self, bpy, scene):
        data = bpy.data.cameras.new("scenegen-camera")
        data.clip_start = 0.01
        data.clip_end = CLIP_END
        self.object = bpy.data.objects.new("scenegen-camera", data)
        scene.collection.objects.link(self.object)
        scene.camera = self.object
        self.scene = scene

    def set(self, cam: dict) -> None:
        """Intrinsics, pose and resolution of a camera dict (scene/cameras.py)."""
        from mathutils import Matrix

        K = np.asarray(cam["cam_K"]).reshape(3, 3)
        settings = convert.opencv_to_blender_intrinsics(K, cam["width"], cam["height"])
        data = self.object.data
        data.sensor_fit = settings["sensor_fit"]
        data.sensor_width = settings["sensor_width"]
        data.sensor_height = settings["sensor_height"]
        data.lens = settings["lens"]
        data.shift_x = settings["shift_x"]
        data.shift_y = settings["shift_y"]
        m = convert.opencv_to_blender_matrix_world(cam["cam_R_w2c"], cam["cam_t_w2c"])
        self.object.matrix_world = Matrix(m.tolist())
        self.scene.render.resolution_x = cam["width"]
        self.scene.render.resolution_y = cam["height"]


def set_window(render, box, W: int, H: int) -> None:
    """Render only `box` (x0, y0, x1, y1 in pixels, y down) of a W x H frame; None: all of it."""
    if box is None:
        render.use_border = False
        return
    # Blender truncates border * size to whole pixels: aim at pixel centres, y up
    x0, y0, x1, y1 = box
    render.use_border, render.use_crop_to_border = True, True
    render.border_min_x, render.border_max_x = (x0 + 0.5) / W, min((x1 + 0.5) / W, 1.0)
    render.border_min_y, render.border_max_y = (H - y1 + 0.5) / H, min((H - y0 + 0.5) / H, 1.0)
