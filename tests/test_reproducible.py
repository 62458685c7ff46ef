"""Same hash, same data, from a fresh install (issue 54): the paper look's seed-7 preview scene
(`scenegen build --scenes 1 --seed 7 --preset preview`, the bundled demo parts, 124 crops)
against the digest committed in tests/data/reproducible/, so that a change of environment
(a package version the lock did not pin, another Cycles kernel) that changes the data fails
the suite instead of passing unseen.

What must be equal where (measured: benchmarks/render/bench_kernels.py, AVX2 against SSE4.2 kernels
on one machine):
- everywhere: the crop count, every label (poses, boxes, counts, view labels and distances,
  materials; floats to 9 significant digits, below any CPU's last-bit differences) and every
  mask bit, exactly;
- everywhere: the pixels within the stated tolerance, RGB and depth averaged over 16 x 16 px
  blocks (an 8 x 8 grid of each 128 px crop): RGB blocks within 3 levels (of 255) and 0.05
  levels on average, depth blocks within 0.05 mm. Between kernel families RGB blocks differ
  by at most 0.9 levels (0.007 on average) and depth blocks by 0.006 mm; a 0.5 % change of
  brightness moves the average by about 0.6 levels, a moved pose by millimetres;
- on the reference's environment (the same locked packages, Cycles kernel family and CPU
  model): every RGB byte and depth value, exactly.

`python tests/test_reproducible.py --write` builds the scene and writes the reference again
(after a deliberate change of data or of the lock: say so in the commit, and bump the data
version where a build's data changed).
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REF = Path(__file__).resolve().parent / "data" / "reproducible" / "paper-seed7.json"
BLOCKS = REF.with_suffix(".npz")
BUILD = ["build", "--scenes", "1", "--seed", "7", "--preset", "preview"]
RGB_MAX, RGB_MEAN, DEPTH_MAX_MM = 3.0, 0.05, 0.05  # the tolerance the docstring states
IMAGES = {"rgb", "mask_visib", "depth", "mask", "xyz", "normals"}

pytestmark = [pytest.mark.blender, pytest.mark.slow]


def cpu_model() -> str:
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def _rounded(v):
    if isinstance(v, float):
        return float(f"{v:.9g}")
    if isinstance(v, np.ndarray):
        v = v.tolist()
    if isinstance(v, (list, tuple)):
        return [_rounded(x) for x in v]
    if isinstance(v, (np.floating,)):
        return float(f"{float(v):.9g}")
    if isinstance(v, (np.integer,)):
        return int(v)
    return v


def digest(out: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """({crops, config_hash, labels, masks, rgb, depth: sha256}, {rgb, depth: block means})."""
    from scenegen import dataset

    ds = dataset.open(out)
    h = {k: hashlib.sha256() for k in ("labels", "masks", "rgb", "depth")}
    rgb_blocks, depth_blocks = [], []
    for i in range(len(ds)):
        x = ds[i]
        labels = {k: _rounded(v) for k, v in sorted(x.items()) if k not in IMAGES}
        h["labels"].update(json.dumps(labels, sort_keys=True).encode())
        h["masks"].update(np.packbits(x["mask"]).tobytes())
        h["rgb"].update(np.ascontiguousarray(x["rgb"]).tobytes())
        h["depth"].update(np.ascontiguousarray(x["depth"], dtype=np.float32).tobytes())
        s = x["rgb"].shape[0]
        b = s // 8
        rgb_blocks.append(x["rgb"].astype(np.float64).reshape(8, b, 8, b, 3).mean(axis=(1, 3)))
        depth_blocks.append((x["depth"].astype(np.float64) * 1000.0)
                            .reshape(8, b, 8, b).mean(axis=(1, 3)))
    doc = {"crops": len(ds), "config_hash": ds.manifest["config_hash"],
           **{k: v.hexdigest() for k, v in h.items()}}
    return doc, {"rgb": np.stack(rgb_blocks).astype(np.float32),
                 "depth": np.stack(depth_blocks).astype(np.float32)}


def _build(out: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "scenegen", *BUILD, "--out", str(out)],
                         capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout + res.stderr


def test_the_paper_seed_7_scene_is_the_committed_one(tmp_path):
    from scenegen import environment

    ref = json.loads(REF.read_text())
    out = tmp_path / "seed7"
    _build(out)
    got, blocks = digest(out)
    here = environment.fingerprint()
    why = environment.differences(ref["environment"], here)
    context = (f"this environment differs from the reference's in: {why or 'nothing'}; CPU "
               f"{cpu_model()} (reference: {ref['cpu_model']})")
    assert got["config_hash"] == ref["config_hash"], (
        f"the paper look's config hash changed ({ref['config_hash']} -> {got['config_hash']}): "
        f"a deliberate change writes the reference again (python tests/test_reproducible.py "
        f"--write)")
    for key in ("crops", "labels", "masks"):
        assert got[key] == ref[key], f"{key} differ from the committed reference; {context}"
    want = np.load(BLOCKS)
    d_rgb = np.abs(blocks["rgb"].astype(np.float64) - want["rgb"])
    d_depth = np.abs(blocks["depth"].astype(np.float64) - want["depth"])
    assert d_rgb.max() <= RGB_MAX and d_rgb.mean() <= RGB_MEAN, (
        f"RGB blocks differ by up to {d_rgb.max():.3f} levels ({d_rgb.mean():.4f} on average; "
        f"tolerance {RGB_MAX} / {RGB_MEAN}); {context}")
    assert d_depth.max() <= DEPTH_MAX_MM, (
        f"depth blocks differ by up to {d_depth.max():.4f} mm (tolerance {DEPTH_MAX_MM}); "
        f"{context}")
    if not why and cpu_model() == ref["cpu_model"]:
        for key in ("rgb", "depth"):
            assert got[key] == ref[key], f"{key} bytes differ in the reference's environment"


def write_reference(tmp: Path) -> None:
    from scenegen import environment

    _build(tmp / "seed7")
    doc, blocks = digest(tmp / "seed7")
    doc.update({"command": "scenegen " + " ".join(BUILD) + " --out OUT",
                "environment": environment.fingerprint(), "cpu_model": cpu_model()})
    REF.parent.mkdir(parents=True, exist_ok=True)
    REF.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    np.savez_compressed(BLOCKS, **blocks)
    print(f"wrote {REF} and {BLOCKS} ({doc['crops']} crops)")


if __name__ == "__main__":
    import tempfile

    if sys.argv[1:] != ["--write"]:
        sys.exit("usage: python tests/test_reproducible.py --write")
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    with tempfile.TemporaryDirectory() as d:
        write_reference(Path(d))


TINY = ["--set", "render.width=96", "--set", "render.height=72", "--set", "cameras.n_oblique=1",
        "--set", "cameras.n_overhead=0", "--set", "scene.objects_min=1", "--set",
        "scene.objects_max=2", "--set", "labels.depth_view_size=16", "--set", "crops.size=64",
        "--set", "crops.min_px_visib=10"]


def test_shards_of_another_environment_are_refused_unless_accepted(tmp_path, three_demo_models):
    """A real other environment: Cycles' SSE4.2 kernels (CYCLES_CPU_NO_AVX2=1) on a plan made
    with its AVX2 ones. A task there is refused (recorded failed, nothing built), a resumed
    build there is refused before any work; --accept-environment builds, and `status` names
    the shards built elsewhere."""
    import os

    from scenegen import environment

    if environment.simd_family() not in ("AVX2", "AVX512"):
        pytest.skip("this CPU has no AVX2: Cycles has one kernel family here")
    models, labels = three_demo_models(tmp_path / "models")
    out = tmp_path / "ds"
    sse = {**os.environ, "CYCLES_CPU_NO_AVX2": "1"}

    def cli(*args, env=None):
        return subprocess.run([sys.executable, "-m", "scenegen", *map(str, args)],
                              capture_output=True, text=True, timeout=600, env=env)

    res = cli("plan", "--out", out, "--models", models, "--labels", labels, "--scenes", 2,
              "--shard-size", 1, "--preset", "preview", *TINY)
    assert res.returncode == 0, res.stdout + res.stderr
    assert json.loads((out / "plan.json").read_text())["environment"]["cycles_kernel"] == "AVX2"
    assert cli("run-shard", out, "--index", 0).returncode == 0
    res = cli("run-shard", out, "--index", 1, env=sse)
    assert res.returncode == 1, res.stdout + res.stderr
    rec = json.loads((out / "status" / "shard-00001.json").read_text())
    assert rec["status"] == "failed" and "cycles_kernel AVX2 -> SSE42" in rec["error"], rec
    assert "--accept-environment" in rec["error"] and not (out / "crops" / "shard-00001.parquet").exists()
    res = cli("build", "--out", out, "--models", models, "--labels", labels, "--scenes", 2,
              "--shard-size", 1, "--preset", "preview", *TINY, env=sse)
    assert res.returncode == 2, res.stdout + res.stderr
    line, = res.stderr.strip().splitlines()
    assert "planned in another environment" in line and "cycles_kernel AVX2 -> SSE42" in line, line
    res = cli("run-shard", out, "--index", 1, "--accept-environment", env=sse)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "built in another environment than the plan's" in res.stderr, res.stderr
    rec = json.loads((out / "status" / "shard-00001.json").read_text())
    assert rec["status"] == "complete" and rec["environment"]["cycles_kernel"] == "SSE42"
    st = cli("status", out)
    assert "1 complete shard(s) were built in another environment" in st.stdout, st.stdout
    assert "shards 1 " in st.stdout, st.stdout
    # finalize, QA and every export's record say so too
    res = cli("finalize", out)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 shard(s) were built in another environment" in res.stdout, res.stdout
    man = json.loads((out / "manifest.json").read_text())
    assert man["built_elsewhere"] == [1], man["built_elsewhere"]
    qa = json.loads((out / "qa" / "qa.json").read_text())
    check = next(c for c in qa["checks"] if c["name"] == "shards built in the plan's environment")
    assert check["passed"] and "1 built in another (accepted" in check["detail"], check
    res = cli("export", "hf", out, out.parent / "hf")
    assert res.returncode == 0, res.stdout + res.stderr
    rec = json.loads((out.parent / "hf" / "scenegen_export.json").read_text())
    env = rec["environments"]
    assert list(env["built_elsewhere"]) == ["1"] and env["built_elsewhere"]["1"]["accepted"], env
    assert "AVX2 -> SSE42" in env["built_elsewhere"]["1"]["differs"], env
