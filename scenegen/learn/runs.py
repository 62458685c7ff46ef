"""The recipe benchmark's runs: every network of a table trained (several seeds, the
symmetry-aware and the naive labels) and scored on its test sets with their floors; a
network trained already with the same inputs is read back (ROOT/results, builds.py), and
scored only on the test sets it has no score of the same crops for.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import floors, learners, report
from .builds import Built, build
from .recipes import Recipe, Train
from .scoring import ceiling, chance, top_k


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
    lr = t.learner or learners.DEFAULT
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
    built = _build_all(root, plan, workers, progress)
    stages["build_s"] = round(time.perf_counter() - t0, 1)
    loaded = _Loaded()
    rows, tests_info, recipes_info = [], {}, {}
    train_sha: set[str] = set()
    for t in plan:
        train_sha |= set(loaded.get(built[t.recipe.name], learner_of(t, settings), settings,
                                    t.recipe.crops).sha256)
    for t in plan:
        lr = learner_of(t, settings)
        t1 = time.perf_counter()
        train_set = loaded.get(built[t.recipe.name], lr, settings, t.recipe.crops)
        test_sets = _test_sets(t, lr, settings, built, loaded, train_sha, tests_info, progress)
        stages["load_s"] = round(stages["load_s"] + time.perf_counter() - t1, 1)
        t1 = time.perf_counter()
        b = built[t.recipe.name]
        recipes_info[t.name()] = _recipe_info(t, lr, b, train_set, test_sets, settings)
        stages["floors_s"] = round(stages.get("floors_s", 0.0) + time.perf_counter() - t1, 1)
        for margin in t.margins:
            for seed in settings.seeds:
                rows.append(_trained(root, t, lr, b, train_set, test_sets, margin, seed,
                                     settings, shuffled, progress, stages))
    doc = {"settings": dataclasses.asdict(settings), "stages_s": stages,
           "recipes": recipes_info, "tests": tests_info, "runs": rows,
           "table": report.table(rows, plan, recipes_info),
           "machine": {"cores": os.cpu_count(), "device": str(network.device())},
           "date": time.strftime("%Y-%m-%d")}
    (root / "teach.json").write_text(json.dumps(doc, indent=1, default=float))
    return doc


def _recipe_info(t: Train, lr, b: Built, train_set, test_sets: dict, settings: Settings) -> dict:
    """A row group's recipe, learner, input, train set's size and cost, test sets (names
    and content digests) and the floors of each test set."""
    k = 1 if lr.regresses else top_k(settings.n_views)  # one answer, or top 5 %
    floor = {spec.name: floors.floors(train_set, test_sets[spec.name], k,
                                      per_part=spec.kind == "seen-parts")
             for spec in t.tests}
    return {"recipe": dataclasses.asdict(t.recipe), "learner": lr.key(), "input": lr.input,
            "crops": len(train_set), "models": len(train_set.models),
            "core_hours": b.core_hours, "build_wall_s": round(b.build_s, 1),
            "tests": {s.name: s.recipe(t.recipe).name for s in t.tests},
            "test_digests": {k: v.digest for k, v in test_sets.items()}, "floors": floor}


def _build_all(root: Path, plan: list[Train], workers, progress) -> dict[str, Built]:
    """Every recipe of the plan built, by name; the largest crop budget first, so recipes
    that share a build (the same key, other budgets: curves) draw from one grown once."""
    wanted: dict[str, Recipe] = {}
    for t in plan:
        for r in (t.recipe, *(ts.recipe(t.recipe) for ts in t.tests)):
            wanted.setdefault(r.name, r)
    return {r.name: build(root, r, workers, progress)
            for r in sorted(wanted.values(), key=lambda r: -r.crops)}


def _test_sets(t: Train, lr, settings: Settings, built: dict, loaded: _Loaded,
               train_sha: set, tests_info: dict, progress) -> dict:
    """A row group's test sets by name, loaded; crops of objects any training set of the
    plan holds left out (but for seen parts), each described once in `tests_info`."""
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
    return test_sets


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
