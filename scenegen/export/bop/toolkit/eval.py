"""`scenegen export bop-eval`: BOP's 2019 pose evaluation (VSD, MSSD, MSPD and their average
recall, as the toolkit's scripts/eval_bop19_pose.py computes them) of results files against
a scenegen BOP export, by the toolkit's own eval_calc_errors.py and eval_calc_scores.py,
unedited, with the export registered for that run and its VSD delta set.

eval_bop19_pose.py itself cannot score a dataset it does not list: its VSD deltas are a
dictionary in the script (`KeyError` for any other name). This runs the same commands it
would, with the same parameters (its `p`), and writes the same
EVAL/RESULT_NAME/scores_bop19.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ....errors import UsageError
from ..params import PARAMS

DRIVER = Path(__file__).with_name("eval_driver.py")
VSD_DELTA = 15  # mm: the loader's (dataset_loader.VSD_DELTA), most BOP datasets'
ERRORS = ("vsd", "mssd", "mspd")
# eval_bop19_pose.py's parameters (thresholds, taus, n_top, visibility, symmetry step)
N_TOP = -1
VSD_TAUS = [float(x) for x in np.arange(0.05, 0.51, 0.05)]
CORRECT_TH = {"vsd": [float(x) for x in np.arange(0.05, 0.51, 0.05)],
              "mssd": [float(x) for x in np.arange(0.05, 0.51, 0.05)],
              "mspd": [float(x) for x in np.arange(5, 51, 5)]}
VISIB_GT_MIN = -1
MAX_SYM_DISC_STEP = 0.01
TARGETS = "test_targets_bop19.json"


def toolkit_of(python: str) -> Path:
    """The toolkit checkout a Python imports bop_toolkit_lib from (its scripts/ beside it)."""
    try:
        run = subprocess.run([python, "-c", "import bop_toolkit_lib, os; print(os.path.dirname("
                              "os.path.dirname(os.path.abspath(bop_toolkit_lib.__file__))))"],
                             capture_output=True, text=True, timeout=120)
    except OSError as exc:
        raise UsageError(f"--python {python}: cannot run it ({exc})") from None
    if run.returncode:
        raise UsageError(f"--python {python}: it cannot import bop_toolkit_lib. Install the "
                         f"toolkit into that Python: pip install -e bop_toolkit/ (its "
                         f"checkout); last line: {run.stderr.strip().splitlines()[-1:]}")
    lines = run.stdout.strip().splitlines()
    if not lines or not Path(lines[-1]).is_dir():
        raise UsageError(f"--python {python}: it ran but did not say where bop_toolkit_lib is "
                         f"(is it a Python? it printed {run.stdout.strip()[:80]!r}); give the "
                         f"Python of a venv with the toolkit installed (pip install -e "
                         f"bop_toolkit/)")
    root = Path(lines[-1])
    if not (root / "scripts" / "eval_calc_errors.py").is_file():
        raise UsageError(f"--python {python}: its bop_toolkit_lib is installed from {root}, "
                         f"which has no scripts/eval_calc_errors.py; install the toolkit from "
                         f"its checkout with pip install -e (not pip install .)")
    return root


def dataset_of(result: Path) -> str:
    """The dataset a BOP results file names: METHOD_DATASET-SPLIT[-TYPE][_ID].csv."""
    parts = result.name.split(".")[0].split("_")
    if len(parts) < 2 or "-" not in parts[1]:
        raise UsageError(f"{result}: not a BOP results file name "
                         f"(METHOD_DATASET-SPLIT[-TYPE].csv, e.g. mine_{{dataset}}-train-pbr.csv)")
    return parts[1].split("-")[0]


def evaluate(dest: Path, results: list[Path], python: str, eval_dir: Path | None = None,
             errors: tuple[str, ...] = ERRORS, workers: int = 1,
             renderer: str = "vispy") -> dict[str, dict]:
    """Each results file scored against the export DEST: {result name: scores_bop19 dict}
    (bop19_average_recall_{vsd,mssd,mspd}, bop19_average_recall when all three are asked,
    bop19_average_time_per_image). The errors and scores are in EVAL/RESULT_NAME/ (default
    DEST/../bop_eval), as eval_bop19_pose.py leaves them."""
    dest = Path(dest).resolve()
    if not (dest / PARAMS).is_file():
        raise UsageError(f"{dest}: not a scenegen BOP export (no {PARAMS}); write one with "
                         f"scenegen export bop DATASET {dest}")
    bad = [e for e in errors if e not in ERRORS]
    if bad or not errors:
        raise UsageError(f"--errors {','.join(errors)}: choose from {','.join(ERRORS)}")
    name = dest.name
    for r in map(Path, results):
        if not r.is_file():
            raise UsageError(f"{r}: no such results file")
        if dataset_of(r) != name:
            raise UsageError(f"{r}: it names dataset {dataset_of(r)!r}; this export is "
                             f"{name!r} (BOP's results files are METHOD_{name}-train[-pbr].csv)")
    tk = toolkit_of(python)
    eval_dir = Path(eval_dir or dest.parent / "bop_eval").resolve()
    eval_dir.mkdir(parents=True, exist_ok=True)
    env = toolkit_env(python, dest.parent, BOP_EVAL_PATH=str(eval_dir))
    out = {}
    for r in map(Path, results):
        result_name = r.name.split(".")[0]
        t0 = time.perf_counter()
        run_scripts(python, _commands(tk, dest, r, eval_dir, errors, workers, renderer),
                    [dest], eval_dir / "bop_eval.log", env, cwd=tk)
        scores = _scores(eval_dir / result_name, errors, r)
        scores["seconds"] = round(time.perf_counter() - t0, 1)
        (eval_dir / result_name / "scores_bop19.json").write_text(json.dumps(scores, indent=2))
        out[result_name] = scores
    return out


def error_dirs(error: str) -> list[str]:
    """The toolkit's folder names of an error's results (misc.get_error_signature)."""
    base = f"error={error}_ntop={N_TOP}"
    if error != "vsd":
        return [base]
    return [f"{base}_delta={VSD_DELTA:.3f}_tau={tau:.3f}" for tau in VSD_TAUS]


def _commands(tk: Path, dest: Path, result: Path, eval_dir: Path, errors, workers: int,
              renderer: str) -> list:
    scripts = tk / "scripts"
    common = [f"--eval_path={eval_dir}", f"--datasets_path={dest.parent}",
              f"--targets_filename={TARGETS}"]
    result_name = result.name.split(".")[0]
    cmds = []
    for e in errors:
        args = [f"--n_top={N_TOP}", f"--error_type={e}", f"--result_filenames={result.name}",
                f"--renderer_type={renderer}", f"--results_path={result.resolve().parent}",
                f"--max_sym_disc_step={MAX_SYM_DISC_STEP}", "--skip_missing=1",
                f"--num_workers={workers}", *common]
        if e == "vsd":
            args += [f"--vsd_deltas={dest.name}:{VSD_DELTA}",
                     f"--vsd_taus={','.join(map(str, VSD_TAUS))}",
                     "--vsd_normalized_by_diameter=True"]
        cmds.append([str(scripts / "eval_calc_errors.py"), args])
        for d in error_dirs(e):
            for th in CORRECT_TH[e]:
                cmds.append([str(scripts / "eval_calc_scores.py"),
                             [f"--error_dir_paths={result_name}/{d}", f"--visib_gt_min={VISIB_GT_MIN}",
                              f"--correct_th_{e}={th}", *common]])
    return cmds


def toolkit_env(python: str, datasets: Path, **extra: str) -> dict:
    """The environment the toolkit's scripts run in: BOP_PATH, its Python's bin first on PATH
    (its scripts launch plain `python`), a headless EGL for its renderer unless set."""
    env = dict(os.environ, BOP_PATH=str(datasets), **extra,
               PATH=str(Path(python).parent) + os.pathsep + os.environ.get("PATH", ""))
    env.setdefault("EGL_PLATFORM", "surfaceless")
    return env


def run_scripts(python: str, cmds: list, exports: list[Path], log: Path,
                env: dict | None = None, cwd: Path | None = None) -> None:
    """The toolkit's scripts [(path, [args])] run in turn by its Python, unedited, with the
    exports registered (eval_driver.py); their output appended to `log`."""
    with tempfile.NamedTemporaryFile("w", suffix=".json", delete=False) as f:
        json.dump(cmds, f)
    try:
        with open(log, "a") as lf:
            run = subprocess.run([python, str(DRIVER), f.name,
                                  *[str(Path(e).resolve() / PARAMS) for e in exports]],
                                 env=env or toolkit_env(python, Path(exports[0]).resolve().parent),
                                 cwd=str(cwd) if cwd else None, stdout=lf,
                                 stderr=subprocess.STDOUT)
    finally:
        os.unlink(f.name)
    if run.returncode:
        tail = Path(log).read_text(errors="replace").strip().splitlines()[-15:]
        raise UsageError(f"the BOP toolkit failed (its log: {log}):\n" + "\n".join(tail))


def _scores(folder: Path, errors, result: Path) -> dict:
    """eval_bop19_pose.py's final scores from the scores files its commands wrote."""
    out = {}
    for e in errors:
        recalls = []
        for d in error_dirs(e):
            for th in CORRECT_TH[e]:
                path = folder / d / f"scores_th={th:.3f}_min-visib={VISIB_GT_MIN:.3f}.json"
                recalls.append(json.loads(path.read_text())["recall"])
        out[f"bop19_average_recall_{e}"] = float(np.mean(recalls))
    if all(e in errors for e in ERRORS):
        out["bop19_average_recall"] = float(np.mean([out[f"bop19_average_recall_{e}"]
                                                     for e in ERRORS]))
    out["bop19_average_time_per_image"] = _time_per_image(result)
    return out


def _time_per_image(result: Path) -> float:
    """The mean of the results' per-image times, -1 where any is missing (as the toolkit)."""
    times: dict[tuple, float] = {}
    for line in result.read_text().splitlines()[1:]:
        f = line.split(",")
        if len(f) >= 7:
            times[(f[0], f[1])] = float(f[6])
    if not times or min(times.values()) < 0:
        return -1.0
    return float(np.mean(list(times.values())))


def main_print(scores: dict[str, dict], stream=sys.stdout) -> None:
    for name, s in scores.items():
        print(f"{name}: " + ", ".join(f"{k.removeprefix('bop19_')} {v:.4f}" if isinstance(v, float)
                                      else f"{k} {v}" for k, v in s.items()), file=stream)
