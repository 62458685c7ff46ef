"""The recipe benchmark: recipes built, a pose network trained on each (`Learner`, several
seeds, with the symmetry-aware and the naive labels) and scored on four kinds of test set,
each with its exact chance level and its ceiling (benchmarks/teach.py is its command line;
README "What the data teaches"):

1. `seen-parts`: the training parts in scenes no training set holds (another dataset seed):
   what an industrial user who trains on synthetic scenes of their own parts gets;
2. `held-out-parts`: other parts of the trained families;
3. `unseen-families`: parts of families no training catalog has (a fixed fifth of the
   wider families);
4. any dataset a user passes (`--test DATASET[:SPLIT_FILE]`), crops of objects a training
   set holds left out by file digest.

A recipe is a build config (look, preset, config overrides) plus a catalog (generated: a
count, a seed and a family set, with the generator's exact labels or with labels the ingest
estimates; or a folder of CAD files) plus a crop budget. Its crops are cheap: the `learn`
preset renders each crop by its own camera at the network's 64 px (2 samples, no denoiser),
4 cameras a scene; the generator's exact labels are used as they are (no estimate), with
convex hulls as collision shapes (the ingest's V-HACD is 70 % of its time), and a catalog
ingested once is shared by every recipe and test set that uses it.

Everything a run makes lives under ROOT:

    ROOT/catalogs/KEY/          generated parts and their labels (KEY: what made them)
    ROOT/ingest/KEY/            an ingested catalog, shared by the builds that use it
    ROOT/builds/KEY/            a scenegen dataset per recipe (KEY: config + catalog);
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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import floors
from .scoring import ceiling, chance, top_k

MARGINS = ("symmetry-aware", "naive")  # the labels a network is trained with


# The generator's families: the 20 the catalog had before the wider ones (issue 34), and a
# fixed fifth of the wider ones held out of every training catalog (the unseen families).
def families() -> tuple[list[str], list[str], list[str]]:
    """(the 20 core families, every family a training catalog may draw, the held-out ones)."""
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

    parts: int = 300
    families: str = "trained"  # "trained" (all but the held-out), "core20", "held-out"
    seed: int = 0
    labels: str = "exact"
    folder: str | None = None
    labels_file: str | None = None
    new_shapes: bool = False  # only parts of new shapes against NOVELTY_REFERENCES (novelty.py)

    def key(self) -> str:
        d = dataclasses.asdict(self)
        if not self.new_shapes:
            d.pop("new_shapes")  # the keys of catalogs made before it stay as they were
        return _digest(d)


# the training catalogs a held-out set's parts must differ from in shape: the largest this
# benchmark trains on (the 300-part catalog of seed 1 is the first 300 of its 1,000) and the
# 20-family one; and how many candidates a held-out part is drawn from
NOVELTY_REFERENCES = (Catalog(parts=1000, seed=1), Catalog(parts=300, families="core20", seed=1))
NOVELTY_CANDIDATES = 16


# 4 cameras a scene (3 oblique, 1 overhead) instead of the recipe's 17: a crop budget then
# shows about 4x the parts (measured on 100 generated parts at preview: 430 crops of 20
# scenes showed 65 parts, 548 crops of 5 scenes with 17 cameras 27). What a network learns
# to generalise from is parts, not views of the same parts.
CAMERAS = ("cameras.n_oblique=3", "cameras.n_overhead=1")
# convex hulls as collision shapes (every part, whatever its concavity): V-HACD is 70 % of an
# ingest (40 generated parts: 11.2 s against 3.6 s on 2 cores); the parts settle on their
# hulls' faces
FAST_COLLISION = ("catalog.convex_ratio=0.01",)


@dataclass(frozen=True)
class Recipe:
    """A named build: its catalog, look, preset, crop budget and any other config values;
    or an existing dataset (`dataset`, `split` of `split_file`)."""

    name: str
    catalog: Catalog = Catalog()
    look: str = "paper"
    preset: str = "learn"
    crops: int = 6000
    sets: tuple[str, ...] = ()  # more SECTION.FIELD=VALUE
    seed: int = 0  # the dataset seed
    dataset: str | None = None  # an existing dataset instead of a build (tests, --test)
    split_file: str | None = None  # with `split`: only that split's objects of the dataset
    split: str | None = None

    def config_sets(self) -> list[str]:
        sets = [f"scene.look={self.look}", "labels.depth_view_size=32", "crops.size=64",
                *CAMERAS, *FAST_COLLISION]
        if self.catalog.labels == "exact":  # the labels are the truth: nothing to estimate
            sets.append("catalog.estimate_symmetry=false")
        return [*sets, *self.sets]


@dataclass(frozen=True)
class TestSet:
    """A kind of test set (module docstring) in a look: built per train recipe for
    `seen-parts` (its own parts), once for the others; `dataset` for a user's."""

    kind: str  # "seen-parts", "held-out-parts", "unseen-families", "dataset"
    look: str = "paper"
    parts: int = 60
    crops: int = 1200
    preset: str = "learn"  # every test set's, whatever the train recipe's (--presets)
    dataset: Recipe | None = None  # kind "dataset": the user's, as a Recipe(dataset=...)

    @property
    def name(self) -> str:
        return self.dataset.name if self.kind == "dataset" else f"{self.kind}-{self.look}"

    def recipe(self, train: Recipe) -> Recipe:
        """What to build for it next to the train recipe `train`."""
        if self.kind == "dataset":
            return self.dataset
        if self.kind == "seen-parts":  # the same parts, scenes of another dataset seed, at
            # the test preset (a train recipe's preset and render settings are its own)
            seed = f"-seed{train.seed}" if train.seed else ""
            return Recipe(f"{self.name}@{train.catalog.key()}{seed}", train.catalog, look=self.look,
                          preset=self.preset, crops=self.crops, seed=train.seed + 1000)
        fam, seed = (("trained", 902) if self.kind == "held-out-parts" else ("held-out", 901))
        return Recipe(self.name, Catalog(parts=self.parts, families=fam, seed=seed,
                                         new_shapes=self.kind == "held-out-parts"),
                      look=self.look, preset=self.preset, crops=self.crops, seed=seed)


@dataclass(frozen=True)
class Train:
    """One row group of a table: a recipe's network (`learner`), trained with each of
    `margins` and scored on `tests`. `label`: the rows' name (default: the recipe's, or
    RECIPE/LEARNER for another learner than the default)."""

    recipe: Recipe
    tests: tuple[TestSet, ...]
    margins: tuple[str, ...] = MARGINS
    learner: object = None  # network.Learner; None: network.DEFAULT
    label: str | None = None

    def name(self) -> str:
        if self.label:
            return self.label
        if self.learner is None or self.learner.name == "scenegen":
            return self.recipe.name
        return f"{self.recipe.name}/{self.learner.name}"


def folder_catalog(folder: str | Path, labels_file: str | Path | None = None) -> Catalog:
    """The Catalog of a folder of CAD files: with a labels file its labels ("exact"), else
    the ingest's estimate."""
    return Catalog(folder=str(Path(folder).resolve()),
                   labels_file=str(Path(labels_file).resolve()) if labels_file else None,
                   labels="exact" if labels_file else "estimated")


def models_test_set(name: str, folder: str | Path, labels_file: str | Path | None = None,
                    crops: int = 1200, look: str = "paper") -> TestSet:
    """A test set of a folder of CAD files built exactly as the benchmark builds its own
    (`teach.py --test-models DIR[:LABELS]`): the same preset, cameras, crop and depth view
    sizes and convex-hull collision (Recipe.config_sets), its own dataset seed; with a
    labels file its labels, else the ingest's estimate. Built once under ROOT (its key is
    the folder's path, the labels and the settings) and reused; crops of parts a training
    set holds are left out by file digest, as for every test set but seen parts."""
    cat = folder_catalog(folder, labels_file)
    return TestSet("dataset", look=look, crops=crops, dataset=Recipe(
        name, cat, look=look, preset=TestSet.preset, crops=crops, seed=903))


def _tests(looks=("paper",), parts: int = 60, crops: int = 1200) -> tuple[TestSet, ...]:
    return tuple(TestSet(k, look, parts, crops) for look in looks
                 for k in ("seen-parts", "held-out-parts", "unseen-families"))


def quick() -> list[Train]:
    """The --quick table (at most 30 minutes on 2 cores): 300 parts, 6,000 crops, the
    paper look, both labels, the three generated test sets."""
    return [Train(Recipe("paper-300", Catalog(parts=300, seed=1), crops=6000), _tests())]


HEADLINE_STEPS = 3000  # the main row's (its 20,000 crops are 3x the quick run's)


def headline() -> list[Train]:
    """The headline table (at most 2 hours on 2 cores, resumable): 1,000 parts and 20,000
    crops with both labels and 3,000 steps; the look's 2 x 2 and 20 against every trainable
    family at 300 parts, symmetry-aware."""
    from . import network

    main = Train(Recipe("paper-1000", Catalog(parts=1000, seed=1), crops=20000), _tests(),
                 learner=dataclasses.replace(network.DEFAULT, steps=HEADLINE_STEPS))
    sym = ("symmetry-aware",)
    two_looks = _tests(("paper", "varied"))
    two_looks = tuple(t for t in two_looks if t.kind != "unseen-families")
    looks = [Train(Recipe(f"{look}-300", Catalog(parts=300, seed=1), look=look), two_looks,
                   margins=sym) for look in ("paper", "varied")]
    core = Train(Recipe("paper-300-core20", Catalog(parts=300, families="core20", seed=1)),
                 tuple(t for t in _tests() if t.kind != "unseen-families"), margins=sym)
    return [main, *looks, core]


def learners() -> list[Train]:
    """Every learner of network.LEARNERS on the quick recipe, symmetry-aware."""
    from . import network

    recipe = quick()[0].recipe
    return [Train(recipe, _tests(), margins=("symmetry-aware",), learner=lr,
                  label=f"{recipe.name}/{lr.name}") for lr in network.LEARNERS.values()]


def inputs() -> list[Train]:
    """The quick recipe's network with each input (network.Learner.input): RGB only, RGB and
    the renderer's exact mask (an oracle), RGB and a detector-like mask (the default),
    symmetry-aware: what the mask channel is worth, and what an exact one flatters."""
    from . import network

    recipe = quick()[0].recipe
    return [Train(recipe, _tests(), margins=("symmetry-aware",), learner=lr,
                  label=f"{recipe.name}/{lr.input}")
            for lr in (network.LEARNERS["soft-ce-rgb"], network.LEARNERS["soft-ce-exact-mask"],
                       network.DEFAULT)]


def regression() -> list[Train]:
    """One rotation regressed (regress.py, the 6D head on the crop tower) on the quick
    recipe, with the symmetry-aware and the naive loss: whether naive labels hurt where
    a trainer regresses a rotation, as most do. Two heads: one for any part (every test
    set), one per training part (seen parts only: it knows no other)."""
    from . import network

    recipe = quick()[0].recipe
    one, per_part = network.LEARNERS["rotation-6d"], network.LEARNERS["rotation-6d-per-part"]
    seen = tuple(t for t in _tests() if t.kind == "seen-parts")  # all a per-part head knows
    return [Train(recipe, _tests(), learner=one, label=f"{recipe.name}/{one.name}"),
            Train(recipe, seen, learner=per_part, label=f"{recipe.name}/{per_part.name}")]


def presets(crops: int = 1500) -> list[Train]:
    """Train sets rendered at each preset (the same parts and test sets, learn preset):
    what a noisier, cheaper render costs a network, in R@20 per core-hour."""
    cat = Catalog(parts=300, seed=1)
    out = []
    for name, p, s in (("learn", "learn", ()), ("learn-8spp", "learn", ("render.spp=8",)),
                       ("preview", "preview", ()),
                       ("default-cc-fast", "default", ("render.region=crop_cameras",
                                                       "render.denoise_prefilter=FAST",
                                                       "render.denoise_quality=BALANCED")),
                       ("default", "default", ())):
        out.append(Train(Recipe(f"preset-{name}", cat, preset=p, crops=crops, sets=s),
                         tuple(t for t in _tests() if t.kind != "unseen-families"),
                         margins=("symmetry-aware",)))
    return out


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
    key = _digest({"catalog": r.catalog.key(), "sets": r.config_sets(), "preset": r.preset,
                   "seed": r.seed, "shard_size": SHARD_SIZE})
    out = root / "builds" / key
    meta_path = out.parent / f"{key}.json"
    meta = json.loads(meta_path.read_text()) if meta_path.exists() else {"wall_s": 0.0}
    shared = root / "ingest" / _digest({"catalog": r.catalog.key(), "sets": [
        x for x in r.config_sets() if x.startswith(("catalog.", "labels.", "output.images"))]})
    if not out.exists() and shared.exists():  # the same catalog ingested for another recipe
        _copy_ingested(shared, out)

    # about 20 crops a scene of generated parts (CAMERAS, 3 to 8 parts); a build short of
    # its budget grows by what it lacks, in whole shards (growing then adds shards, and
    # never rebuilds one for a longer range)
    def whole(x: float) -> int:
        return max(1, -(-int(x) // SHARD_SIZE)) * SHARD_SIZE

    scenes = meta.get("scenes") or whole(-(-r.crops // 19))
    for _ in range(GROWTH_ROUNDS + 1):
        n = crops_in(out)
        if n >= r.crops:
            break
        if meta.get("scenes") == scenes and n:  # built at this size and still short: grow
            scenes = whole(scenes * max(1.1, 1.05 * r.crops / n) + 1)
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
    else:
        raise RuntimeError(f"build {r.name}: {n} crops after {GROWTH_ROUNDS} rounds of "
                           f"growth, {r.crops} wanted; see {root / 'logs' / f'build-{key}.log'}")
    meta.setdefault("cores", os.cpu_count())
    if not shared.exists():  # ingest cache files (by content and settings) for the next build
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


# ---- training and scoring -------------------------------------------------------------------

@dataclass
class Settings:
    """How each network of a table is trained beyond its learner: `seeds`; `steps` (None:
    the learner's); with `val_fraction` > 0, at most that, stopped by the paper's rule on
    that fraction of the training set's parts held out of its fitting (scored every
    `eval_every` steps by the labels' own distances; `patience` scores without a new best
    stop it, and the best network is scored)."""

    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int | None = None
    n_views: int = 80
    val_fraction: float = 0.0
    eval_every: int = 100
    patience: int = 4
    models_per_step: int | None = None  # (tests: fewer models than the learner's)


def learner_module(learner):
    """The module that trains, scores, saves and loads a learner's networks (train,
    evaluate, save, load): network.py for the views head, regress.py for the rotation one."""
    from . import network

    if learner.regresses:
        from . import regress

        return regress
    return network


def learner_of(t: Train, s: Settings):
    from . import network

    lr = t.learner or network.DEFAULT
    over = {k: v for k, v in (("steps", s.steps), ("models_per_step", s.models_per_step))
            if v is not None}
    return dataclasses.replace(lr, **over) if over else lr


def load_set(b: Built, learner, s: Settings, budget: int | None, seed: int = 0):
    from . import data

    return data.load(b.path, size=learner.size, view_size=learner.view_size,
                     n_views=s.n_views, budget=budget, seed=seed, split=b.split,
                     split_file=b.split_file, masks=learner.mask,
                     mask_source=learner.mask_source)


@dataclass
class _Loaded:
    """The crop sets of a run, loaded once per (build, input form)."""

    sets: dict = field(default_factory=dict)

    def get(self, b: Built, learner, s: Settings, budget):
        key = (str(b.path), b.split, learner.size, learner.view_size, learner.input, budget)
        if key not in self.sets:
            self.sets[key] = load_set(b, learner, s, budget)
        return self.sets[key]


def run(root: str | Path, plan: list[Train], settings: Settings, workers: int | None = None,
        progress=print, shuffled: bool = False) -> dict:
    """Build, train, score; returns (and writes to ROOT/teach.json) every figure. Results of
    trainings already done with the same inputs are read back, not trained again.
    `shuffled`: train on view labels shuffled across crops (a network that must score at
    chance: the harness's own check)."""
    from . import network

    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    stages: dict[str, float] = {"build_s": 0.0, "load_s": 0.0, "train_s": 0.0, "score_s": 0.0}
    t0 = time.perf_counter()
    built: dict[str, Built] = {}
    for t in plan:
        for r in (t.recipe, *(ts.recipe(t.recipe) for ts in t.tests)):
            if r.name not in built:
                built[r.name] = build(root, r, workers, progress)
    stages["build_s"] = round(time.perf_counter() - t0, 1)
    loaded = _Loaded()
    rows, tests_info, recipes_info = [], {}, {}
    train_sha: set[str] = set()
    for t in plan:
        lr = learner_of(t, settings)
        ts = loaded.get(built[t.recipe.name], lr, settings, t.recipe.crops)
        train_sha |= set(ts.sha256)
    for t in plan:
        lr = learner_of(t, settings)
        t1 = time.perf_counter()
        train_set = loaded.get(built[t.recipe.name], lr, settings, t.recipe.crops)
        test_sets = {}
        for spec in t.tests:
            r = spec.recipe(t.recipe)
            test = loaded.get(built[r.name], lr, settings, r.crops)
            if spec.kind != "seen-parts":  # objects a training set holds are left out
                overlap = np.isin(np.asarray(test.sha256, dtype=object)[test.model],
                                  list(train_sha))
                if overlap.any():
                    progress(f"  test {r.name}: {int(overlap.sum())} crops of objects a "
                             f"training set holds are left out")
                    test = test.subset(np.nonzero(~overlap)[0])
            test_sets[spec.name] = test
            tests_info.setdefault(r.name, describe(test, settings.n_views))
        stages["load_s"] = round(stages["load_s"] + time.perf_counter() - t1, 1)
        t1 = time.perf_counter()
        k = 1 if lr.regresses else top_k(settings.n_views)  # one answer, or top 5 %
        floor = {spec.name: floors.floors(train_set, test_sets[spec.name], k,
                                          per_part=spec.kind == "seen-parts")
                 for spec in t.tests}
        stages["floors_s"] = round(stages.get("floors_s", 0.0) + time.perf_counter() - t1, 1)
        recipes_info[t.name()] = {"recipe": dataclasses.asdict(t.recipe),
                                  "learner": lr.key(), "input": lr.input, "crops": len(train_set),
                                  "models": len(train_set.models),
                                  "core_hours": built[t.recipe.name].core_hours,
                                  "build_wall_s": round(built[t.recipe.name].build_s, 1),
                                  "tests": {s.name: s.recipe(t.recipe).name for s in t.tests},
                                  "test_digests": {k: v.digest for k, v in test_sets.items()},
                                  "floors": floor}
        for margin in t.margins:
            for seed in settings.seeds:
                rows.append(_trained(root, t, lr, built[t.recipe.name], train_set, test_sets,
                                     margin, seed, settings, shuffled, progress, stages))
    doc = {"settings": dataclasses.asdict(settings), "stages_s": stages,
           "recipes": recipes_info, "tests": tests_info, "runs": rows,
           "table": table(rows, plan, recipes_info),
           "machine": {"cores": os.cpu_count(), "device": str(network.device())},
           "date": time.strftime("%Y-%m-%d")}
    (root / "teach.json").write_text(json.dumps(doc, indent=1, default=float))
    return doc


def describe(ts, n_views: int) -> dict:
    """A test set's size, its chance level and its ceiling (all, symmetric, asymmetric)."""
    k = top_k(n_views)
    deg = np.degrees(ts.sym_dist)
    sym = ts.symmetric_rows()
    parts = {"all": np.ones(len(ts), bool), "symmetric": sym, "asymmetric": ~sym}
    return {"crops": len(ts), "models": len(ts.models), "symmetric_crops": int(sym.sum()),
            "chance": {p: chance(deg[m], k) for p, m in parts.items()},
            "ceiling": {p: ceiling(deg[m]) for p, m in parts.items()}}


def _same_network(done: dict, inputs: dict) -> bool:
    """Whether a saved network was trained from `inputs`: its test sets and the run's list
    of seeds are not its inputs (its own seed is), so a run with --seeds 1 reuses seed 0's
    network of a run with 3."""
    def key(d: dict) -> dict:
        d = {k: v for k, v in json.loads(json.dumps(d)).items() if k != "tests"}
        d["settings"] = {k: v for k, v in d.get("settings", {}).items() if k != "seeds"}
        return d

    return key(done) == key(inputs)


def _trained(root: Path, t: Train, learner, b: Built, train_set, test_sets: dict,
             margin: str, seed: int, s: Settings, shuffled: bool, progress,
             stages: dict) -> dict:
    network = learner_module(learner)  # views: network.py; rotation: regress.py

    inputs = {"recipe": dataclasses.asdict(t.recipe), "learner": learner.key(),
              "build": str(b.path), "crops": len(train_set), "margin": margin, "seed": seed,
              "settings": dataclasses.asdict(s), "shuffled": shuffled}
    path = result_path(root, network_name(t, learner), margin, seed, shuffled)
    if path.exists():  # trained already (by this table or another): scored on what it lacks
        done = json.loads(path.read_text())
        if _same_network(done.get("inputs", {}), inputs) and path.with_suffix(".pt").exists():
            return _scored(path, done, t, test_sets, stages, network)
    # the parts held out for validation, then (the harness's own check) the fitted crops'
    # view labels shuffled among each part's crops; every score is of the true labels
    fit, val = (train_set.hold_out(s.val_fraction, seed) if s.val_fraction > 0
                else (train_set, None))
    data = fit.shuffled_labels(seed) if shuffled else fit
    net, info = network.train(data, margin, learner, seed=seed, val=val,
                              eval_every=s.eval_every, patience=s.patience)
    stages["train_s"] = round(stages["train_s"] + info["seconds"], 1)
    t0 = time.perf_counter()
    scores = {"train": network.evaluate(net, fit.subset(_sample(len(fit), 2000, seed)))}
    if val is not None and len(val):
        scores["val"] = network.evaluate(net, val)
    for k, ts in test_sets.items():
        scores[k] = {**network.evaluate(net, ts), "test_digest": ts.digest}
    stages["score_s"] = round(stages["score_s"] + time.perf_counter() - t0, 1)
    res = {"inputs": inputs, "recipe": t.name(), "margin": margin, "seed": seed,
           "train": info, "scores": scores}
    path.parent.mkdir(parents=True, exist_ok=True)
    network.save(net, path.with_suffix(".pt"))  # for `teach.py --examples` and new test sets
    _write(path, res)
    progress(f"  {path.stem}: train {info['seconds']:.0f} s, "
             + ", ".join(f"{k} R@20 {100 * v['all']['R@20']:.1f}" for k, v in scores.items()))
    return res


def _scored(path: Path, done: dict, t: Train, test_sets: dict, stages: dict, network) -> dict:
    """A trained network's result, scored on any of `test_sets` it has no score for yet (its
    weights read back), under this table's row name. A saved score is reused only for the
    same crops: its test set's content digest (`CropSet.digest`), never its name alone (the
    overlap filter, a test preset, a rebuilt test set change the crops under one name)."""
    missing = [k for k, ts in test_sets.items()
               if done["scores"].get(k, {}).get("test_digest") != ts.digest]
    if missing:
        t0 = time.perf_counter()
        net = network.load(path.with_suffix(".pt"))
        for k in missing:
            done["scores"][k] = {**network.evaluate(net, test_sets[k]),
                                 "test_digest": test_sets[k].digest}
        stages["score_s"] = round(stages["score_s"] + time.perf_counter() - t0, 1)
        _write(path, done)
    return {**done, "recipe": t.name()}


def _write(path: Path, res: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(res, indent=1, default=float))
    tmp.replace(path)


def network_name(t: Train, learner) -> str:
    """What names a trained network's files: its recipe, and its learner unless it is the
    default one ("scenegen"), so every table that trains the same network finds it."""
    return t.recipe.name if learner.name == "scenegen" else f"{t.recipe.name}~{learner.name}"


def _sample(n: int, k: int, seed: int) -> np.ndarray:
    """Up to k of n rows, drawn with `seed` (the training crops a network is scored on)."""
    if n <= k:
        return np.arange(n)
    return np.sort(np.random.default_rng(seed).choice(n, k, replace=False))


def result_path(root: str | Path, name: str, margin: str, seed: int,
                shuffled: bool = False) -> Path:
    """ROOT/results/NAME-MARGIN-SEED[-shuffled].json: one trained network's scores (its
    weights beside it, .pt); NAME is `network_name`'s."""
    stem = f"{name}-{margin}-{seed}" + ("-shuffled" if shuffled else "")
    return Path(root) / "results" / f"{stem}.json"


def trained_net(root: str | Path, t: Train, settings: Settings, margin: str, seed: int):
    """The network `run` trained for row group `t` (margin, seed), read back from
    ROOT/results."""
    learner = learner_of(t, settings)
    path = result_path(root, network_name(t, learner), margin,
                       seed).with_suffix(".pt")
    if not path.exists():
        raise FileNotFoundError(f"{path}: no trained network (run the table first)")
    return learner_module(learner).load(path)


def _spread(values: list[float]) -> dict:
    v = [x for x in values if x == x]
    if not v:
        return {"mean": float("nan"), "min": float("nan"), "max": float("nan"), "n": 0}
    return {"mean": float(np.mean(v)), "min": float(min(v)), "max": float(max(v)), "n": len(v)}


def table(runs: list[dict], plan: list[Train], recipes_info: dict) -> list[dict]:
    """One row per train row group x test set x margin: each metric's mean and range over
    the seeds, for all test crops and for the symmetric and asymmetric ones apart."""
    rows = []
    for t in plan:
        name = t.name()
        for test in ["train", *[s.name for s in t.tests]]:
            for margin in t.margins:
                mine = [x for x in runs if x["recipe"] == name and x["margin"] == margin]
                row = {"recipe": name, "test": test, "margin": margin, "seeds": len(mine),
                       "test_build": recipes_info[name]["tests"].get(test),
                       "input": recipes_info[name].get("input"),
                       "core_hours": recipes_info[name]["core_hours"]}
                fl = recipes_info[name].get("floors", {}).get(test)
                if fl is not None:  # the floors' R@20: all, symmetric, asymmetric crops
                    row["floors"] = {f: {p: fl[f][p]["R@20"] for p in fl[f]}
                                     for f in ("blind", "per-part") if f in fl}
                    if "chance" in fl:  # at the learner's k (1 for a rotation regressor)
                        row["chance"] = {p: fl["chance"][p]["R@20"] for p in fl["chance"]}
                for part in ("all", "symmetric", "asymmetric"):
                    for m in ("R@20", "R@40", "d_rot_avg"):
                        row[f"{part}:{m}"] = _spread([x["scores"][test][part][m] for x in mine])
                rows.append(row)
    return rows


def _input_of(doc: dict, row: dict) -> str:
    """A row's input in a table made before rows named it: from its learner (every mask
    then was the renderer's exact one)."""
    lr = (doc.get("recipes", {}).get(row["recipe"]) or {}).get("learner") or {}
    if "mask" not in lr:
        return "-"
    return f"rgb+{lr.get('mask_source', 'exact')}-mask" if lr["mask"] else "rgb"


def _over(row: dict, fl: dict, part: str) -> str:
    s = row[f"{part}:R@20"]
    if not s["n"] or fl[part] != fl[part]:
        return "-"
    return f"{100 * (s['mean'] - fl[part]):+.1f}"


def _info(doc: dict, row: dict) -> dict | None:
    return doc["tests"].get(row.get("test_build") or row["test"])


def format_table(doc: dict) -> str:
    """The table a person reads: R@ in percent, mean [min-max] over the seeds, each test
    set's chance level and ceiling, and R@20 over chance."""
    def cell(s, pct=True):
        if s["n"] == 0:
            return "-"
        f = 100.0 if pct else 1.0
        return f"{f * s['mean']:.1f} [{f * s['min']:.1f}-{f * s['max']:.1f}]"

    head = ("| train | input | test set | labels | R@20 | over its floor (sym / asym) | floor "
            "R@20 | over chance | R@40 | d_rot,avg | R@20 symmetric | R@20 asymmetric | "
            "chance R@20 (sym / asym) | ceiling R@20 | train core-h |")
    lines = [head, "|---" * (head.count("|") - 1) + "|"]
    for row in doc["table"]:
        info = _info(doc, row)
        if row["test"] == "train" or info is None:
            continue
        ch = ({p: {"R@20": v} for p, v in row["chance"].items()} if "chance" in row
              else info["chance"])
        over = row["all:R@20"]["mean"] - ch["all"]["R@20"]
        fname, fl = floor_of(row)
        if fl is None:
            over_floor, floor_cell = "-", "-"
        else:
            over_floor = " / ".join(
                f"{100 * (row[f'{p}:R@20']['mean'] - fl[p]):+.1f}" if row[f"{p}:R@20"]["n"]
                and fl[p] == fl[p] else "-" for p in ("all", "symmetric", "asymmetric"))
            over_floor = over_floor.replace(" / ", " (", 1) + ")"
            floor_cell = f"{100 * fl['all']:.1f} ({fname})"
        lines.append(
            f"| {row['recipe']} | {row.get('input') or _input_of(doc, row)} | {row['test']} | "
            f"{row['margin']} | "
            f"{cell(row['all:R@20'])} | {over_floor} | {floor_cell} | "
            f"{100 * over:+.1f} | {cell(row['all:R@40'])} | "
            f"{cell(row['all:d_rot_avg'], False)} | "
            f"{cell(row['symmetric:R@20'])} | {cell(row['asymmetric:R@20'])} | "
            f"{100 * ch['all']['R@20']:.1f} ({100 * ch['symmetric']['R@20']:.1f} / "
            f"{100 * ch['asymmetric']['R@20']:.1f}) | "
            f"{100 * info['ceiling']['all']['R@20']:.1f} | {row['core_hours']:.3f} |")
    return "\n".join(lines)


def floor_of(row: dict) -> tuple[str | None, dict | None]:
    """(name, {part: R@20}) of the floor a row is judged against: the per-part blind floor
    for seen parts (the network knows the part), the blind floor elsewhere."""
    fl = row.get("floors") or {}
    for name in ("per-part", "blind"):
        if name in fl:
            return name, fl[name]
    return None, None


# R@20 over each test set's floor (`floor_of`), mean of the seeds (issue 60's targets): the
# headline's, and the quick run's
TARGETS = {"seen-parts": 0.15, "held-out-parts": 0.15, "unseen-families": 0.15}
QUICK_TARGETS = {"seen-parts": 0.10, "held-out-parts": 0.10, "unseen-families": 0.15}


def findings(doc: dict, quick: bool = False) -> list[str]:
    """The targets and the paper's claims, read off the table: one line each, with the
    numbers that decide it (`quick`: set 1's target is +20)."""
    rows = {(x["recipe"], x["test"], x["margin"]): x for x in doc["table"]}
    out = []

    def apart(a, b) -> str:
        return ("ranges apart" if a["min"] > b["max"] or b["min"] > a["max"]
                else "ranges overlap")

    targets = QUICK_TARGETS if quick else TARGETS
    for (name, test, margin), row in rows.items():
        info = _info(doc, row)
        if test == "train" or info is None or margin != "symmetry-aware":
            continue
        kind = test.rsplit("-", 1)[0]
        a = row["all:R@20"]
        c = row["chance"]["all"] if "chance" in row else info["chance"]["all"]["R@20"]
        fname, fl = floor_of(row)
        if kind in targets and a["n"] and fl is not None:
            ok = a["mean"] - fl["all"] >= targets[kind]
            beats = "beats" if a["min"] > fl["all"] else "does NOT beat"
            out.append(f"{name} ({row.get('input')}) on {test}: R@20 {100 * a['mean']:.1f} "
                       f"[{100 * a['min']:.1f}-{100 * a['max']:.1f}] is "
                       f"{100 * (a['mean'] - fl['all']):+.1f} over the {fname} floor "
                       f"{100 * fl['all']:.1f} (its range {beats} it; symmetric "
                       f"{_over(row, fl, 'symmetric')}, asymmetric {_over(row, fl, 'asymmetric')}"
                       f"; chance {100 * c:.1f}; target +{100 * targets[kind]:.0f}: "
                       f"{'met' if ok else 'NOT met'})")
        nv = rows.get((name, test, "naive"))
        if nv is not None and info["symmetric_crops"] and kind in ("seen-parts",
                                                                    "held-out-parts"):
            sa, na = row["symmetric:R@20"], nv["symmetric:R@20"]
            verdict = "beats" if sa["min"] > na["max"] else "does not beat"
            out.append(f"{name} on {test}, symmetric parts: symmetry-aware "
                       f"{100 * sa['mean']:.1f} [{100 * sa['min']:.1f}-{100 * sa['max']:.1f}] "
                       f"{verdict} naive {100 * na['mean']:.1f} [{100 * na['min']:.1f}-"
                       f"{100 * na['max']:.1f}] ({apart(sa, na)})")
    for name in doc["recipes"]:
        fits = [x for x in doc["runs"] if x["recipe"] == name and x["margin"] == "symmetry-aware"]
        if fits:
            tr = _spread([x["scores"]["train"]["all"]["R@20"] for x in fits])
            out.append(f"{name}: its own training crops R@20 {100 * tr['mean']:.1f} "
                       f"[{100 * tr['min']:.1f}-{100 * tr['max']:.1f}] (symmetry-aware): what "
                       f"it fits, against what it generalises above")
    return out
