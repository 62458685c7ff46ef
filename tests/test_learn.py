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
    from scenegen import dataset

    _, out, *_ = tiny_build
    mids = sorted(dataset.open(out).models)
    split = tmp_path_factory.mktemp("split") / "split.json"
    split.write_text(json.dumps({"train": mids[:2], "test": mids[2:]}))
    return out, split


@pytest.mark.slow
def test_the_harness_builds_trains_and_tabulates_every_recipe_test_and_margin(tiny, tmp_path):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import bench

    out, split = tiny
    recipes = [bench.Recipe("all", dataset=str(out), split_file=str(split), split="train"),
               bench.Recipe("fewer", dataset=str(out), split_file=str(split), split="train",
                            crops=6)]
    tests = [bench.Recipe("held-out", dataset=str(out), split_file=str(split), split="test")]
    settings = bench.Settings(seeds=(0,), steps=3, models_per_step=2)
    doc = bench.run(tmp_path / "root", recipes, tests, settings, progress=lambda m: None)
    assert len(doc["table"]) == 2 * 2 * 2  # recipes x (train, held-out) x margins
    assert {(r["recipe"], r["test"], r["margin"]) for r in doc["table"]} == {
        (a, t, m) for a in ("all", "fewer") for t in ("train", "held-out")
        for m in ("symmetry-aware", "naive")}
    assert doc["recipes"]["fewer"]["crops"] == 6
    assert doc["tests"]["held-out"]["chance"]["all"]["n"] == doc["tests"]["held-out"]["crops"] > 0
    for row in doc["table"]:
        assert row["seeds"] == 1 and 0 <= row["all:R@20"]["mean"] <= row["all:R@40"]["mean"] <= 1
    text = bench.format_table(doc)
    assert text.count("\n") == 1 + 2 * 2  # the head, its rule and the held-out rows
    # a second run trains nothing again: every result is read back
    again = bench.run(tmp_path / "root", recipes, tests, settings, progress=lambda m: None)
    assert again["stages_s"]["train_s"] == 0.0
    assert json.dumps(again["runs"], default=float) == json.dumps(doc["runs"], default=float)


@pytest.mark.slow
def test_shuffled_view_labels_score_at_chance_and_the_true_ones_above_it(tiny):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import dataclasses

    from scenegen.learn import data, network

    out, _ = tiny
    crops = data.load(out, size=32)
    k = scoring.top_k(80)
    chance = scoring.chance(np.degrees(crops.sym_dist), k)["d_rot_avg"]
    perm = np.random.default_rng(0).permutation(len(crops))
    shuffled = dataclasses.replace(crops, sym_dist=crops.sym_dist[perm])
    got = {}
    for name, labels in (("true", crops), ("shuffled", shuffled)):
        net, info = network.train(labels, "symmetry-aware", seed=0, steps=100, lr=1e-3,
                                  batch=16, models_per_step=2)
        assert info["loss_last"] < info["loss_first"]  # it fits what it is given
        got[name] = network.evaluate(net, crops)["all"]["d_rot_avg"]  # on the true labels
    # the true labels teach the training objects' poses: well under chance's mean best match
    # (0.63 of it on an AVX2 CPU, lower on AVX-512: torch's float paths differ by CPU, and
    # 100 steps on these few crops leave that much of a margin)
    assert got["true"] < 0.7 * chance and got["true"] < 0.7 * got["shuffled"], (got, chance)
    # shuffled labels teach nothing about them: about chance (the crops are few: +-30 %)
    assert abs(got["shuffled"] - chance) < 0.3 * chance, (got, chance)


@pytest.mark.slow
def test_the_stopping_rule_keeps_the_network_of_its_best_validation_score(tiny):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import data, network

    out, _ = tiny
    crops = data.load(out, size=32)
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
