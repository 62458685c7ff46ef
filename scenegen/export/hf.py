"""`scenegen export hf DATASET DEST`: a Hugging Face dataset folder, ready to upload.

    DEST/README.md                      the dataset card: YAML (licence, configs with the
                                        splits, dataset_info features and split sizes),
                                        then what every column means and how it was made
    DEST/data/<split>-NNNNN.parquet     the crops of each split (train, validation, test),
                                        images as PNG Image cells, plus `label` (ClassLabel)
    DEST/catalog/models.parquet         the catalog; views.parquet, the view spheres
    DEST/depth_views/<model_id>.parquet each model's depth views, PNG Image cells
    DEST/scenegen_export.json           which dataset and config it was written from

Splits are by model, as the reader's `split=` gives them (the same seeded assignment, or a
split file), so no model of the test split is seen in training; the reader's "val" is
Hugging Face's "validation". `datasets.load_dataset(DEST)` gives the splits; a split with no
model is left out of the configs, and the card says so.

The files are written into DEST.partial (beside DEST) and renamed to DEST at the end, so a
DEST is whole or absent; a stopped export is started again by the same command.
"""

from __future__ import annotations

import json
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import UsageError

SPLITS = {"train": "train", "val": "validation", "test": "test"}  # reader's -> Hugging Face's
ROWS_PER_FILE = 2000  # crops per data file (~50-70 MB at the default 128 px crops)
CITATION = """@inproceedings{corona2018pose,
  title     = {Pose Estimation for Objects with Rotational Symmetry},
  author    = {Corona, Enric and Kundu, Kaustav and Fidler, Sanja},
  booktitle = {IEEE/RSJ International Conference on Intelligent Robots and Systems (IROS)},
  year      = {2018}
}"""


@dataclass
class HfExport:
    dest: Path
    rows: dict[str, int] = field(default_factory=dict)  # HF split -> crops
    models: dict[str, int] = field(default_factory=dict)  # HF split -> models
    split_bytes: dict[str, int] = field(default_factory=dict)  # HF split -> file bytes
    files: int = 0
    bytes: int = 0
    coords: bool = False  # the dataset's output.object_coords: the crops carry their maps


def export_hf(dataset: str | Path, dest: str | Path, split_file: str | Path | None = None,
              split_seed: int = 0, license: str = "other", citation: str | None = None,
              force: bool = False, progress: bool = True) -> HfExport:
    """Write DEST (module docstring) from the complete dataset DATASET. `license`: the
    card's licence id (the CAD models' licence decides it: "other" until you say);
    `citation`: BibTeX of your dataset, shown above the recipe's paper's."""
    from .. import dataset as reader

    dataset, dest = Path(dataset), Path(dest)
    if dest.exists() and not force:
        raise UsageError(f"{dest}: exists; give another DEST, or --force to replace it")
    ds = reader.open(dataset, split_file=split_file, split_seed=split_seed)
    tmp = dest.with_name(f"{dest.name}.partial")
    shutil.rmtree(tmp, ignore_errors=True)  # what a stopped export left
    tmp.mkdir(parents=True)
    try:
        rep = _write(ds, dataset, tmp, progress)
        rep.dest = dest
        _write_card(ds, dataset, tmp, rep, license, citation, split_file, split_seed)
        if dest.exists():
            shutil.rmtree(dest)
        os.replace(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return rep


def class_names(ds) -> list[str]:
    """The ClassLabel's names: every catalog model id, in obj_id order (label = position)."""
    return [m for m, _ in sorted(ds.models.items(), key=lambda kv: (kv[1]["obj_id"], kv[0]))]


def crop_columns(coords: bool = False) -> list[tuple[str, str, str]]:
    from ..store import schema

    return [*schema.crop_columns("png", coords),
            ("label", "int64", "ClassLabel: the model, by position in obj_id order (its names "
                               "are the model ids)")]


def _write(ds, dataset: Path, tmp: Path, progress: bool) -> HfExport:
    """The data files of every split, the catalog and the depth views, in the PNG layout."""
    from tqdm import tqdm

    from ..store import paths

    rep = HfExport(tmp, coords=bool(ds.manifest.get("config", {}).get("output", {})
                                    .get("object_coords", False)))
    names = class_names(ds)
    labels = {m: i for i, m in enumerate(names)}
    split_of = {m: SPLITS[s] for m, s in ds.split_of.items() if s in SPLITS}
    for s in SPLITS.values():
        rep.models[s] = sum(1 for m in ds.models if split_of.get(m) == s)
    pending: dict[str, list[dict]] = {s: [] for s in SPLITS.values()}
    written: dict[str, int] = dict.fromkeys(SPLITS.values(), 0)
    shards = [paths.shard_path(dataset, paths.CROPS, e["index"])
              for e in sorted(ds.manifest["shards"], key=lambda e: e["index"])
              if e.get("status") == "complete"]
    for path in tqdm(shards, desc="export hf", unit="shard", disable=not progress, leave=False):
        for row in _png_rows(path):
            s = split_of.get(row["model_id"])
            if s is None:
                continue
            pending[s].append({**row, "label": labels[row["model_id"]]})
            if len(pending[s]) == ROWS_PER_FILE:
                _flush(tmp, s, pending, written, rep, names)
    for s in SPLITS.values():
        if pending[s]:
            _flush(tmp, s, pending, written, rep, names)
    rep.rows = dict(written)
    _copy_catalog(dataset, tmp, rep)
    return rep


def _png_rows(path: Path) -> list[dict]:
    from ..store import images, parquet

    return [images.recode_row(r, "png") for r in parquet.read(path)]


def features(coords: bool, names: list[str]) -> dict:
    """The crops' `huggingface` metadata (schema.hf_features) with `label` a ClassLabel of
    `names`: each data file's, and what the card's YAML features are written from."""
    from ..store import schema

    feats = schema.hf_features(crop_columns(coords))
    feats["info"]["features"]["label"] = {"_type": "ClassLabel", "names": names}
    return feats


def _flush(tmp: Path, split: str, pending: dict, written: dict, rep: HfExport,
           names: list[str]) -> None:
    from ..store import parquet

    columns = crop_columns(rep.coords)
    feats = features(rep.coords, names)
    p = tmp / "data" / f"{split}-{written[split] // ROWS_PER_FILE:05d}.parquet"
    size = parquet.write(p, pending[split], schema=parquet.schema(columns), row_group_size=64,
                         other_metadata={"huggingface": json.dumps(feats)})
    rep.bytes += size
    rep.split_bytes[split] = rep.split_bytes.get(split, 0) + size
    written[split] += len(pending[split])
    pending[split] = []
    rep.files += 1


def _copy_catalog(dataset: Path, tmp: Path, rep: HfExport) -> None:
    """catalog/models.parquet and views.parquet as they are; each model's depth views in
    the PNG layout."""
    from ..crops.depth_views import rekeyed, write_views_file
    from ..store import images, parquet, paths

    (tmp / "catalog").mkdir()
    for name in (paths.MODELS, paths.VIEWS):
        if (dataset / name).exists():
            shutil.copyfile(dataset / name, tmp / "catalog" / name)
    for src in sorted((dataset / paths.DEPTH_VIEWS).glob("*.parquet")):
        key = parquet.file_info(src)["metadata"].get("views_key", "")
        dst = tmp / paths.DEPTH_VIEWS / src.name
        dst.parent.mkdir(exist_ok=True)
        write_views_file(dst, [images.recode_row(r, "png", depth_view=True)
                               for r in parquet.read(src)],
                         rekeyed(key, "png"), "png")
        rep.bytes += dst.stat().st_size
        rep.files += 1


def _size_category(n: int) -> str:
    for limit, name in ((1_000, "n<1K"), (10_000, "1K<n<10K"), (100_000, "10K<n<100K"),
                        (1_000_000, "100K<n<1M"), (10_000_000, "1M<n<10M")):
        if n < limit:
            return name
    return "10M<n<100M"


def yaml_features(feats: dict) -> list[str]:
    """`features`' features in the YAML form of the card's `dataset_info` (what `datasets`
    reads, Features._from_yaml_list): a Value's dtype, `dtype: image`, a Sequence of
    Values as `list: T` with its `length`, a ClassLabel's names by id."""
    lines = []
    for n, f in feats["info"]["features"].items():
        lines.append(f"  - name: {n}")
        kind = f["_type"]
        if kind == "ClassLabel":
            lines += ["    dtype:", "      class_label:", "        names:"]
            lines += [f"          '{i}': {json.dumps(m)}" for i, m in enumerate(f["names"])]
        elif kind == "Image":
            lines.append("    dtype: image")
        elif kind == "Sequence":
            lines.append(f"    list: {f['feature']['dtype']}")
            if f["length"] != -1:
                lines.append(f"    length: {f['length']}")
        else:
            lines.append(f"    dtype: {f['dtype']}")
    return lines


def _write_card(ds, dataset: Path, tmp: Path, rep: HfExport, license: str,
                citation: str | None, split_file, split_seed: int) -> None:
    from .. import __version__
    from ..store.manifest import atomic_write_text
    from ..store.schema import _cell

    man = ds.manifest
    cfg = man.get("config", {})
    splits = [s for s in SPLITS.values() if rep.rows.get(s)]
    empty = [s for s in SPLITS.values() if not rep.rows.get(s)]
    names = class_names(ds)
    total = sum(rep.rows.values())
    y = ["---", f"license: {license}", "pretty_name: " + json.dumps(f"scenegen {dataset.name}"),
         "tags:", "  - synthetic", "  - 6d-pose-estimation", "  - rotational-symmetry",
         "  - bop", "  - scenegen", "task_categories:", "  - object-detection",
         "size_categories:", f"  - {_size_category(total)}", "configs:",
         "  - config_name: default", "    default: true", "    data_files:"]
    for s in splits:
        y += [f"      - split: {s}", f"        path: data/{s}-*.parquet"]
    y += ["  - config_name: models", "    data_files: catalog/models.parquet",
          "  - config_name: views", "    data_files: catalog/views.parquet",
          "  - config_name: depth_views", "    data_files: depth_views/*.parquet",
          "dataset_info:", "  config_name: default", "  features:"]
    y += ["  " + ln for ln in yaml_features(features(rep.coords, names))]
    y += ["  splits:"] + [ln for s in splits
                          for ln in (f"    - name: {s}", f"      num_bytes: {rep.split_bytes[s]}",
                                     f"      num_examples: {rep.rows[s]}")]
    y.append("---")
    split_how = (f"the split file `{Path(split_file).name}`" if split_file is not None
                 else f"seeded by model id (seed {split_seed}: 80 / 10 / 10 % of the models)")
    body = [
        f"# scenegen {dataset.name}",
        "",
        f"Synthetic crops of {len(ds.models)} CAD models lying on a 1 m table, settled by "
        f"PyBullet and rendered by Blender Cycles, with their 6D poses, masks, depth and "
        f"rotational symmetries, for pose estimation of objects with rotational symmetry "
        f"(the recipe of Corona et al., IROS 2018). Written by scenegen {__version__} from "
        f"config {man.get('config_hash')} (dataset seed {cfg.get('dataset', {}).get('seed', 0)}, "
        f"{man.get('scenes_planned')} scenes).",
        "",
        "## Splits",
        "",
        f"By model ({split_how}): no model of one split appears in another.",
        "",
        "| split | models | crops |",
        "|---|---|---|",
        *[f"| {s} | {rep.models[s]} | {rep.rows.get(s, 0)} |" for s in SPLITS.values()],
        "",
        *([f"Empty, so left out of the configs: {', '.join(empty)}.", ""] if empty else []),
        "```python",
        "from datasets import load_dataset",
        "ds = load_dataset(\"path/to/this/folder\")          # the splits above",
        "models = load_dataset(\"path/to/this/folder\", \"models\")  # the catalog",
        "```",
        "",
        "## Columns of the crops",
        "",
        "Units are metres unless named; matrices are row-major flat lists: `cam_K`, `crop_K` "
        "and `cam_R_m2c` / `cam_R_w2c` are 3 x 3 (9 values), translations 3, quaternions "
        "(w, x, y, z) 4. Depth in mm is the 16-bit value times `depth_scale_mm`. `label` is "
        "the model as a class (ClassLabel, names = model ids in obj_id order).",
        "",
        "| column | type | meaning |",
        "|---|---|---|",
        *[f"| `{n}` | {t} | {_cell(d)} |" for n, t, d in crop_columns(rep.coords)],
        "",
        "The `models` config is the catalog (one row per model: its mesh, scale, symmetry "
        "and BOP obj_id); `depth_views` holds each model's normalised depth views of the "
        "80- and 168-view spheres (the `view_80` / `view_168` labels index them), one row "
        "per view direction: the row of `view_index` i (a multiple of 4) is view i, and "
        "views i + k (k = 1, 2, 3) are its image turned by `numpy.rot90(depth, -k)`; "
        "`views` holds the spheres' directions and rotations.",
        "",
        "## Licence",
        "",
        f"`{license}`. The renders are of the CAD models listed in the `models` config: "
        "their licences decide what this dataset may be used for.",
        "",
        "## Citation",
        "",
        *(["```bibtex", citation.strip(), "```", ""] if citation else []),
        "The recipe:",
        "",
        "```bibtex", CITATION, "```", "",
    ]
    atomic_write_text(tmp / "README.md", "\n".join(y + [""] + body))
    atomic_write_text(tmp / "scenegen_export.json", json.dumps(
        {"dataset": str(dataset.resolve()), "config_hash": man.get("config_hash"),
         "scenegen_version": __version__, "splits": rep.rows, "models": rep.models},
        indent=1, sort_keys=True))
