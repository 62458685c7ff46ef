"""The trainer installs the reader anywhere: `pip install scenegen` without extras (numpy 2,
the newest pyarrow, another Python; and the oldest versions pyproject.toml allows) reads a
dataset built here, and decodes every array exactly as the build's own environment does.
The venvs are made by `make install-readers` (a step of `make test`)."""

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from scenegen import dataset

pytestmark = [pytest.mark.blender, pytest.mark.slow]

ROOT = Path(__file__).resolve().parents[1]
CLIENT = ROOT / "tests" / "clients" / "light_reader.py"
VENVS = {"newest": ROOT / ".venv-reader", "oldest": ROOT / ".venv-reader-oldest"}
# what the README says each is tested with (the Makefile makes them so)
CLAIMS = {"newest": {"python": "3.13.", "numpy": "2."},
          "oldest": {"python": "3.10.", "numpy": "1.26.", "pyarrow": "15."}}


def _python(name: str) -> Path:
    py = VENVS[name] / "bin" / "python"
    assert (VENVS[name] / ".installed").exists(), (
        f"{VENVS[name]} is missing: `make install-readers` (part of `make test`) makes it")
    return py


@pytest.mark.parametrize("name", sorted(VENVS))
def test_light_install_reads_the_dataset_exactly(name, tiny_build, tmp_path):
    _, out, *_ = tiny_build
    res = subprocess.run([str(_python(name)), str(CLIENT), str(out), str(tmp_path / "got.npz")],
                         capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert res.returncode == 0, res.stdout + res.stderr[-3000:]
    info = json.loads(res.stdout.strip().splitlines()[-1])
    for what, prefix in CLAIMS[name].items():
        assert info[what].startswith(prefix), (name, what, info)
    got = np.load(tmp_path / "got.npz")
    ds = dataset.open(out)
    b = ds.batch(np.arange(len(ds)))
    assert info["samples"] == len(ds)
    for key, v in b.items():
        if not isinstance(v, list):
            assert np.array_equal(got[key], v), key
    assert np.array_equal(got["raw_depth"], ds.batch(np.arange(len(ds)), raw_depth=True)["depth"])
    for j, mid in enumerate(info["models"]):
        for k in (80, 168):
            assert np.array_equal(got[f"dv{k}_{j}"], ds.depth_views(mid, k)), (mid, k)


def test_light_install_tools_say_what_is_missing(tiny_build):
    _, out, *_ = tiny_build
    scenegen = VENVS["newest"] / "bin" / "scenegen"
    _python("newest")
    st = subprocess.run([str(scenegen), "status", str(out)], capture_output=True, text=True)
    assert st.returncode == 0 and "complete" in st.stdout, st.stdout + st.stderr
    for cmd, extra in ((["build", "--scenes", "1"], "build"), (["plan"], "build"),
                       (["run-shard", str(out), "--index", "0"], "build"),
                       (["models", "ingest", str(out), "--out", str(out)], "build"),
                       (["models", "generate", "--out", str(out)], "build"),
                       (["materials", "preview"], "build"), (["qa", str(out)], "qa")):
        res = subprocess.run([str(scenegen), *cmd], capture_output=True, text=True)
        assert res.returncode == 2, (cmd, res.stdout, res.stderr)
        lines = res.stderr.strip().splitlines()
        assert len(lines) == 1 and f'pip install "scenegen[{extra}]"' in lines[0], (cmd, lines)
        assert "Traceback" not in res.stderr

