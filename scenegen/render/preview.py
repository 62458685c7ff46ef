"""`scenegen materials preview`: one image with a swatch of every library material, each on a
sphere and a hex bolt, labelled, so a person can look at the library."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import cv2
import numpy as np
import trimesh

from .. import catalog
from ..config import CatalogConfig, RenderPreset
from ..scene import cameras
from . import library

CELL_M = 0.1  # table space per material


def preview_sheet(out: str | Path, size: int = 96, spp: int = 8) -> Path:
    from .blender import BlenderRenderer

    lib = library.library()
    entries = list(lib.objects) + list(lib.woods)
    cols = 11
    rows = math.ceil(len(entries) / cols)
    tmp = Path(tempfile.mkdtemp(prefix="scenegen-preview-"))
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.022)
    sphere.export(tmp / "sphere.ply")
    bolt, _, _ = catalog.normalise(trimesh.load(catalog.DEMO_DIR / "hex_bolt.ply"),
                                   CatalogConfig(target_diagonal_m=0.06))
    bolt.export(tmp / "bolt.ply")
    lying = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]  # bolt axis along -Y
    objs = []
    for i, e in enumerate(entries):
        cx = (i % cols - (cols - 1) / 2) * CELL_M
        cy = ((rows - 1) / 2 - i // cols) * CELL_M
        jit = {}
        objs.append({"instance_index": 2 * i, "model_id": "sphere", "material_id": e["id"],
                     "material_jitter": jit, "pose": {"t": [cx - 0.025, cy, 0.022],
                                                       "q": [1.0, 0, 0, 0]}})
        objs.append({"instance_index": 2 * i + 1, "model_id": "bolt", "material_id": e["id"],
                     "material_jitter": jit,
                     "pose": {"t": [cx + 0.025, cy, float(bolt.extents[1] / 2)], "q": lying}})
    W, H = cols * size, rows * size
    h = 2.5
    hfov = math.degrees(2 * math.atan(cols * CELL_M / 2 / h))
    R, t = cameras.overhead(np.array([0.0, 0.0, h]), 0.0)
    K = cameras.intrinsics(W, H, hfov)
    cam = cameras.camera_record(0, "overhead", K, R, t, W, H)
    spec = {"scene_id": "materials-preview", "objects": objs,
            "table_material_id": "wood_maple_natural", "table_jitter": {},
            "light": {"position": [0.3, -0.3, 1.2], "power_w": 120.0, "ambient_strength": 0.25},
            "cameras": [cam]}
    preset = RenderPreset(width=W, height=H, spp=spp, adaptive_threshold=0.0,
                          denoise=False, max_bounces=4)
    r = BlenderRenderer(preset)
    try:
        frame = r.render_scene(spec, {"sphere": tmp / "sphere.ply", "bolt": tmp / "bolt.ply"})[0]
    finally:
        r.close()
    img = cv2.cvtColor(frame.rgb, cv2.COLOR_RGB2BGR)
    label_h = 14
    sheet = np.full((H + rows * label_h, W, 3), 255, np.uint8)
    for rr in range(rows):
        sheet[rr * (size + label_h):rr * (size + label_h) + size] = img[rr * size:(rr + 1) * size]
    for i, e in enumerate(entries):
        x = (i % cols) * size
        y = (i // cols) * (size + label_h) + size + 10
        cv2.putText(sheet, e["id"].replace("wood_", "w:").replace("metal_", "m:")[:16], (x + 2, y),
                    cv2.FONT_HERSHEY_PLAIN, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(out), sheet)
    return out
