"""The recipe benchmark: each named recipe built, the paper's network trained on it with the
symmetry-aware and the naive margin from several seeds, and scored on test sets whose objects
no training set contains (benchmarks/teach.py is its command line; README "What the data
teaches").

A recipe is a build config (look, preset, config overrides) plus a catalog (generated: a
count, a seed and a family set, with the generator's exact labels or with labels the ingest
estimates; or a folder of CAD files) plus a crop budget. A test set is the same, or any
dataset a user passes. Everything a run makes lives under ROOT:

    ROOT/catalogs/KEY/          generated parts and their labels (KEY: what made them)
    ROOT/builds/KEY/            a scenegen dataset per recipe (KEY: config hash + catalog);
                                grown until it has the crop budget, resumed when stopped
    ROOT/results/NAME.json      one trained network's scores (resume: a finished one is kept)
    ROOT/teach.json             the table's figures

Builds run as `python -m scenegen build` processes (their own resume rules apply), so a run
stopped anywhere resumes where it stood; a second run reuses every build and result whose
inputs are unchanged.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .scoring import ceiling, chance, top_k


# The generator's families: the 20 the catalog had before the wider ones (issue 34), and a
# fixed fifth of the wider ones held out of every training catalog (the unseen families).
def _families() -> tuple[list[str], list[str], list[str]]:
    from ..catalog import generate

    names = list(generate.FAMILIES)
    core = names[:20]
    wider = names[20:]
    held = [f for i, f in enumerate(wider) if i % 5 == 2]
    return core, [f for f in names if f not in held], held


@dataclass(frozen=True)
class Catalog:
    """Generated parts (`parts` of `families`, `seed`), or a folder of CAD files (`folder`,
    with `labels_file` or none); `labels`: "exact" (the generator's, or the folder's file)
    or "estimated" (ingest without labels: the symmetry estimator's)."""

    parts: int = 200
    families: str = "trained"  # "trained" (all but the held-out), "core20", "held-out"
    seed: int = 0
    labels: str = "exact"
    folder: str | None = None
    labels_file: str | None = None

    def key(self) -> str:
        return _digest(dataclasses.asdict(self))


@dataclass(frozen=True)
class Recipe:
    """A named build: its catalog, look, preset, crop budget and any other config values."""

    name: str
    catalog: Catalog = Catalog()
    look: str = "paper"
    preset: str = "preview"
    crops: int = 1500
    sets: tuple[str, ...] = ()  # more SECTION.FIELD=VALUE
    seed: int = 0  # the dataset seed
    dataset: str | None = None  # an existing dataset instead of a build (tests, --test)
    split_file: str | None = None  # with `split`: only that split's objects of the dataset
    split: str | None = None

    def config_sets(self) -> list[str]:
        return [f"scene.look={self.look}", "labels.depth_view_size=32", "crops.size=64",
                *CAMERAS, *self.sets]


# 4 cameras a scene (3 oblique, 1 overhead) instead of the recipe's 17, in every recipe and
# test set of the benchmark: a crop budget then shows about 4x the parts (measured on 100
# generated parts at preview: 430 crops of 20 scenes showed 65 parts, 548 crops of 5 scenes
# with 17 cameras 27), and a crop costs less (124 crops a minute on 2 cores against 96-104).
# What a network learns to generalise from is parts, not views of the same parts.
CAMERAS = ("cameras.n_oblique=3", "cameras.n_overhead=1")


# the headline's crop budget a train recipe. From the rates measured here (2026-12-20:
# 0.62 s a crop at preview, 1.4 s a part to ingest, 0.27 s a training step) the table is
# about 4 hours on 2 cores (65 min rendering, 36 ingesting, 130 training), over its 3-hour
# target: training dominates
HEADLINE_CROPS = 600


# what the headline table trains on and tests with (README "What the data teaches")
def headline() -> tuple[list[Recipe], list[Recipe]]:
    trained = [Recipe(f"{look}-{n}", Catalog(parts=n, seed=1), look=look, crops=HEADLINE_CROPS)
               for look in ("paper", "varied") for n in (50, 200, 800)]
    trained += [Recipe("paper-200-core20", Catalog(parts=200, families="core20", seed=1),
                       crops=HEADLINE_CROPS),
                Recipe("paper-200-estimated", Catalog(parts=200, seed=1, labels="estimated"),
                       crops=HEADLINE_CROPS)]
    return trained, _tests(("paper", "varied"), crops=300)


def quick() -> tuple[list[Recipe], list[Recipe]]:
    """The --quick subset (at most 30 minutes on 2 cores): the paper look at 100 parts and 400
    crops, tested on the paper look (with the varied look too it took 36 min: 2026-12-20)."""
    trained = [Recipe("paper-100", Catalog(parts=100, seed=1), crops=400)]
    return trained, _tests(("paper",), parts=24, crops=300)


def _tests(looks, parts: int = 40, crops: int = 500) -> list[Recipe]:
    out = [Recipe(f"unseen-families-{look}", Catalog(parts=parts, families="held-out", seed=901),
                  look=look, crops=crops, seed=901) for look in looks]
    out.append(Recipe("held-out-parts-paper", Catalog(parts=parts, seed=902), crops=crops,
                      seed=902))
    return out


def presets(crops: int = 1000) -> tuple[list[Recipe], list[Recipe]]:
    """Train sets at each preset against test sets at one fixed preset (preview)."""
    cat = Catalog(parts=200, seed=1)
    trained = [Recipe(f"preset-{name}", cat, preset=p, crops=crops, sets=s) for name, p, s in (
        ("preview", "preview", ()), ("default", "default", ()),
        ("default-cc-fast", "default", ("render.region=crop_cameras",
                                        "render.denoise_prefilter=FAST",
                                        "render.denoise_quality=BALANCED")),
        ("baseline", "baseline", ()))]
    return trained, _tests(("paper",))


# ---- building -------------------------------------------------------------------------------

def _digest(doc) -> str:
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:12]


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
    core, trained, held = _families()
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
INGESTED = ("cache", "models", "collision", "obj_ids.json")


# scenes a shard (the --quick run of 2026-12-19 was measured with it)
SHARD_SIZE = 5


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
    has it: the scene count is not in the config hash, so a grown build keeps its shards)."""
    if r.dataset is not None:
        from .. import dataset

        n = len(dataset.open(r.dataset, split=r.split, split_file=r.split_file))
        return Built(r, Path(r.dataset), n, float("nan"), 0.0, r.split_file, r.split)
    models, labels = catalog_folder(root, r.catalog)
    key = _digest({"catalog": r.catalog.key(), "sets": r.config_sets(), "preset": r.preset,
                   "seed": r.seed, "shard_size": SHARD_SIZE})
    out = root / "builds" / key
    meta_path = out.parent / f"{key}.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"wall_s": 0.0}
    shared = root / "ingest" / _digest({"catalog": r.catalog.key(), "sets": [
        x for x in r.config_sets() if x.startswith(("catalog.", "labels."))]})
    if not out.exists() and shared.exists():  # the same catalog ingested for another recipe
        _copy_ingested(shared, out)

    # measured at preview: about 22 crops a scene of generated parts (CAMERAS, 3 to 8
    # parts); a build short of its budget grows by what it lacks, in whole shards (growing
    # then adds shards, and never rebuilds one for a longer range)
    def whole(x: float) -> int:
        return max(1, -(-int(x) // SHARD_SIZE)) * SHARD_SIZE

    scenes = meta.get("scenes") or whole(-(-r.crops // 20))
    while True:
        n = _crops_in(out)
        if n >= r.crops:
            break
        if meta.get("scenes") == scenes and n:  # built at this size and still short: grow
            scenes = whole(scenes * max(1.25, 1.1 * r.crops / n) + 1)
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
    meta.setdefault("cores", os.cpu_count())
    if not shared.exists():  # ingest cache files (by content and settings) for the next recipe
        tmp = shared.with_name(shared.name + ".tmp")
        shutil.rmtree(tmp, ignore_errors=True)
        _copy_ingested(out, tmp)
        tmp.rename(shared)
    return Built(r, out, n, meta["wall_s"] * meta["cores"] / 3600.0, meta["wall_s"])


def _copy_ingested(src: Path, dst: Path) -> None:
    """The INGESTED files and folders of `src` copied into `dst` (created)."""
    dst.mkdir(parents=True, exist_ok=True)
    for name in INGESTED:
        if (src / name).is_dir():
            shutil.copytree(src / name, dst / name)
        elif (src / name).exists():
            shutil.copy2(src / name, dst / name)


def _crops_in(out: Path) -> int:
    if not (out / "manifest.json").exists():
        return 0
    from .. import dataset

    try:
        return len(dataset.open(out))
    except Exception:  # stale or unfinished shards: the next build command rebuilds them
        return 0


# ---- training and scoring -------------------------------------------------------------------

@dataclass
class Settings:
    """How each network is trained: `steps` steps; with `val_fraction` > 0, at most that,
    stopped by the paper's rule on that fraction of the training set's parts held out of its
    fitting (scored every `eval_every` steps by the margin's own distances; `patience`
    scores without a new best stop it, and the best network is scored).

    The rule is off by default: on the quick run of 2026-12-20 (100 parts, 400 crops: about
    10 validation parts, 60 crops) the validation score was noise that peaked at step
    100-500, and the networks it kept scored below chance on held-out parts (R@20 36.0
    against 40.1; benchmarks/results/teach-quick-2026-12-20.json)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int = 600
    batch: int = 32
    models_per_step: int = 4
    lr: float = 3e-4
    size: int = 32
    n_views: int = 80
    val_fraction: float = 0.0
    eval_every: int = 100
    patience: int = 4


def load_set(b: Built, s: Settings, budget: int | None, seed: int = 0):
    from . import data

    return data.load(b.path, size=s.size, n_views=s.n_views, budget=budget, seed=seed,
                     split=b.split, split_file=b.split_file)


def run(root: str | Path, recipes: list[Recipe], tests: list[Recipe], settings: Settings,
        workers: int | None = None, progress=print, shuffled: bool = False) -> dict:
    """Build, train, score; returns (and writes to ROOT/teach.json) every figure. Results of
    trainings already done with the same inputs are read back, not trained again.
    `shuffled`: train on view labels shuffled across crops (a network that must score at
    chance: the harness's own check)."""
    from . import network

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    stages: dict[str, float] = {"build_s": 0.0, "load_s": 0.0, "train_s": 0.0, "score_s": 0.0}
    t0 = time.perf_counter()
    built = {r.name: build(root, r, workers, progress) for r in [*recipes, *tests]}
    stages["build_s"] = round(time.perf_counter() - t0, 1)
    t0 = time.perf_counter()
    test_sets, test_info = {}, {}
    train_sha: set[str] = set()
    train_sets = {}
    for r in recipes:
        train_sets[r.name] = load_set(built[r.name], settings, r.crops)
        train_sha |= set(train_sets[r.name].sha256)
    for r in tests:
        ts = load_set(built[r.name], settings, r.crops)
        overlap = np.isin(np.asarray(ts.sha256, dtype=object)[ts.model], list(train_sha))
        if overlap.any():  # a user's test set sharing objects with a training set
            progress(f"  test {r.name}: {int(overlap.sum())} crops of objects a training set "
                     f"holds are left out")
            ts = ts.subset(np.nonzero(~overlap)[0])
        test_sets[r.name] = ts
        k = top_k(settings.n_views)
        deg = np.degrees(ts.sym_dist)
        sym = ts.symmetric_rows()
        parts = {"all": np.ones(len(ts), bool), "symmetric": sym, "asymmetric": ~sym}
        test_info[r.name] = {"crops": len(ts), "models": len(ts.models),
                             "symmetric_crops": int(sym.sum()),
                             "chance": {p: chance(deg[m], k) for p, m in parts.items()},
                             "ceiling": {p: ceiling(deg[m]) for p, m in parts.items()}}
    stages["load_s"] = round(time.perf_counter() - t0, 1)
    rows = []
    for r in recipes:
        for margin in network.MARGINS:
            for seed in settings.seeds:
                res = _trained(root, r, built[r.name], train_sets[r.name], test_sets, margin,
                               seed, settings, shuffled, progress, stages)
                rows.append(res)
    doc = {"settings": dataclasses.asdict(settings), "stages_s": stages,
           "recipes": {r.name: {"recipe": dataclasses.asdict(r), "crops": len(train_sets[r.name]),
                                "models": len(train_sets[r.name].models),
                                "core_hours": built[r.name].core_hours,
                                "build_wall_s": round(built[r.name].build_s, 1)}
                       for r in recipes},
           "tests": test_info, "runs": rows, "table": table(rows, recipes, tests, built),
           "machine": {"cores": os.cpu_count(), "device": str(network.device())},
           "date": time.strftime("%Y-%m-%d")}
    (root / "teach.json").write_text(json.dumps(doc, indent=1, default=float))
    return doc


def _trained(root: Path, r: Recipe, b: Built, train_set, test_sets: dict, margin: str,
             seed: int, s: Settings, shuffled: bool, progress, stages: dict) -> dict:
    from . import network

    inputs = {"recipe": dataclasses.asdict(r), "build": str(b.path), "crops": len(train_set),
              "margin": margin, "seed": seed, "settings": dataclasses.asdict(s),
              "shuffled": shuffled, "tests": {k: len(v) for k, v in test_sets.items()}}
    path = result_path(root, r.name, margin, seed, shuffled)
    name = path.stem
    if path.exists():
        done = json.loads(path.read_text())
        if done.get("inputs") == json.loads(json.dumps(inputs)):
            return done
    # the parts held out for validation, then (the harness's own check) the fitted crops'
    # view labels shuffled; every score is of the true labels
    fit, val = (train_set.hold_out(s.val_fraction, seed) if s.val_fraction > 0
                else (train_set, None))
    data = fit
    if shuffled:
        perm = np.random.default_rng(seed).permutation(len(data))
        data = dataclasses.replace(data, sym_dist=data.sym_dist[perm],
                                   naive_dist=data.naive_dist[perm])
    net, info = network.train(data, margin, seed=seed, steps=s.steps, batch=s.batch,
                              models_per_step=s.models_per_step, lr=s.lr, val=val,
                              eval_every=s.eval_every, patience=s.patience)
    stages["train_s"] = round(stages["train_s"] + info["seconds"], 1)
    t0 = time.perf_counter()
    scores = {"train": network.evaluate(net, fit)}
    if val is not None and len(val):
        scores["val"] = network.evaluate(net, val)
    for k, ts in test_sets.items():
        scores[k] = network.evaluate(net, ts)
    stages["score_s"] = round(stages["score_s"] + time.perf_counter() - t0, 1)
    res = {"inputs": inputs, "recipe": r.name, "margin": margin, "seed": seed,
           "train": info, "scores": scores}
    path.parent.mkdir(parents=True, exist_ok=True)
    network.save(net, path.with_suffix(".pt"))  # for `teach.py --examples`
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(res, indent=1, default=float))
    tmp.replace(path)
    progress(f"  {name}: train {info['seconds']:.0f} s, "
             + ", ".join(f"{k} R@20 {100 * v['all']['R@20']:.1f}" for k, v in scores.items()))
    return res


def result_path(root: str | Path, recipe: str, margin: str, seed: int,
                shuffled: bool = False) -> Path:
    """ROOT/results/RECIPE-MARGIN-SEED[-shuffled].json: one trained network's scores (its
    weights beside it, .pt)."""
    name = f"{recipe}-{margin}-{seed}" + ("-shuffled" if shuffled else "")
    return Path(root) / "results" / f"{name}.json"


def trained_net(root: str | Path, recipe: str, margin: str, seed: int, size: int):
    """The network `run` trained for (recipe, margin, seed), read back from ROOT/results."""
    from . import network

    path = result_path(root, recipe, margin, seed).with_suffix(".pt")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no trained network (run the table first)")
    return network.load(path, size)


def _spread(values: list[float]) -> dict:
    v = [x for x in values if x == x]
    if not v:
        return {"mean": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {"mean": float(np.mean(v)), "min": float(min(v)), "max": float(max(v)), "n": len(v)}


def table(runs: list[dict], recipes: list[Recipe], tests: list[Recipe], built: dict) -> list[dict]:
    """One row per train recipe x test set x margin: each metric's mean and range over the
    seeds, for all test crops and for the symmetric and asymmetric ones apart."""
    rows = []
    for r in recipes:
        for t in ["train", *[t.name for t in tests]]:
            for margin in ("symmetry-aware", "naive"):
                mine = [x for x in runs if x["recipe"] == r.name and x["margin"] == margin]
                row = {"recipe": r.name, "test": t, "margin": margin, "seeds": len(mine),
                       "core_hours": built[r.name].core_hours}
                for part in ("all", "symmetric", "asymmetric"):
                    for m in ("R@20", "R@40", "d_rot_avg"):
                        row[f"{part}:{m}"] = _spread([x["scores"][t][part][m] for x in mine])
                rows.append(row)
    return rows


def format_table(doc: dict) -> str:
    """The table a person reads: R@ in percent, mean [min-max] over the seeds."""
    def cell(s, pct=True):
        if s["n"] == 0:
            return "-"
        f = 100.0 if pct else 1.0
        return f"{f * s['mean']:.1f} [{f * s['min']:.1f}-{f * s['max']:.1f}]"

    head = ("| train recipe | test set | margin | R@20 | R@40 | d_rot,avg | R@20 symmetric | "
            "R@20 asymmetric | chance R@20 (sym / asym) | ceiling R@20 | train core-h |")
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for row in doc["table"]:
        if row["test"] == "train":
            continue
        ch = doc["tests"][row["test"]]["chance"]
        lines.append(
            f"| {row['recipe']} | {row['test']} | {row['margin']} | {cell(row['all:R@20'])} | "
            f"{cell(row['all:R@40'])} | {cell(row['all:d_rot_avg'], False)} | "
            f"{cell(row['symmetric:R@20'])} | {cell(row['asymmetric:R@20'])} | "
            f"{100 * ch['all']['R@20']:.1f} ({100 * ch['symmetric']['R@20']:.1f} / "
            f"{100 * ch['asymmetric']['R@20']:.1f}) | "
            f"{100 * doc['tests'][row['test']].get('ceiling', ch)['all']['R@20']:.1f} | "
            f"{row['core_hours']:.3f} |")
    return "\n".join(lines)


def findings(doc: dict) -> list[str]:
    """The paper's claims and the targets, read off the table: one line each, with the
    numbers that decide it."""
    rows = {(x["recipe"], x["test"], x["margin"]): x for x in doc["table"]}
    out = []

    def r20(recipe, test, margin, part="all"):
        return rows[(recipe, test, margin)][f"{part}:R@20"]

    def apart(a, b) -> str:
        return ("ranges apart" if a["min"] > b["max"] or b["min"] > a["max"]
                else "ranges overlap")

    for recipe in doc["recipes"]:
        fits = [x for x in doc["runs"] if x["recipe"] == recipe
                and x["margin"] == "symmetry-aware"]
        if fits:
            tr = _spread([x["scores"]["train"]["all"]["R@20"] for x in fits])
            steps = [x["train"].get("best_step", x["train"]["steps"]) for x in fits]
            out.append(f"{recipe}: its own training crops R@20 {100 * tr['mean']:.1f} "
                       f"[{100 * tr['min']:.1f}-{100 * tr['max']:.1f}] (symmetry-aware; best "
                       f"validation step {min(steps)}-{max(steps)}): what it fits, against "
                       f"what it generalises below")
        for test, info in doc["tests"].items():
            sa, nv = r20(recipe, test, "symmetry-aware", "symmetric"), r20(recipe, test, "naive",
                                                                           "symmetric")
            if sa["n"] and info["symmetric_crops"]:
                verdict = "beats" if sa["min"] > nv["max"] else "does not beat"
                out.append(f"{recipe} on {test}, symmetric parts: symmetry-aware "
                           f"{100 * sa['mean']:.1f} [{100 * sa['min']:.1f}-{100 * sa['max']:.1f}] "
                           f"{verdict} naive {100 * nv['mean']:.1f} [{100 * nv['min']:.1f}-"
                           f"{100 * nv['max']:.1f}] ({apart(sa, nv)})")
            if test.startswith("unseen-families"):
                a = r20(recipe, test, "symmetry-aware")
                c = info["chance"]["all"]["R@20"]
                ok = a["mean"] - c >= 0.20
                out.append(f"{recipe} on {test}: R@20 {100 * a['mean']:.1f} is "
                           f"{100 * (a['mean'] - c):+.1f} points over chance {100 * c:.1f} "
                           f"(target +20: {'met' if ok else 'NOT met'})")
    return out
