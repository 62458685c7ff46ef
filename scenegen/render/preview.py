"""`scenegen materials preview`: a sheet of every library material, labelled, to look at.

Table woods and surfaces are shown as flat 0.3 m tiles seen from above at about the scale
the scene cameras see the table (so grain, rings and boards can be judged); object materials
and the varied look's finishes on a sphere and a hex bolt, side by side.
"""

from __future__ import annotations

import errno
import math
import tempfile
from pathlib import Path

import cv2
import numpy as np
import trimesh

from .. import catalog
from ..appearance import library
from ..config import CatalogConfig, RenderPreset
from ..scene import cameras

TILE_M = 0.3  # a table-wood swatch
CELL_M = 0.1  # table space per object material
LABEL_H = 16


def _overhead(cols: int, rows: int, cell_m: float, px: int) -> tuple[dict, int, int]:
    W, H = cols * px, rows * px
    h = 4.0
    hfov = math.degrees(2 * math.atan(cols * cell_m / 2 / h))
    R, t = cameras.overhead(np.array([0.0, 0.0, h]), 0.0)
    return cameras.camera_record(0, "overhead", cameras.intrinsics(W, H, hfov), R, t, W, H), W, H


def _render(objs: list, meshes: dict, cam: dict, table: str, spp: int) -> np.ndarray:
    from .blender import BlenderRenderer

    spec = {"scene_id": "materials-preview", "objects": objs, "table_material_id": table,
            "table_jitter": {}, "light": {"position": [0.4, -0.4, 2.5], "power_w": 450.0,
                                          "ambient_strength": 0.15},
            "cameras": [cam]}
    preset = RenderPreset(width=cam["width"], height=cam["height"], spp=spp,
                          adaptive_threshold=0.0, denoise=False, max_bounces=4, light_tree=True)
    r = BlenderRenderer(preset)
    try:
        return r.render_scene(spec, meshes)[0].rgb
    finally:
        r.close()


def _labelled(img: np.ndarray, cols: int, rows: int, px: int, names: list[str]) -> np.ndarray:
    bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    out = np.full((rows * (px + LABEL_H), cols * px, 3), 255, np.uint8)
    for rr in range(rows):
        out[rr * (px + LABEL_H):rr * (px + LABEL_H) + px] = bgr[rr * px:(rr + 1) * px]
    for i, name in enumerate(names):
        x, y = (i % cols) * px, (i // cols) * (px + LABEL_H) + px + 12
        cv2.putText(out, name[: px // 7], (x + 2, y), cv2.FONT_HERSHEY_PLAIN, 0.8, (0, 0, 0), 1,
                    cv2.LINE_AA)
    return out


def _write(out: str | Path, sheet: np.ndarray) -> Path:
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), sheet):
        raise OSError(errno.EACCES, "could not be written", str(out))
    return out


def _pad(img: np.ndarray, width: int) -> np.ndarray:
    return np.pad(img, ((0, 0), (0, width - img.shape[1]), (0, 0)), constant_values=255)


IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".webp", ".tif", ".tiff", ".bmp")


def check_preview_args(out: str | Path, size: int, spp: int) -> None:
    """UsageError before any render: an image name OpenCV writes, a size and samples in
    range (the CLI checks that the folder can be written)."""
    from ..errors import UsageError

    out = Path(out)
    if out.suffix.lower() not in IMAGE_SUFFIXES:
        raise UsageError(f"--out {out}: the sheet is an image; end the name in "
                         f"{', '.join(IMAGE_SUFFIXES)}")
    if not 8 <= size <= 1024:
        raise UsageError(f"--size {size}: a swatch is 8 to 1024 pixels")
    if not 1 <= spp <= 4096:
        raise UsageError(f"--spp {spp}: 1 to 4096 samples per pixel")


def preview_sheet(out: str | Path, size: int = 96, spp: int = 8) -> Path:
    """Every material of the library: table woods and surfaces as tiles, object materials
    and finishes on a sphere and a bolt each; one labelled block per list."""
    check_preview_args(out, size, spp)
    lib = library.library()
    tmp = Path(tempfile.mkdtemp(prefix="scenegen-preview-"))
    trimesh.creation.box((TILE_M * 0.98, TILE_M * 0.98, 0.01)).export(tmp / "tile.ply")
    trimesh.creation.icosphere(subdivisions=3, radius=0.022).export(tmp / "sphere.ply")
    bolt, _, _ = catalog.normalise(trimesh.load(catalog.DEMO_DIR / "hex_bolt.ply"),
                                   CatalogConfig(target_diagonal_m=0.06))
    bolt.export(tmp / "bolt.ply")
    blocks = [_tiles(lib.woods, "wood_", tmp, max(size, 160), spp),
              _tiles(lib.surfaces, "surface_", tmp, max(size, 160), spp),
              _swatches(lib.objects, "", tmp, bolt, size, spp),
              _swatches(lib.finishes, "finish_", tmp, bolt, size, spp)]
    width = max(b.shape[1] for b in blocks)
    gap = np.full((8, width, 3), 255, np.uint8)
    sheet = np.vstack([x for b in blocks for x in (_pad(b, width), gap)][:-1])
    return _write(out, sheet)


def _tiles(entries, prefix: str, tmp: Path, px: int, spp: int) -> np.ndarray:
    """Table materials as flat tiles seen from above, labelled."""
    cols = 9
    rows = math.ceil(len(entries) / cols)
    tiles = []
    for i, e in enumerate(entries):
        cx = (i % cols - (cols - 1) / 2) * TILE_M
        cy = ((rows - 1) / 2 - i // cols) * TILE_M
        tiles.append({"instance_index": i, "model_id": "tile", "material_id": e["id"],
                      "material_jitter": {"seed": 0}, "pose": {"t": [cx, cy, 0.005],
                                                                "q": [1.0, 0, 0, 0]}})
    cam, _, _ = _overhead(cols, rows, TILE_M, px)
    return _labelled(_render(tiles, {"tile": tmp / "tile.ply"}, cam, "plastic_pvc_grey", spp),
                     cols, rows, px, [e["id"].removeprefix(prefix) for e in entries])


def _swatches(entries, prefix: str, tmp: Path, bolt, size: int, spp: int) -> np.ndarray:
    """Object materials on a sphere and a lying bolt each, labelled."""
    ocols = 11
    orows = math.ceil(len(entries) / ocols)
    lying = [math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0]  # bolt axis along -Y
    objs = []
    for i, e in enumerate(entries):
        cx = (i % ocols - (ocols - 1) / 2) * CELL_M
        cy = ((orows - 1) / 2 - i // ocols) * CELL_M
        objs.append({"instance_index": 2 * i, "model_id": "sphere", "material_id": e["id"],
                     "material_jitter": {}, "pose": {"t": [cx - 0.025, cy, 0.022],
                                                     "q": [1.0, 0, 0, 0]}})
        objs.append({"instance_index": 2 * i + 1, "model_id": "bolt", "material_id": e["id"],
                     "material_jitter": {},
                     "pose": {"t": [cx + 0.025, cy, float(bolt.extents[1] / 2)], "q": lying}})
    ocam, _, _ = _overhead(ocols, orows, CELL_M, size)
    return _labelled(_render(objs, {"sphere": tmp / "sphere.ply", "bolt": tmp / "bolt.ply"},
                             ocam, "plastic_pvc_grey", spp),
                     ocols, orows, size, [e["id"].removeprefix(prefix) for e in entries])


def _lying_part(src: Path, dst: Path) -> Path:
    """The part at `src` normalised to a 7 cm diagonal, a tall one laid on its side, its
    lowest point on z = 0, written to `dst`."""
    mesh, _, _ = catalog.normalise(trimesh.load(src, process=False),
                                   CatalogConfig(target_diagonal_m=0.07))
    ext = mesh.extents
    if ext[2] > max(ext[0], ext[1]):  # lay a tall part down on its side
        mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [1, 0, 0]))
    mesh.apply_translation([0.0, 0.0, -mesh.bounds[0][2]])
    mesh.export(dst)
    return dst


def families_sheet(out: str | Path, size: int = 176, spp: int = 8, seed: int = 0,
                   cols: int = 10) -> Path:
    """`scenegen models preview`: one generated part of every family (`models generate`,
    part i of --seed is family i), lying on a grey table seen from 45 degrees, labelled
    with its family, variant and symmetry orders (X, Y, Z; 0 = round)."""
    import json

    from ..catalog import generate
    from .blender import BlenderRenderer

    check_preview_args(out, size, spp)
    tmp = Path(tempfile.mkdtemp(prefix="scenegen-families-"))
    names = list(generate.FAMILIES)
    labels = json.loads(generate.generate(len(names), seed, tmp / "parts", formats=("ply",),
                                          progress=False).read_text())["models"]
    W = H = size
    eye = np.array([0.09, -0.09, 0.11])
    R, t = cameras.look_at(eye, np.array([0.0, 0.0, 0.012]))
    cam = cameras.camera_record(0, "oblique", cameras.intrinsics(W, H, 40.0), R, t, W, H)
    preset = RenderPreset(width=W, height=H, spp=spp, adaptive_threshold=0.0, denoise=False,
                          max_bounces=4, light_tree=True)
    tiles, captions = [], []
    r = BlenderRenderer(preset)
    try:
        for name, lab in sorted(labels.items()):
            path = _lying_part(tmp / "parts" / name, tmp / f"{name}.ply")
            spec = {"scene_id": "families-preview", "table_material_id": "plastic_pvc_grey",
                    "table_jitter": {}, "cameras": [cam],
                    "light": {"position": [0.3, -0.5, 1.2], "power_w": 150.0,
                              "ambient_strength": 0.3},
                    "objects": [{"instance_index": 0, "model_id": name,
                                 "material_id": "metal_steel", "material_jitter": {},
                                 "pose": {"t": [0.0, 0.0, 0.0], "q": [1.0, 0, 0, 0]}}]}
            tiles.append(r.render_scene(spec, {name: path})[0].rgb)
            orders = ",".join(str(o) for o in lab["sym_orders"])
            captions.append(f"{lab['family']} {orders}")
    finally:
        r.close()
    return _write(out, _tiled(tiles, captions, cols, W, H))


def _tiled(tiles: list, captions: list[str], cols: int, W: int, H: int) -> np.ndarray:
    """W x H tiles in rows of `cols` on white, each labelled with its caption."""
    rows = math.ceil(len(tiles) / cols)
    grid = np.full((rows * H, cols * W, 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        grid[(i // cols) * H:(i // cols + 1) * H, (i % cols) * W:(i % cols + 1) * W] = tile
    return _labelled(grid, cols, rows, W, captions)
