"""What the data teaches (scenegen/learn): the paper's scoring with exact answers, the chance
level against brute force, and the benchmark harness end to end on the tiny build, with the
check that it can fail: a network trained on shuffled view labels scores at chance on its
own training objects, and the true labels score above it."""

import itertools
import json

import numpy as np
import pytest

from scenegen.learn import scoring


def test_the_top_5_percent_of_the_views_as_the_paper_takes_them():
    assert scoring.top_k(80) == 4 and scoring.top_k(168) == 8


def test_best_match_is_the_nearest_of_the_top_k_views():
    scores = np.array([[0.9, 0.1, 0.8, 0.7], [0.0, 1.0, 0.5, 0.2]])
    dist = np.array([[30.0, 1.0, 50.0, 10.0], [5.0, 60.0, 25.0, 3.0]])
    assert scoring.best_match(scores, dist, 2).tolist() == [30.0, 25.0]
    assert scoring.best_match(scores, dist, 3).tolist() == [10.0, 3.0]
    m = scoring.metrics(np.array([10.0, 25.0, 45.0]))
    assert m["R@20"] == pytest.approx(1 / 3) and m["R@40"] == pytest.approx(2 / 3)
    assert m["d_rot_avg"] == pytest.approx(80 / 3) and m["n"] == 3


def test_the_ceiling_is_what_a_scorer_ranking_the_nearest_view_first_reaches():
    rng = np.random.default_rng(5)
    dist = rng.uniform(0, 90, size=(50, 12))
    top = scoring.metrics(scoring.best_match(-dist, dist, 2))  # the nearest view ranked first
    assert scoring.ceiling(dist) == top
    for _ in range(5):  # and no other scorer does better
        other = scoring.metrics(scoring.best_match(rng.normal(size=dist.shape), dist, 2))
        assert other["R@20"] <= top["R@20"] and other["d_rot_avg"] >= top["d_rot_avg"]


def test_chance_is_the_mean_over_every_k_subset_of_the_views():
    rng = np.random.default_rng(3)
    dist = rng.uniform(0, 90, size=(5, 9))
    dist[0, :4] = 5.0  # a symmetric part: several views match its pose
    k = 3
    want = {"R@20": [], "R@40": [], "d_rot_avg": []}
    for row in dist:
        best = np.array([row[list(c)].min() for c in itertools.combinations(range(9), k)])
        want["R@20"].append((best < 20).mean())
        want["R@40"].append((best < 40).mean())
        want["d_rot_avg"].append(best.mean())
    got = scoring.chance(dist, k)
    for key, v in want.items():
        assert got[key] == pytest.approx(np.mean(v), abs=1e-12), key


# ---- the harness, with the paper's network (PyTorch: installed by `make test`) -------------

@pytest.fixture(scope="module")
def tiny(tiny_build, tmp_path_factory):
    """The tiny build and a split file (two models train, one test)."""
    from scenegen import dataset

    _, out, *_ = tiny_build
    mids = sorted(dataset.open(out).models)
    split = tmp_path_factory.mktemp("learn") / "split.json"
    split.write_text(json.dumps({"train": mids[:2], "test": mids[2:]}))
    return out, split


@pytest.fixture(scope="module")
def seen_parts(tmp_path_factory, three_demo_models):
    """Three demo parts at the `learn` preset, 32 px crops: a training set of 20 scenes and
    set 1 of the recipe benchmark, the same parts in 12 scenes of another seed."""
    from conftest import QUIET

    from scenegen.config import Config
    from scenegen.pipeline import build

    root = tmp_path_factory.mktemp("seen")
    models, labels = three_demo_models(root / "models")
    out = {}
    for name, seed, scenes in (("train", 0, 20), ("seen", 77, 12)):
        cfg = Config()
        cfg.render.preset = "learn"
        cfg.cameras.n_oblique, cfg.cameras.n_overhead = 3, 1
        cfg.crops.size, cfg.labels.depth_view_size = 32, 32
        cfg.dataset.seed, cfg.dataset.scenes, cfg.dataset.shard_size = seed, scenes, 10
        rep = build(cfg, root / name, models_dir=models, labels_path=labels, workers=2,
                    run=QUIET)
        assert rep.ok, rep.failures
        out[name] = root / name
    return out["train"], out["seen"]


@pytest.mark.slow
def test_the_harness_builds_trains_and_tabulates_every_row_test_and_label(tiny, tmp_path):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import bench

    out, split = tiny
    held = bench.TestSet("dataset", dataset=bench.Recipe("held-out", dataset=str(out),
                                                         split_file=str(split), split="test"))
    train = bench.Recipe("all", dataset=str(out), split_file=str(split), split="train")
    plan = [bench.Train(train, (held,)),
            bench.Train(bench.Recipe("fewer", dataset=str(out), split_file=str(split),
                                     split="train", crops=6), (held,))]
    settings = bench.Settings(seeds=(0,), steps=3, models_per_step=2)
    doc = bench.run(tmp_path / "root", plan, settings, progress=lambda m: None)
    assert len(doc["table"]) == 2 * 2 * 2  # row groups x (train, held-out) x labels
    assert {(r["recipe"], r["test"], r["margin"]) for r in doc["table"]} == {
        (a, t, m) for a in ("all", "fewer") for t in ("train", "held-out")
        for m in ("symmetry-aware", "naive")}
    assert doc["recipes"]["fewer"]["crops"] == 6
    info = doc["tests"]["held-out"]
    assert info["chance"]["all"]["n"] == info["crops"] > 0
    assert info["ceiling"]["all"]["R@20"] >= info["chance"]["all"]["R@20"]
    for row in doc["table"]:
        assert row["seeds"] == 1 and 0 <= row["all:R@20"]["mean"] <= row["all:R@40"]["mean"] <= 1
    text = bench.format_table(doc)
    assert text.count("\n") == 1 + 2 * 2  # the head, its rule and the held-out rows
    assert "over chance" in text
    # a second run trains nothing again: every result is read back
    again = bench.run(tmp_path / "root", plan, settings, progress=lambda m: None)
    assert again["stages_s"]["train_s"] == 0.0
    assert json.dumps(again["runs"], default=float) == json.dumps(doc["runs"], default=float)
    # another table with one more test set scores the same networks on it, training none
    more = bench.TestSet("dataset", dataset=bench.Recipe("all-again", dataset=str(out)))
    wider = [bench.Train(t.recipe, (held, more), label=f"{t.name()}-wider") for t in plan]
    third = bench.run(tmp_path / "root", wider, settings, progress=lambda m: None)
    assert third["stages_s"]["train_s"] == 0.0 and third["stages_s"]["score_s"] > 0
    assert all("all-again" in x["scores"] and x["recipe"].endswith("-wider")
               for x in third["runs"])


@pytest.mark.slow
def test_every_learner_choice_trains_and_scores(tiny, tmp_path):
    """Each of network.LEARNERS (the paper's, the raw hinge, the mask channel, 64 px, ...)
    trains a few steps on the tiny build, scores, saves and loads back to the same scores."""
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import data, network

    out, _ = tiny
    for learner in network.LEARNERS.values():
        crops = data.load(out, size=learner.size, view_size=learner.view_size,
                          masks=learner.mask)
        net, info = network.train(crops, "symmetry-aware", learner, seed=0, steps=3,
                                  models_per_step=2, augment=learner.augment)
        assert info["steps"] == 3 and info["learner"]["name"] == learner.name
        got = network.evaluate(net, crops)
        assert got["all"]["n"] == len(crops) and 0 <= got["all"]["R@20"] <= 1
        network.save(net, tmp_path / "net.pt")
        back = network.load(tmp_path / "net.pt")
        assert np.array_equal(network.predict(back, crops), network.predict(net, crops)), learner
    with pytest.raises(ValueError, match="load them with masks=True"):
        network.train(data.load(out, size=32), "symmetry-aware", network.DEFAULT, steps=1)


@pytest.mark.slow
def test_shuffled_view_labels_score_at_chance_on_seen_parts_and_the_true_ones_above_it(
        seen_parts):
    """Set 1 (the training parts in scenes of another seed): the default learner trained on
    the true labels scores far above the set's chance level, and on labels shuffled among
    the crops of each part (each part's resting poses kept, what a crop shows lost) at it.
    Measured here (seeds 0, 1, 2; 430 training crops, 269 test crops, chance 0.398): true
    0.658, 0.639, 0.621; shuffled 0.353, 0.368, 0.338. The bounds leave room for another
    CPU's float paths (R@20's binomial spread on 269 crops is 0.03): true at least chance +
    0.15, shuffled within 0.12 of chance."""
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import data, network

    out, seen = seen_parts
    crops = data.load(out, size=32, masks=True)
    test = data.load(seen, size=32, masks=True)
    chance = scoring.chance(np.degrees(test.sym_dist), scoring.top_k(80))["R@20"]
    shuffled = crops.shuffled_labels(seed=0)
    got = {}
    for name, labels in (("true", crops), ("shuffled", shuffled)):
        net, info = network.train(labels, "symmetry-aware", seed=0, steps=150)
        assert info["loss_last"] < info["loss_first"]  # it fits what it is given
        got[name] = network.evaluate(net, test)["all"]["R@20"]
    assert got["true"] >= chance + 0.15, (got, chance)
    assert abs(got["shuffled"] - chance) <= 0.12, (got, chance)


@pytest.mark.slow
def test_the_stopping_rule_keeps_the_network_of_its_best_validation_score(tiny):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import data, network

    out, _ = tiny
    crops = data.load(out, size=32, masks=True)
    fit, val = crops.hold_out(0.34, seed=0)
    assert set(fit.models).isdisjoint(val.models) and len(fit) + len(val) == len(crops)
    for margin in network.MARGINS:
        net, info = network.train(fit, margin, seed=0, steps=40, val=val, eval_every=8,
                                  patience=2, batch=8, models_per_step=1)
        scores = [s for _, s in info["val_curve"]]
        assert info["val_R@20"] == max(scores) and info["steps"] <= 40
        assert [s for s, _ in info["val_curve"]][scores.index(max(scores))] == info["best_step"]
        # the network returned is the best one, not the last: its score is the best again
        again = network.evaluate(net, val, margin)["all"]["R@20"]
        assert again == pytest.approx(info["val_R@20"], abs=1e-9)


@pytest.fixture(scope="module")
def many_shards(tmp_path_factory, three_demo_models):
    """Three demo parts, 12 scenes in 6 shards at the learn preset (cheap 32 px crops)."""
    from conftest import QUIET

    from scenegen.config import Config
    from scenegen.pipeline import build

    root = tmp_path_factory.mktemp("shards")
    models, labels = three_demo_models(root / "models")
    cfg = Config()
    cfg.render.preset = "learn"
    cfg.cameras.n_oblique, cfg.cameras.n_overhead = 2, 1
    cfg.crops.size, cfg.labels.depth_view_size = 32, 32
    cfg.dataset.scenes, cfg.dataset.shard_size = 12, 2
    assert build(cfg, root / "ds", models_dir=models, labels_path=labels, workers=2,
                 run=QUIET).ok
    return root / "ds"


@pytest.mark.slow
@pytest.mark.parametrize("world", [1, 2, 3])
def test_ranks_of_two_dataloader_workers_read_every_sample_once(many_shards, world):
    """examples/read_distributed.py's IterableDataset in real DataLoaders (2 workers each,
    forked): the union of what the ranks read is every sample exactly once."""
    torch = pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import importlib.util
    from pathlib import Path

    from scenegen import dataset

    spec = importlib.util.spec_from_file_location(
        "read_distributed", Path(__file__).resolve().parents[1] / "examples" / "read_distributed.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    every = [s["sample_id"] for s in dataset.open(many_shards)]
    got = []
    for rank in range(world):
        shards = example.Shards(str(many_shards), seed=3, rank=rank, world=world)
        shards.set_epoch(1)
        loader = torch.utils.data.DataLoader(shards, batch_size=None, num_workers=2)
        got += [b["sample_id"] for b in loader]
    assert len(got) == len(every) > 0 and sorted(got) == sorted(every)


def test_a_saved_network_is_reused_whatever_the_runs_list_of_seeds():
    """A network's inputs are its own seed, recipe, learner and settings, not the list of
    seeds the run asked for (a --seeds 1 run reuses a 3-seed run's seed 0) nor its test
    sets; any other setting makes it another network."""
    from scenegen.learn.bench import _same_network

    base = {"recipe": {"name": "r"}, "seed": 0, "tests": ["a"],
            "settings": {"seeds": [0, 1, 2], "steps": None, "n_views": 80}}
    assert _same_network(base, {**base, "tests": ["b"],
                                "settings": {**base["settings"], "seeds": [0]}})
    assert not _same_network(base, {**base, "seed": 1})
    assert not _same_network(base, {**base, "settings": {**base["settings"], "n_views": 168}})
