"""The recipe benchmark's builds: a recipe's catalog generated (or of new shapes: novelty.py)
and its dataset built by `python -m scenegen` processes, grown until it has its crop budget.

Everything a run makes lives under ROOT:

    ROOT/catalogs/KEY/          generated parts and their labels (KEY: what made them)
    ROOT/ingest/KEY/            an ingested catalog, shared by the builds that use it
    ROOT/builds/KEY/            a scenegen dataset per recipe (KEY: config + catalog);
                                grown until it has the crop budget, resumed when stopped
    ROOT/results/NAME.json      one trained network's scores (runs.py; resume: a finished
                                one is kept)
    ROOT/teach.json             the table's figures

A build's own resume rules apply, so a run stopped anywhere resumes where it stood; a second
run reuses every build and result whose inputs are unchanged.
"""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .recipes import NOVELTY_CANDIDATES, NOVELTY_REFERENCES, Catalog, Recipe, digest, families


def _run(argv: list, log: Path) -> None:
    """`python -m scenegen ARGV`, its output appended to `log`; RuntimeError naming the log
    when it fails (exit 1 with samples is a build with a few failed scenes: accepted)."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "a") as f:
        f.write(f"\n$ scenegen {' '.join(map(str, argv))}\n")
        f.flush()
        res = subprocess.run([sys.executable, "-m", "scenegen", *map(str, argv)], stdout=f,
                             stderr=subprocess.STDOUT)
    if res.returncode not in (0, 1):
        raise RuntimeError(f"scenegen {argv[0]} failed ({res.returncode}): see {log}")


def catalog_folder(root: Path, cat: Catalog) -> tuple[Path, Path | None]:
    """(models folder, labels file or None) of a catalog, generating it once."""
    if cat.folder is not None:
        return Path(cat.folder), Path(cat.labels_file) if cat.labels_file else None
    if cat.new_shapes:  # drawn from more candidates, kept where no training part is near
        from . import novelty

        d = root / "catalogs" / dataclasses.replace(cat, labels="exact").key()
        labels = d / "symmetry_labels.json"
        if not labels.exists():
            cand, _ = catalog_folder(root, dataclasses.replace(
                cat, parts=cat.parts * NOVELTY_CANDIDATES, new_shapes=False))
            refs = [catalog_folder(root, c)[0] for c in NOVELTY_REFERENCES]
            tmp = d.with_name(d.name + ".tmp")
            shutil.rmtree(tmp, ignore_errors=True)
            novelty.select_new(cand, refs, cat.parts, tmp)
            shutil.rmtree(d, ignore_errors=True)
            tmp.rename(d)
        return d, (labels if cat.labels == "exact" else None)
    core, trained, held = families()
    fam = {"trained": trained, "core20": core, "held-out": held}[cat.families]
    spec = dataclasses.replace(cat, labels="exact")  # the parts do not depend on the labels
    d = root / "catalogs" / spec.key()
    labels = d / "symmetry_labels.json"
    if not labels.exists():
        shutil.rmtree(d, ignore_errors=True)
        _run(["models", "generate", "--count", cat.parts, "--seed", cat.seed, "--families",
              ",".join(fam), "--out", d], root / "logs" / f"catalog-{spec.key()}.log")
    return d, (labels if cat.labels == "exact" else None)


# what a build's ingest leaves that another build of the same catalog (and [catalog], [labels]
# settings) finds in its cache instead of ingesting again: records by content and settings,
# meshes, collision shapes, depth views by mesh content, the obj_id registry
INGESTED = ("cache", "models", "collision", "depth_views", "obj_ids.json")

SHARD_SIZE = 10  # scenes a shard
GROWTH_ROUNDS = 6  # a build short of its budget grows at most this many times, then stops


@dataclass
class Built:
    recipe: Recipe
    path: Path
    crops: int
    core_hours: float
    build_s: float
    split_file: str | None = None
    split: str | None = None


def build(root: Path, r: Recipe, workers: int | None = None, progress=print) -> Built:
    """The recipe's dataset with at least its crop budget (grown by more scenes until it
    has it: the scene count is not in the config hash, so a grown build keeps its shards);
    RuntimeError when GROWTH_ROUNDS rounds did not reach it (a catalog whose parts are
    rarely visible, a config that renders no crop)."""
    if r.dataset is not None:
        from .. import dataset

        n = len(dataset.open(r.dataset, split=r.split, split_file=r.split_file))
        return Built(r, Path(r.dataset), n, float("nan"), 0.0, r.split_file, r.split)
    models, labels = catalog_folder(root, r.catalog)
    key = digest({"catalog": r.catalog.key(), "sets": r.config_sets(), "preset": r.preset,
                   "seed": r.seed, "shard_size": SHARD_SIZE})
    out = root / "builds" / key
    meta_path = out.parent / f"{key}.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"wall_s": 0.0}
    shared = root / "ingest" / digest({"catalog": r.catalog.key(), "sets": [
        x for x in r.config_sets() if x.startswith(("catalog.", "labels.", "output.images"))]})
    if not out.exists() and shared.exists():  # the same catalog ingested for another recipe
        _copy_ingested(shared, out)

    n = _grow(root, r, out, key, meta, models, labels, workers, progress)
    meta.setdefault("cores", os.cpu_count())
    if not shared.exists():  # ingest cache files (by content and settings) for the next build
        tmp = shared.with_name(shared.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        _copy_ingested(out, tmp)
        tmp.rename(shared)
    return Built(r, out, n, meta["wall_s"] * meta["cores"] / 3600.0, meta["wall_s"])


def _whole(x: float) -> int:
    """x scenes rounded up to whole shards (at least one)."""
    return max(1, -(-int(x) // SHARD_SIZE)) * SHARD_SIZE


def _grow(root: Path, r: Recipe, out: Path, key: str, meta: dict, models: Path,
          labels: Path | None, workers: int | None, progress) -> int:
    """`scenegen build` of OUT until it has the recipe's crops; returns them. About 20
    crops a scene of generated parts (CAMERAS, 3 to 8 parts); a build short of its budget
    grows by what it lacks, in whole shards (growing then adds shards, and never rebuilds
    one for a longer range). `meta` (ROOT/builds/KEY.json) gains the scenes and the wall
    time."""
    meta_path = out.parent / f"{key}.json"
    scenes = meta.get("scenes") or _whole(-(-r.crops // 19))
    for _ in range(GROWTH_ROUNDS + 1):
        n = crops_in(out)
        if n >= r.crops:
            return n
        if meta.get("scenes") == scenes and n:  # built at this size and still short: grow
            scenes = _whole(scenes * max(1.1, 1.05 * r.crops / n) + 1)
        progress(f"  build {r.name}: {scenes} scenes ({n} crops so far, {r.crops} wanted)")
        argv = ["build", "--models", models, "--out", out, "--scenes", scenes, "--preset",
                r.preset, "--seed", r.seed, "--shard-size", SHARD_SIZE]
        if labels is not None:
            argv += ["--labels", labels]
        if workers:
            argv += ["--workers", workers]
        for s in r.config_sets():
            argv += ["--set", s]
        t0 = time.perf_counter()
        _run(argv, root / "logs" / f"build-{key}.log")
        meta["wall_s"] += time.perf_counter() - t0
        meta.update({"scenes": scenes, "recipe": r.name, "cores": os.cpu_count()})
        meta_path.write_text(json.dumps(meta, indent=1))
    raise RuntimeError(f"build {r.name}: {n} crops after {GROWTH_ROUNDS} rounds of "
                       f"growth, {r.crops} wanted; see {root / 'logs' / f'build-{key}.log'}")


def _copy_ingested(src: Path, dst: Path) -> None:
    """The INGESTED files and folders of `src` copied into `dst` (created)."""
    dst.mkdir(parents=True, exist_ok=True)
    for name in INGESTED:
        if (src / name).is_dir():
            shutil.copytree(src / name, dst / name)
        elif (src / name).exists():
            shutil.copy2(src / name, dst / name)


def crops_in(out: Path) -> int:
    """The crops a build folder serves now: 0 where there is no dataset yet, or its shards
    are stale or unfinished (the next build command rebuilds them)."""
    from .. import dataset
    from ..errors import ScenegenError

    if not (out / "manifest.json").exists():
        return 0
    try:
        return len(dataset.open(out))
    except (ScenegenError, FileNotFoundError):
        return 0


