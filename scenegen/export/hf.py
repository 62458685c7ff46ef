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

Written through the export skeleton (publish.py): only a dataset whose every shard is
complete (or --complete-only), every byte checked against its digest as it is read, DEST
locked, the files written into a folder of this process beside DEST and renamed to DEST at
the end, so a DEST is whole or absent; a stopped export is started again by the same
command.
"""

from __future__ import annotations

import json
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
    left_out: list[str] = field(default_factory=list)  # shards not complete (--complete-only)


def export_hf(dataset: str | Path, dest: str | Path, split_file: str | Path | None = None,
              split_seed: int = 0, license: str = "other", citation: str | None = None,
              force: bool = False, progress: bool = True, wait: bool = False,
              complete_only: bool = False) -> HfExport:
    """Write DEST (module docstring) from the complete dataset DATASET, through the one
    export skeleton (export/publish.py: completeness, DEST's lock, a folder per process,
    the final rename). `license`: the card's licence id (the CAD models' licence decides
    it: "other" until you say); `citation`: BibTeX of your dataset, shown above the
    recipe's paper's."""
    from .publish import Exporter, publish

    dest = Path(dest)

    def write(source, tmp: Path) -> HfExport:
        view = _View(source, split_file, split_seed)
        rep = _write(view, source, tmp, progress)
        rep.dest, rep.left_out = dest, list(source.left_out)
        _write_card(view, source, tmp, rep, license, citation, split_file, split_seed)
        return rep

    return publish(dataset, dest, Exporter("hf", write), force=force, wait=wait,
                   complete_only=complete_only)


class _View:
    """What the export needs of the dataset: its manifest, catalog (checked bytes) and
    each model's split (the reader's rule: a split file, or seeded by model id)."""

    def __init__(self, source, split_file, split_seed: int):
        from ..dataset import indexing
        from ..store import paths

        self.manifest = source.manifest
        self.models = {r["model_id"]: r for r in source.asset_rows(paths.MODELS)}
        self.split_of = indexing.read_splits(split_file, self.models, split_seed)


def read_citation(path: Path) -> str:
    """A --citation file's BibTeX text: UTF-8, no control characters, at least one
    `@type{key,` entry (UsageError naming the file otherwise: the card would carry it)."""
    import re

    try:
        text = Path(path).read_bytes().decode("utf-8")
    except OSError as exc:
        raise UsageError(f"--citation {path}: cannot be read ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise UsageError(f"--citation {path}: not UTF-8 text (a binary file?); give a BibTeX "
                         f"file") from None
    if any(ord(c) < 32 and c not in "\n\r\t" for c in text):
        raise UsageError(f"--citation {path}: holds control characters (a binary file?); give "
                         f"a BibTeX file")
    if not re.search(r"@\w+\s*\{", text):
        raise UsageError(f"--citation {path}: no BibTeX entry (@article{{key, ...}}) in it; "
                         f"give a BibTeX file")
    return text


def class_names(ds) -> list[str]:
    """The ClassLabel's names: every catalog model id, in obj_id order (label = position)."""
    return [m for m, _ in sorted(ds.models.items(), key=lambda kv: (kv[1]["obj_id"], kv[0]))]


def crop_columns(coords: bool = False) -> list[tuple[str, str, str]]:
    from ..store import schema

    return [*schema.crop_columns("png", coords),
            ("label", "int64", "ClassLabel: the model, by position in obj_id order (its names "
                               "are the model ids)")]


def _write(ds: _View, source, tmp: Path, progress: bool) -> HfExport:
    """The data files of every split, the catalog and the depth views, in the PNG layout."""
    from tqdm import tqdm

    from ..store import images, paths

    rep = HfExport(tmp, coords=bool(ds.manifest.get("config", {}).get("output", {})
                                    .get("object_coords", False)))
    names = class_names(ds)
    labels = {m: i for i, m in enumerate(names)}
    split_of = {m: SPLITS[s] for m, s in ds.split_of.items() if s in SPLITS}
    for s in SPLITS.values():
        rep.models[s] = sum(1 for m in ds.models if split_of.get(m) == s)
    pending: dict[str, list[dict]] = {s: [] for s in SPLITS.values()}
    written: dict[str, int] = dict.fromkeys(SPLITS.values(), 0)
    for rec in tqdm(source.shards, desc="export hf", unit="shard", disable=not progress,
                    leave=False):
        for row in source.rows(paths.CROPS, rec):
            row = images.recode_row(row, "png")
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
    _copy_catalog(source, tmp, rep)
    return rep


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


def _copy_catalog(source, tmp: Path, rep: HfExport) -> None:
    """catalog/models.parquet and views.parquet as they are; each model's depth views in
    the PNG layout (every file's bytes checked against the manifest's record first)."""
    from ..crops.depth_views import rekeyed, write_views_file
    from ..store import images, parquet, paths
    from ..store.manifest import atomic_write_bytes

    (tmp / "catalog").mkdir()
    for name in (paths.MODELS, paths.VIEWS):
        if (source.root / name).exists():
            atomic_write_bytes(tmp / "catalog" / name, source.asset(name))
    for rel in source.asset_names():
        if not rel.startswith(paths.DEPTH_VIEWS + "/"):
            continue
        table = parquet.table_from_bytes(source.root / rel, source.asset(rel))
        key = parquet.scenegen_metadata(table.schema).get("views_key", "")
        dst = tmp / rel
        dst.parent.mkdir(exist_ok=True)
        write_views_file(dst, [images.recode_row(r, "png", depth_view=True)
                               for r in table.to_pylist()],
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


def _write_card(ds: _View, source, tmp: Path, rep: HfExport, license: str,
                citation: str | None, split_file, split_seed: int) -> None:
    """The dataset card (README.md: the front matter `datasets` reads, then the body a
    person reads) and the export's record (scenegen_export.json)."""
    from .. import __version__
    from ..store.manifest import atomic_write_text

    dataset = source.root
    man = ds.manifest
    splits = [s for s in SPLITS.values() if rep.rows.get(s)]
    body = _card_body(ds, dataset.name, rep, license, citation, split_file, split_seed)
    atomic_write_text(tmp / "README.md", "\n".join(
        _card_front_matter(ds, dataset.name, rep, splits, license) + [""] + body))
    atomic_write_text(tmp / "scenegen_export.json", json.dumps(
        {"format": "hf", "identity": source.identity, "dataset": str(dataset.resolve()),
         "config_hash": man.get("config_hash"), "scenegen_version": __version__,
         "splits": rep.rows, "models": rep.models, "left_out": source.left_out,
         "split_file": _split_record(split_file), "environments": source.environments()},
        indent=1, sort_keys=True))


def _card_front_matter(ds: _View, name: str, rep: HfExport, splits: list[str],
                       license: str) -> list[str]:
    """The card's YAML front matter: licence, tags, the configs and the default one's
    features and splits (what `datasets.load_dataset` reads)."""
    total = sum(rep.rows.values())
    y = ["---", f"license: {license}", "pretty_name: " + json.dumps(f"scenegen {name}"),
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
    y += ["  " + ln for ln in yaml_features(features(rep.coords, class_names(ds)))]
    y += ["  splits:"] + [ln for s in splits
                          for ln in (f"    - name: {s}", f"      num_bytes: {rep.split_bytes[s]}",
                                     f"      num_examples: {rep.rows[s]}")]
    y.append("---")
    return y


def _card_body(ds: _View, name: str, rep: HfExport, license: str, citation: str | None,
               split_file, split_seed: int) -> list[str]:
    """The card's text: what the dataset is, its splits, how to load it, its columns, the
    licence and the citations."""
    from .. import __version__

    man = ds.manifest
    cfg = man.get("config", {})
    empty = [s for s in SPLITS.values() if not rep.rows.get(s)]
    split_how = (f"the split file `{Path(split_file).name}`" if split_file is not None
                 else f"seeded by model id (seed {split_seed}: 80 / 10 / 10 % of the models)")
    return [
        f"# scenegen {name}",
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
        *_card_columns(rep, license, citation),
    ]


def _card_columns(rep: HfExport, license: str, citation: str | None) -> list[str]:
    """The card's columns of the crops, the other configs, the licence and the citations."""
    from ..store.schema import _cell

    return [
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


def _split_record(split_file) -> dict | None:
    """The split file an export was made with (its path and the sha256 of its bytes), so the
    record says which splits it holds; None for the seeded split."""
    if split_file is None:
        return None
    from ..store.hashing import sha256_file

    return {"path": str(Path(split_file).resolve()), "sha256": sha256_file(split_file)}
