"""A trainer's reader in its own environment: `pip install scenegen` with no extras, numpy 2
(or the oldest versions allowed), no Blender. Run by tests/test_reader_install.py with that
venv's Python as `python light_reader.py DATASET OUT.npz`; it reads the dataset through
every entry point the README documents and saves what it decoded for the main venv to
compare. A file, not stdin: spawned workers must be able to import it."""

import json
import multiprocessing as mp
import pickle
import platform
import sys
from functools import partial

import numpy as np
import pyarrow
import pyarrow.dataset as pads

import scenegen.dataset

HEAVY = ("bpy", "pybullet", "trimesh", "cascadio", "OCC", "gmsh", "cv2", "matplotlib")


def _sample(ds, i):
    s = ds[i]
    return s["sample_id"], s["rgb"], s["mask"], s["depth"]


def main(root: str, out: str) -> None:
    assert not [m for m in HEAVY if m in sys.modules], [m for m in HEAVY if m in sys.modules]
    ds = scenegen.dataset.open(root)
    n = len(ds)
    assert n > 0
    b = ds.batch(np.arange(n))
    raw = ds.batch(np.arange(n), raw_depth=True)["depth"]
    one = [ds[i] for i in range(n)]
    for key in ("rgb", "mask", "depth", "cam_R_m2c", "crop_K", "view_dist_80"):
        assert all(np.array_equal(b[key][i], one[i][key]) for i in range(n)), key
    it = list(ds.iter())
    assert [s["sample_id"] for s in it] == b["sample_id"]
    assert all(np.array_equal(s["rgb"], b["rgb"][i]) for i, s in enumerate(it))
    shuffled = [s["sample_id"] for s in ds.iter(shuffle=True, seed=0)]
    assert sorted(shuffled) == sorted(b["sample_id"])

    # pickled into spawned workers, as a DataLoader on macOS / Windows does
    back = pickle.loads(pickle.dumps(ds))
    assert len(back) == n
    with mp.get_context("spawn").Pool(2) as pool:
        got = pool.map(partial(_sample, ds), range(n))
    for i, (sid, rgb, mask, depth) in enumerate(got):
        assert sid == b["sample_id"][i]
        assert np.array_equal(rgb, b["rgb"][i]) and np.array_equal(mask, b["mask"][i])
        assert np.array_equal(depth, b["depth"][i])

    models = sorted(set(b["model_id"]))
    views = {f"dv{k}_{j}": ds.depth_views(mid, k) for j, mid in enumerate(models) for k in (80, 168)}
    assert all(v.shape[0] in (80, 168) for v in views.values())

    # the README's pyarrow.dataset filter, no image decoded
    crops = pads.dataset(f"{root}/crops", format="parquet")
    t = crops.to_table(columns=["sample_id", "model_id", "view_80"],
                       filter=(pads.field("model_id") == models[0])
                       & (pads.field("visib_fract") > 0.5))
    want = {s for s, m, v in zip(b["sample_id"], b["model_id"], b["visib_fract"])
            if m == models[0] and v > 0.5}
    assert set(t.column("sample_id").to_pylist()) == want

    splits = {name: len(scenegen.dataset.open(root, split=name)) for name in ("train", "val", "test")}
    assert sum(splits.values()) == n
    numeric = {k: np.asarray(v) for k, v in b.items() if not isinstance(v, list)}
    np.savez(out, raw_depth=raw, filtered=np.array(sorted(want)), **numeric, **views)
    print(json.dumps({"samples": n, "python": platform.python_version(),
                      "numpy": np.__version__, "pyarrow": pyarrow.__version__,
                      "splits": splits, "models": models}))


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
