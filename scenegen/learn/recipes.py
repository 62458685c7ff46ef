"""The recipe benchmark's recipes and tables: what is built, trained and scored (builds.py
builds it, runs.py trains and scores, report.py reads the figures; benchmarks/learn/teach.py is
the command line; README "What the data teaches").

A network is scored on four kinds of test set, each with its exact chance level, its blind
floors (floors.py) and its ceiling:

1. `seen-parts`: the training parts in scenes no training set holds (another dataset seed):
   what an industrial user who trains on synthetic scenes of their own parts gets;
2. `held-out-parts`: other parts of the trained families, of new shapes (novelty.py);
3. `unseen-families`: parts of families no training catalog has (a fixed fifth of the
   wider families);
4. any dataset a user passes (`--test DATASET[:SPLIT_FILE]`) or a folder of CAD files
   (`--test-models`), crops of objects a training set holds left out by file digest.

A recipe is a build config (look, preset, config overrides) plus a catalog (generated: a
count, a seed and a family set, with the generator's exact labels or with labels the ingest
estimates; or a folder of CAD files) plus a crop budget. Its crops are cheap: the `learn`
preset renders each crop by its own camera at the network's 64 px (2 samples, no denoiser),
4 cameras a scene; the generator's exact labels are used as they are (no estimate), with
convex hulls as collision shapes (the ingest's V-HACD is 70 % of its time).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from .learners import DEFAULT, LEARNERS, MARGINS, Learner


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
        return digest(d)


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
    learner: Learner | None = None  # None: DEFAULT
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
    main = Train(Recipe("paper-1000", Catalog(parts=1000, seed=1), crops=20000), _tests(),
                 learner=dataclasses.replace(DEFAULT, steps=HEADLINE_STEPS))
    sym = ("symmetry-aware",)
    two_looks = _tests(("paper", "varied"))
    two_looks = tuple(t for t in two_looks if t.kind != "unseen-families")
    looks = [Train(Recipe(f"{look}-300", Catalog(parts=300, seed=1), look=look), two_looks,
                   margins=sym) for look in ("paper", "varied")]
    core = Train(Recipe("paper-300-core20", Catalog(parts=300, families="core20", seed=1)),
                 tuple(t for t in _tests() if t.kind != "unseen-families"), margins=sym)
    return [main, *looks, core]


def learners() -> list[Train]:
    """Every learner of learners.LEARNERS on the quick recipe, symmetry-aware."""
    recipe = quick()[0].recipe
    return [Train(recipe, _tests(), margins=("symmetry-aware",), learner=lr,
                  label=f"{recipe.name}/{lr.name}") for lr in LEARNERS.values()]


def inputs() -> list[Train]:
    """The quick recipe's network with each input (Learner.input): RGB only, RGB and
    the renderer's exact mask (an oracle), RGB and a detector-like mask (the default),
    symmetry-aware: what the mask channel is worth, and what an exact one flatters."""
    recipe = quick()[0].recipe
    return [Train(recipe, _tests(), margins=("symmetry-aware",), learner=lr,
                  label=f"{recipe.name}/{lr.input}")
            for lr in (LEARNERS["soft-ce-rgb"], LEARNERS["soft-ce-exact-mask"],
                       DEFAULT)]


def regression() -> list[Train]:
    """One rotation regressed (regress.py, the 6D head on the crop tower) on the quick
    recipe, with the symmetry-aware and the naive loss: whether naive labels hurt where
    a trainer regresses a rotation, as most do. Two heads: one for any part (every test
    set), one per training part (seen parts only: it knows no other)."""
    recipe = quick()[0].recipe
    one, per_part = LEARNERS["rotation-6d"], LEARNERS["rotation-6d-per-part"]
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


CURVE_CROPS = (1500, 3000, 6000, 12000)  # at 300 parts
CURVE_PARTS = (100, 300, 1000)  # at 6,000 crops


def curves() -> list[Train]:
    """How much data: the quick network (its steps whatever the crops) trained on 1,500 to
    12,000 crops of 300 parts, and on 6,000 crops of 100 to 1,000 parts, symmetry-aware,
    scored on the three test sets. The crop points are drawn from one build of dataset seed
    7 (run builds the largest budget first, so the smaller draw from the same scenes); the
    parts points from the 100-, 300- and 1,000-part builds of the tables above (parts-300
    is the quick row's own network: its recipe is `paper-300`)."""
    cat, sym = Catalog(parts=300, seed=1), ("symmetry-aware",)
    rows = [Train(Recipe(f"crops-{n}", cat, crops=n, seed=7), _tests(), margins=sym)
            for n in CURVE_CROPS]
    for n in CURVE_PARTS:
        name = "paper-300" if n == 300 else f"parts-{n}"
        rows.append(Train(Recipe(name, Catalog(parts=n, seed=1), crops=6000), _tests(),
                          margins=sym, label=f"parts-{n}"))
    return rows


def digest(doc) -> str:
    """12 hex digits of a JSON document's sha256: the key of a catalog, a build, an ingest."""
    return hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode()).hexdigest()[:12]
