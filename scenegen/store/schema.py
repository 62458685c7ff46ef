"""The shard schema: defined once here, documented from here (docs/SCHEMA.md), versioned.

Types are written as strings (`int64`, `float32`, `string`, `binary`, `list<float64>[9]`, ...)
so the package can describe its output without pyarrow; `parquet.py` turns them into Arrow
types. Never rename a column: add new ones.
"""

from __future__ import annotations

# 4: the scenes table's `rig` (every light rendered, and the world); `light_position` and
# `light_power_w` null where the rig is not the paper's one point light. 3: depth views as
# SGA1 too (the reader needs no PNG decoder), obj_id, BOP boxes and px_count_all (the whole
# silhouette), optional whole frames; 2: crops as SGA1 arrays (store/images.py); 1: PNG.
# Every older version is still read (tests/data/schema3: a shard written by schema 3's main).
SCHEMA_VERSION = "4"

CROP_COLUMNS: list[tuple[str, str, str]] = [
    ("sample_id", "string", "unique id: <scene_id>-c<camera>-i<instance>"),
    ("scene_id", "string", "s<seed>-<scene index, 6 digits>"),
    ("scene_index", "int64", "index of the scene in the dataset"),
    ("dataset_seed", "int64", "dataset seed"),
    ("camera_index", "int32", "camera within the scene (oblique first, then overhead)"),
    ("camera_kind", "string", "oblique | overhead"),
    ("instance_index", "int32", "object within the scene; instance id in the frame = this + 1"),
    ("model_id", "string", "catalog model id (models.parquet, models/<model_id>.ply)"),
    ("obj_id", "int32", "the model's BOP object id: given at its first ingest, never changed or "
                        "reused (models.parquet, models_info.json)"),
    ("image_size", "list<int32>[2]", "frame width, height in pixels"),
    ("cam_K", "list<float64>[9]", "frame intrinsics, row-major; pixel centres at integers"),
    ("crop_box", "list<float64>[4]", "x0, y0, x1, y1 of the square crop in frame pixels"),
    ("crop_K", "list<float64>[9]", "crop intrinsics, row-major (project with this into the crop)"),
    ("crop_size", "int32", "S: crops are S x S"),
    ("rgb", "binary", "SGA1 uint8 S x S x 3 RGB, Up filtered (schema 1: PNG)"),
    ("mask_visib", "binary", "SGA1 packed bits S x S: visible pixels of this instance "
                             "(schema 1: PNG 0 / 255)"),
    ("depth", "binary", "SGA1 uint16 S x S: z-depth, mm = value * depth_scale_mm; 0 = no hit "
                        "(schema 1: 16-bit PNG)"),
    ("depth_scale_mm", "float64", "BOP depth scale"),
    ("cam_R_m2c", "list<float64>[9]", "model-to-camera rotation, row-major, OpenCV camera"),
    ("cam_t_m2c", "list<float64>[3]", "model-to-camera translation, metres"),
    ("quat_m2c", "list<float64>[4]", "cam_R_m2c as a quaternion w, x, y, z"),
    ("quat_allo", "list<float64>[4]", "allocentric rotation (ray to the object onto the axis)"),
    ("cam_R_w2c", "list<float64>[9]", "world-to-camera rotation, row-major"),
    ("cam_t_w2c", "list<float64>[3]", "world-to-camera translation, metres"),
    ("bbox_obj", "list<int32>[4]", "x, y, w, h of the whole silhouette, not clipped to the "
                                   "frame, w = x_max - x_min (BOP)"),
    ("bbox_visib", "list<int32>[4]", "x, y, w, h of the visible mask, w = x_max - x_min (BOP)"),
    ("px_count_all", "int64", "pixels of the whole silhouette, its part outside the frame "
                              "included (BOP)"),
    ("px_count_visib", "int64", "visible pixels"),
    ("visib_fract", "float64", "px_count_visib / px_count_all"),
    ("view_80", "int32", "nearest of the 80 views (symmetry-aware, allocentric)"),
    ("view_168", "int32", "nearest of the 168 views"),
    ("view_dist_80", "list<float32>[80]", "symmetry-aware d_rot to each of the 80 views, degrees"),
    ("view_dist_168", "list<float32>[168]", "the same for the 168 views"),
    ("sym_orders", "list<int32>[3]", "symmetry orders about model X, Y, Z; 0 = infinite"),
    ("sym_source", "string", "where the orders came from: label (by hand) or estimated (geometry)"),
    ("material_id", "string", "object material (materials/object_materials.json)"),
    ("table_material_id", "string", "table material (materials/table_woods.json)"),
]

SCENE_COLUMNS: list[tuple[str, str, str]] = [
    ("scene_id", "string", "s<seed>-<index>"),
    ("scene_index", "int64", "index of the scene"),
    ("status", "string", "ok | failed"),
    ("reason", "string", "why it failed, empty when ok"),
    ("spec", "string", "the full settled scene spec, JSON; with a varied look also `look` (every "
                       "factor's draws) and `distractors` (shapes, poses, instance ids)"),
    ("physics", "string", "physics statistics, JSON: restarts, steps, sim_time_s, wall_s, ..."),
    ("n_objects", "int32", "objects on the table after settling"),
    ("model_ids", "list<string>", "model per instance"),
    ("material_ids", "list<string>", "material per instance"),
    ("table_material_id", "string", "table material"),
    ("light_position", "list<float64>[3]", "the paper's point light, world, metres; null "
                                           "under another rig (see `rig`)"),
    ("light_power_w", "float64", "the paper's point light, watts; null under another rig"),
    ("rig", "string", "every light rendered and the world, JSON (appearance/rig.py): lights "
                      "[{kind, position, power_w, color, temperature_k, target, radius_m | "
                      "size_m | cone_deg | angle_deg}], world {kind: plain | gradient, "
                      "strength, color, ...}; schema 4"),
    ("camera_kind", "list<string>", "per camera"),
    ("cam_K", "list<list<float64>>", "per camera, 9 values row-major"),
    ("cam_R_w2c", "list<list<float64>>", "per camera, 9 values row-major"),
    ("cam_t_w2c", "list<list<float64>>", "per camera, 3 values"),
    ("samples", "int32", "crop rows written for this scene"),
    ("skipped", "int32", "object views skipped (below min visibility or pixel count)"),
    ("render_s", "float64", "wall seconds rendering"),
    ("crop_s", "float64", "wall seconds cropping and labelling"),
    ("thumbnail", "binary", "PNG, 8-bit BGR: camera 0's frame at half size (for the QA report)"),
]

FRAME_COLUMNS: list[tuple[str, str, str]] = [
    ("scene_id", "string", "s<seed>-<index>"),
    ("scene_index", "int64", "index of the scene"),
    ("camera_index", "int32", "camera within the scene (the scene spec's cameras)"),
    ("camera_kind", "string", "oblique | overhead"),
    ("width", "int32", "frame width, pixels"),
    ("height", "int32", "frame height, pixels"),
    ("cam_K", "list<float64>[9]", "intrinsics, row-major"),
    ("cam_R_w2c", "list<float64>[9]", "world-to-camera rotation, row-major"),
    ("cam_t_w2c", "list<float64>[3]", "world-to-camera translation, metres"),
    ("rgb", "binary", "SGA1 uint8 H x W x 3 RGB, Up filtered: the whole rendered frame"),
    ("depth", "binary", "SGA1 uint16 H x W: z-depth, mm = value * depth_scale_mm; 0 = no hit"),
    ("depth_scale_mm", "float64", "BOP depth scale"),
    ("instance", "binary", "SGA1 uint16 H x W, unfiltered: instance_index + 1 per pixel, 0 = "
                           "table or nothing (exact, not anti-aliased)"),
]

DEPTH_VIEW_COLUMNS: list[tuple[str, str, str]] = [
    ("model_id", "string", "catalog model id"),
    ("n_views", "int32", "80 or 168"),
    ("view_index", "int32", "index into views.parquet for this n_views; one row per direction "
                            "(view_index % 4 == 0, roll 0): view i + k is its image turned by "
                            "np.rot90(depth, -k), k = 1..3 (files of every view: before "
                            "views_key v2)"),
    ("depth", "binary", "SGA1 uint16 S x S, Up-filtered (unfiltered before views_key v2): "
                        "normalised depth * 65535 (see crops/depth_views.py; schemas 1-2: "
                        "16-bit PNG)"),
    ("depth_min_m", "float64", "metric depth of the nearest hit"),
    ("depth_max_m", "float64", "metric depth of the farthest hit"),
    ("distance_m", "float64", "camera distance from the model origin"),
    ("focal_px", "float64", "focal length of the depth view camera, pixels"),
]


# Crop columns an older schema's shard lacks, and the value the reader gives them there
# (`ds[i]`, `ds.batch`, `ds.iter`): a new crop column is its line in CROP_COLUMNS, its value
# in crops/rows.py, and its entry here.
ABSENT: dict[str, tuple[str, object]] = {  # column -> (the schema that added it, its value)
    "obj_id": ("3", -1),
    "bbox_obj": ("3", [-1, -1, -1, -1]),
    "bbox_visib": ("3", [-1, -1, -1, -1]),
    "px_count_all": ("3", -1),
}

# output.object_coords = true: per-crop object-coordinate and normal maps (what GDR-Net and
# ZebraPose train on), after every other column; SGA1 in both image layouts (16-bit, three
# channels: no PNG viewer shows them as pictures anyway). The reader decodes them to
# `xyz` (metres, NaN where no hit) and `normals` (unit, 0 where no hit).
COORD_COLUMNS: list[tuple[str, str, str]] = [
    ("xyz", "binary", "SGA1 uint16 (S, S, 3): the model-frame point of the visible surface "
                      "at each crop pixel centre, metres = xyz_lo_m + (value - 1) * "
                      "xyz_step_m; 0 = no hit (output.object_coords)"),
    ("xyz_lo_m", "list<float64>[3]", "the model's bounding box minimum, model frame (xyz)"),
    ("xyz_step_m", "float64", "metres per xyz step: the box's longest side / 65534"),
    ("normals", "binary", "SGA1 uint16 (S, S, 3): the model-frame outward unit normal of the "
                          "triangle hit there, n = (value - 1) / 32767 - 1; 0 = no hit"),
]
COORD_NAMES = tuple(n for n, _, _ in COORD_COLUMNS)

# Columns that hold encoded images; every other crop column is a label the reader passes on.
IMAGE_COLUMNS = ("rgb", "mask_visib", "depth")
LABEL_FIELDS = tuple(n for n, _, _ in CROP_COLUMNS if n not in IMAGE_COLUMNS)

# output.images = "png": the image columns as the Hugging Face `datasets` Image feature
# stores them (struct<bytes: binary, path: string>, path null), each a PNG
PNG_IMAGES = {
    "rgb": "Image: PNG, 8-bit RGB, S x S",
    "mask_visib": "Image: PNG, 8-bit, 0 / 255: visible pixels of this instance",
    "depth": "Image: PNG, 16-bit: z-depth, mm = value * depth_scale_mm; 0 = no hit",
}


PNG_FRAMES = {
    "rgb": "Image: PNG, 8-bit RGB, H x W: the whole rendered frame",
    "depth": "Image: PNG, 16-bit: z-depth, mm = value * depth_scale_mm; 0 = no hit",
    "instance": "Image: PNG, 16-bit: instance_index + 1 per pixel, 0 = table or nothing",
}
PNG_DEPTH_VIEWS = {"depth": "Image: PNG, 16-bit: normalised depth, value / 65535; 0 = no hit"}


def frame_columns(images: str = "sga1") -> list[tuple[str, str, str]]:
    """The frames table's columns for `output.images` ("sga1" or "png")."""
    return _as_images(FRAME_COLUMNS, PNG_FRAMES, images)


def depth_view_columns(images: str = "sga1") -> list[tuple[str, str, str]]:
    """The depth views' columns for `output.images` ("sga1" or "png")."""
    return _as_images(DEPTH_VIEW_COLUMNS, PNG_DEPTH_VIEWS, images)


def crop_columns(images: str = "sga1", coords: bool = False) -> list[tuple[str, str, str]]:
    """The crop table's columns for `output.images` ("sga1" or "png"), with
    `output.object_coords`'s maps at the end where `coords`."""
    return _as_images(CROP_COLUMNS, PNG_IMAGES, images) + (COORD_COLUMNS if coords else [])


def shard_columns(kind: str, images: str = "sga1", coords: bool = False
                  ) -> list[tuple[str, str, str]]:
    """The one rule for a shard file's columns, which the writer writes, the reader and
    `finalize` check: `kind` "crops", "scenes" or "frames", for `output.images` and
    `output.object_coords` (`coords`: the crops' coordinate maps)."""
    if kind == "crops":
        return crop_columns(images, coords)
    if kind == "frames":
        return frame_columns(images)
    if kind == "scenes":
        return SCENE_COLUMNS
    raise ValueError(f"{kind!r}: a shard file is crops, scenes or frames")


def shard_column_names(kind: str, coords: bool = False, version: str = SCHEMA_VERSION
                       ) -> list[str]:
    """The column names a shard file of `kind` written at schema `version` has (a crops
    file of an older schema lacks the ABSENT columns added after it)."""
    names = [n for n, _, _ in shard_columns(kind, "sga1", coords)]
    if kind != "crops":
        return names
    return [n for n in names if int(ABSENT.get(n, ("0",))[0]) <= int(version)]


def layout_of(config: dict) -> tuple[str, bool]:
    """(output.images, output.object_coords) of a config as plan.json and the manifest
    hold it (the defaults where an older config lacks them)."""
    out = (config or {}).get("output", {})
    return out.get("images", "sga1"), bool(out.get("object_coords", False))


def _as_images(columns: list, png: dict[str, str], images: str) -> list[tuple[str, str, str]]:
    """`columns` as written for `output.images`: under "png", those `png` names as Image
    cells with its descriptions."""
    if images == "sga1":
        return columns
    return [(n, "image", png[n]) if n in png else (n, t, d) for n, t, d in columns]


def hf_features(columns: list[tuple[str, str, str]]) -> dict:
    """The Hugging Face `datasets` features of a table (the "huggingface" schema metadata
    `datasets` reads): Image for the image columns, Value and Sequence for the rest."""

    def feature(t: str) -> dict:
        if t == "image":
            return {"_type": "Image"}
        if t.startswith("list<"):
            inner = t[5:t.rindex(">")]
            length = int(t[t.rindex("[") + 1:-1]) if t.endswith("]") else -1
            return {"_type": "Sequence", "feature": feature(inner), "length": length}
        return {"_type": "Value", "dtype": {"float32": "float32", "float64": "float64",
                                            "int32": "int32", "int64": "int64",
                                            "string": "string", "binary": "binary",
                                            "bool": "bool"}[t]}

    return {"info": {"features": {n: feature(t) for n, t, _ in columns}}}


def _cell(text: str) -> str:
    """A table cell's text: a bare `|` would end the cell (GitHub's tables take `\\|`)."""
    return text.replace("|", "\\|")


def schema_markdown() -> str:
    out = []
    for title, cols in (("crops/shard-NNNNN.parquet", CROP_COLUMNS),
                        ("scenes/shard-NNNNN.parquet", SCENE_COLUMNS),
                        ("frames/shard-NNNNN.parquet (output.frames = true)", FRAME_COLUMNS),
                        ("depth_views/<model_id>.parquet", DEPTH_VIEW_COLUMNS)):
        out += [f"### `{title}`", "", "| column | type | meaning |", "|---|---|---|"]
        out += [f"| `{n}` | `{t}` | {_cell(d)} |" for n, t, d in cols]
        out.append("")
    out += ["### `crops/shard-NNNNN.parquet` with output.object_coords = true", "",
            "These columns after every other (in either image layout):", "",
            "| column | type | meaning |", "|---|---|---|"]
    out += [f"| `{n}` | `{t}` | {_cell(d)} |" for n, t, d in COORD_COLUMNS]
    out.append("")
    out += ["### `crops/shard-NNNNN.parquet` with output.images = png", "",
            "The image columns as the Hugging Face `datasets` Image feature stores them, "
            "`struct<bytes: binary, path: string>` (`path` null), and the file's "
            "`huggingface` schema metadata naming every column's feature; every other "
            "column as above.", "", "| column | type | meaning |", "|---|---|---|"]
    out += [f"| `{n}` | `image` | {_cell(d)} |" for n, d in PNG_IMAGES.items()]
    out.append("")
    for title, cols in (("frames", PNG_FRAMES), ("depth_views", PNG_DEPTH_VIEWS)):
        out += [f"### `{title}/` with output.images = png", "",
                "The same Image cells and `huggingface` metadata; every other column as above.",
                "", "| column | type | meaning |", "|---|---|---|"]
        out += [f"| `{n}` | `image` | {_cell(d)} |" for n, d in cols.items()]
        out.append("")
    return "\n".join(out)


if __name__ == "__main__":
    print(schema_markdown(), end="")
