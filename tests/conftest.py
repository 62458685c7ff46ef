import json
import shutil
import subprocess
from pathlib import Path

import pytest

from scenegen import catalog
from scenegen.config import Config, RunOptions

QUIET = RunOptions(progress_bars=False)


@pytest.fixture(scope="session")
def demo_catalog(tmp_path_factory) -> Path:
    """The bundled demo models ingested once for the whole session."""
    out = tmp_path_factory.mktemp("demo_catalog")
    cfg = Config().catalog
    cfg.estimate_symmetry = False  # hand labels are what these tests use (and faster)
    res = catalog.ingest(catalog.DEMO_DIR, out, cfg, labels=catalog.DEMO_LABELS, workers=2,
                         progress=False)
    assert len(res.ok) >= 10
    return out


def _small_config(**render) -> Config:
    """A config for fast real runs: tiny frames, few samples, few cameras."""
    cfg = Config()
    cfg.render.preset = "preview"
    cfg.render.width, cfg.render.height = render.get("width", 96), render.get("height", 72)
    cfg.render.spp = render.get("spp", 4)
    cfg.cameras.n_oblique, cfg.cameras.n_overhead = 2, 1
    cfg.scene.objects_min, cfg.scene.objects_max = 2, 3
    cfg.crops.size = 64
    cfg.crops.min_px_visib = 10
    cfg.labels.depth_view_size = 32
    return cfg


def _three_demo_models(dst: Path) -> tuple[Path, Path]:
    """A models folder with three demo parts and their symmetry manifest."""
    names = ["hex_nut.ply", "plain_washer.ply", "l_bracket.ply"]
    dst.mkdir(parents=True, exist_ok=True)
    for n in names:
        shutil.copy(catalog.DEMO_DIR / n, dst / n)
    doc = json.loads(catalog.DEMO_LABELS.read_text())
    man = dst.parent / "symmetry.json"
    man.write_text(json.dumps({"models": {n: doc["models"][n] for n in names}}))
    return dst, man


@pytest.fixture(scope="session")
def small_config():
    """Factory: small_config(**render) -> a fresh Config for fast real runs."""
    return _small_config


@pytest.fixture(scope="session")
def three_demo_models():
    """Factory: three_demo_models(dst) -> (models folder, labels file)."""
    return _three_demo_models


@pytest.fixture(scope="session")
def tiny_build(tmp_path_factory):
    """One real build (three demo parts, 2 scenes in 2 shards, tiny preview frames) shared by
    the end-to-end and QA tests: (config, out, models folder, labels file, BuildReport).
    Tests that damage a dataset work on copies."""
    from scenegen.pipeline import build

    root = tmp_path_factory.mktemp("tiny_build")
    models, labels = _three_demo_models(root / "models")
    cfg = _small_config()
    cfg.dataset.scenes, cfg.dataset.shard_size = 2, 1
    out = root / "out"
    rep = build(cfg, out, models_dir=models, labels_path=labels, workers=2, run=QUIET)
    assert rep.ok, rep.failures
    return cfg, out, models, labels, rep


def _gmsh_box(path: Path, size_mm: float = 10.0, n: int = 1, units_m: bool = False) -> None:
    """A CAD file (STEP or IGES by extension) of n boxes, written by OpenCASCADE via gmsh."""
    import gmsh

    gmsh.initialize()
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        for i in range(n):
            gmsh.model.occ.addBox(i * 2 * size_mm, 0, 0, size_mm, size_mm, size_mm)
        gmsh.model.occ.synchronize()
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    if units_m and path.suffix == ".step":
        text = path.read_text().replace("SI_UNIT(.MILLI.,.METRE.)", "SI_UNIT($,.METRE.)")
        path.write_text(text)


@pytest.fixture(scope="session")
def gmsh_box():
    """Factory: gmsh_box(path, size_mm=10, n=1, units_m=False) writes a real STEP / IGES."""
    return _gmsh_box


@pytest.fixture
def read_only(tmp_path):
    """mount(OUT_COPY) read-only: a real read-only file system (root ignores permission bits)."""
    mounted = []

    def make(src: Path) -> Path:
        dst = tmp_path / "ro"
        dst.mkdir()
        for args in (["--bind", src, dst], ["-o", "remount,bind,ro", dst]):
            res = subprocess.run(["mount", *map(str, args)], capture_output=True, text=True)
            if res.returncode:
                subprocess.run(["umount", str(dst)], capture_output=True)
                pytest.skip(f"cannot make a read-only bind mount here: {res.stderr.strip()}")
        mounted.append(dst)
        return dst

    yield make
    for m in mounted:
        subprocess.run(["umount", str(m)], check=True)


# a command paused at a named point (SCENEGEN_PAUSE_AT, scenegen/stopping.py), to stop it there
def _paused(tmp_path, point: str, seconds: float = 60) -> dict:
    flags = tmp_path / "flags"
    flags.mkdir(exist_ok=True)
    return {"SCENEGEN_PAUSE_AT": f"{point}={seconds}", "SCENEGEN_PAUSE_DIR": str(flags)}


def _wait_for_pause(proc, tmp_path, point: str, limit: float = 120) -> None:
    import time

    t0 = time.perf_counter()
    while not list((tmp_path / "flags").glob(f"{point}.{proc.pid}")):
        if proc.poll() is not None:
            pytest.fail(f"it ended before {point}: {proc.communicate()}")
        if time.perf_counter() - t0 > limit:
            pytest.fail(f"never reached {point}")
        time.sleep(0.05)
