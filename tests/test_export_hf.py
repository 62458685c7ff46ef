"""`scenegen export hf`: a Hugging Face dataset folder whose splits are the reader's splits by
model, whose crops are the dataset's pixels, and which `datasets.load_dataset` (in a venv of
its own, without scenegen) opens with its card's features, ClassLabel and split sizes."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml

from scenegen import cli, dataset
from scenegen.store import images

pytestmark = pytest.mark.blender

HF_PYTHON = Path(__file__).resolve().parents[1] / ".venv-hf" / "bin" / "python"


@pytest.fixture(scope="module")
def exported(tiny_build, tmp_path_factory):
    """tiny_build exported with a split file giving each of its three models a split."""
    _, out, *_ = tiny_build
    root = tmp_path_factory.mktemp("hf")
    mids = sorted(dataset.open(out).models)
    split_file = root / "splits.json"
    split_file.write_text(json.dumps({"train": [mids[0]], "val": [mids[1]], "test": [mids[2]]}))
    dest = root / "hf"
    assert cli.main(["export", "hf", str(out), str(dest), "--split-file", str(split_file),
                     "--license", "cc-by-4.0"]) == 0
    return out, dest, split_file


def _card(dest: Path) -> dict:
    text = (dest / "README.md").read_text()
    assert text.startswith("---\n")
    return yaml.safe_load(text.split("---\n")[1])


def test_each_split_holds_the_readers_split_with_the_same_pixels(exported):
    out, dest, split_file = exported
    for ours, theirs in (("train", "train"), ("val", "validation"), ("test", "test")):
        ds = dataset.open(out, split=ours, split_file=split_file)
        rows = [r for p in sorted((dest / "data").glob(f"{theirs}-*.parquet"))
                for r in pq.read_table(p).to_pylist()]
        assert len(rows) == len(ds) > 0, theirs
        for i, r in enumerate(rows):
            x = ds[i]
            assert r["sample_id"] == x["sample_id"]
            assert np.array_equal(images.decode_rgb(r["rgb"]), x["rgb"])
            assert np.array_equal(images.decode_mask(r["mask_visib"]), x["mask"])
            assert np.array_equal(images.decode_depth(r["depth"], r["depth_scale_mm"]), x["depth"])
            assert r["rgb"]["bytes"][:4] == b"\x89PNG"


def test_the_card_names_licence_splits_features_and_classes(exported):
    out, dest, _ = exported
    card = _card(dest)
    assert card["license"] == "cc-by-4.0"
    default = next(c for c in card["configs"] if c["config_name"] == "default")
    assert [f["split"] for f in default["data_files"]] == ["train", "validation", "test"]
    feats = {f["name"]: f for f in card["dataset_info"]["features"]}
    ids = [m for m, _ in sorted(dataset.open(out).models.items(), key=lambda kv: kv[1]["obj_id"])]
    names = feats["label"]["dtype"]["class_label"]["names"]
    assert list(names) == [str(i) for i in range(len(ids))] and list(names.values()) == ids
    assert feats["rgb"] == {"name": "rgb", "dtype": "image"}
    assert feats["cam_K"] == {"name": "cam_K", "list": "float64", "length": 9}
    sizes = {s["name"]: s["num_examples"] for s in card["dataset_info"]["splits"]}
    assert sum(sizes.values()) == len(dataset.open(out))
    text = (dest / "README.md").read_text()
    assert "| `cam_R_m2c` |" in text and "3 x 3" in text and "@inproceedings{corona2018pose" in text


def test_an_existing_dest_is_refused_and_replaced_with_force(exported, capsys):
    out, dest, _ = exported
    assert cli.main(["export", "hf", str(out), str(dest)]) == 2
    assert "--force" in capsys.readouterr().err
    assert not list(dest.parent.glob(".*.partial*")) and not list(dest.parent.glob("*.partial"))


def test_hugging_face_datasets_loads_the_splits_features_and_images(exported):
    if not HF_PYTHON.exists():
        pytest.skip("no .venv-hf (make install-hf): Hugging Face datasets is not installed")
    out, dest, split_file = exported
    script = (
        "import json, sys, numpy as np\n"
        "from datasets import load_dataset\n"
        "d = load_dataset(sys.argv[1])\n"
        "f = d['train'].features\n"
        "r = d['test'][0]\n"
        "m = load_dataset(sys.argv[1], 'models')['train']\n"
        "v = load_dataset(sys.argv[1], 'depth_views')['train']\n"
        "print(json.dumps({'splits': {s: len(d[s]) for s in d}, 'label': f['label'].names,\n"
        "  'rgb': type(f['rgb']).__name__, 'id': r['sample_id'],\n"
        "  'pixels': np.asarray(r['rgb']).tolist(), 'depth': np.asarray(r['depth']).dtype.str,\n"
        "  'models': len(m), 'views': len(v), 'view': np.asarray(v[0]['depth']).dtype.str}))\n")
    res = subprocess.run([str(HF_PYTHON), "-c", script, str(dest)], capture_output=True,
                         text=True, timeout=600, env={"HF_DATASETS_OFFLINE": "1",
                                                      "HF_HOME": str(dest.parent / "hf_home"),
                                                      "PATH": "/usr/bin:/bin"})
    assert res.returncode == 0, res.stderr[-3000:]
    got = json.loads(res.stdout.strip().splitlines()[-1])
    want = {s: len(dataset.open(out, split=ours, split_file=split_file))
            for ours, s in (("train", "train"), ("val", "validation"), ("test", "test"))}
    assert got["splits"] == want
    ds = dataset.open(out)
    assert got["label"] == [m for m, _ in sorted(ds.models.items(), key=lambda kv: kv[1]["obj_id"])]
    assert got["rgb"] == "Image" and got["depth"] == "<u2" and got["view"] == "<u2"
    test = dataset.open(out, split="test", split_file=split_file)
    assert got["id"] == test[0]["sample_id"]
    assert np.array_equal(np.asarray(got["pixels"], np.uint8), test[0]["rgb"])
    # one row per view direction (roll 0): views i + k, k = 1..3, are it turned by 90 degrees
    assert got["models"] == len(ds.models) and got["views"] == len(ds.models) * (80 + 168) // 4
    assert "Ignoring" not in res.stderr, res.stderr[-2000:]
