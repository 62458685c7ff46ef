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


def _crop_set(dist_deg, model, symmetric, sha):
    from scenegen.learn.data import CropSet

    n, v = dist_deg.shape
    return CropSet(rgb=np.zeros((n, 3, 4, 4), np.float32), sym_dist=np.radians(dist_deg),
                   naive_dist=np.radians(dist_deg), model=np.asarray(model),
                   views=np.zeros((len(sha), v, 1, 4, 4), np.float32),
                   models=[f"m{i}" for i in range(len(sha))], symmetric=np.asarray(symmetric),
                   sha256=list(sha))


def test_the_blind_floor_is_the_best_fixed_top_k_by_brute_force():
    """The blind floor's k views cover as many training crops within 20 degrees as the best
    of every k-subset (counted by brute force); its score on a test set is that subset's,
    and the per-part floor takes each training part's own best subset."""
    from scenegen.learn import floors

    rng = np.random.default_rng(11)
    for _ in range(40):
        n, v, k = int(rng.integers(1, 25)), int(rng.integers(2, 10)), int(rng.integers(1, 5))
        d = rng.uniform(0, 70, size=(n, v))
        got = floors.best_cover(d, k)
        assert len(got) == min(k, v) == len(set(got))

        def missed(views, d=d):
            return int((d[:, list(views)].min(axis=1) >= 20).sum())
        assert missed(got) == min(missed(c) for c in itertools.combinations(range(v), min(k, v)))
    # two parts resting in two poses each: part 0 near views 0 / 1, part 1 near views 4 / 5
    train = np.full((8, 6), 60.0)
    train[[0, 1, 2], 0] = train[[3], 1] = 5.0
    train[[4, 5, 6], 4] = train[[7], 5] = 5.0
    tr = _crop_set(train, [0, 0, 0, 0, 1, 1, 1, 1], [True, False], ["a", "b"])
    test = np.full((4, 6), 60.0)
    test[0, 1] = test[1, 0] = test[2, 5] = test[3, 2] = 5.0
    te = _crop_set(test, [0, 0, 1, 1], [True, False], ["a", "b"])
    fl = floors.floors(tr, te, k=2, per_part=True)
    assert fl["views"] == [0, 4]  # 6 of 8 training crops; no other pair covers more
    assert fl["blind"]["all"]["R@20"] == pytest.approx(1 / 4)  # only test crop 1
    assert fl["per-part"]["all"]["R@20"] == pytest.approx(3 / 4)  # a: {0, 1}, b: {4, 5}
    assert fl["per-part"]["symmetric"]["R@20"] == 1.0 and fl["unmatched"] == 0


def test_a_detector_mask_is_the_exact_one_shifted_and_grown_or_shrunk_a_few_pixels():
    from scenegen.learn.data import DETECTOR_EDGE_PX, DETECTOR_SHIFT_PX, detector_mask

    exact = np.zeros((64, 64), bool)
    exact[20:44, 16:40] = True
    ious, moved = [], 0
    for i in range(60):
        m = detector_mask(exact, f"scene-{i}")
        assert np.array_equal(m, detector_mask(exact, f"scene-{i}"))  # the crop's own draw
        ious.append((m & exact).sum() / (m | exact).sum())
        ys, xs = np.nonzero(m)
        lim = DETECTOR_SHIFT_PX + DETECTOR_EDGE_PX
        assert 20 - lim <= ys.min() and ys.max() < 44 + lim and 16 - lim <= xs.min()
        moved += not np.array_equal(m, exact)
    assert moved >= 50 and 0.55 < min(ious) and np.mean(ious) < 0.9, (min(ious), np.mean(ious))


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
    from scenegen.learn import report, runs
    from scenegen.learn.recipes import Recipe, TestSet, Train

    out, split = tiny
    held = TestSet("dataset", dataset=Recipe("held-out", dataset=str(out),
                                                         split_file=str(split), split="test"))
    train = Recipe("all", dataset=str(out), split_file=str(split), split="train")
    plan = [Train(train, (held,)),
            Train(Recipe("fewer", dataset=str(out), split_file=str(split),
                                     split="train", crops=6), (held,))]
    settings = runs.Settings(seeds=(0,), steps=3, models_per_step=2)
    doc = runs.run(tmp_path / "root", plan, settings, progress=lambda m: None)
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
    text = report.format_table(doc)
    assert text.count("\n") == 1 + 2 * 2  # the head, its rule and the held-out rows
    assert "over chance" in text
    # a second run trains nothing again: every result is read back
    again = runs.run(tmp_path / "root", plan, settings, progress=lambda m: None)
    assert again["stages_s"]["train_s"] == 0.0
    assert json.dumps(again["runs"], default=float) == json.dumps(doc["runs"], default=float)
    # another table with one more test set scores the same networks on it, training none
    more = TestSet("dataset", dataset=Recipe("all-again", dataset=str(out)))
    wider = [Train(t.recipe, (held, more), label=f"{t.name()}-wider") for t in plan]
    third = runs.run(tmp_path / "root", wider, settings, progress=lambda m: None)
    assert third["stages_s"]["train_s"] == 0.0
    assert all(x["scores"]["all-again"]["test_digest"]
               == third["recipes"][x["recipe"]]["test_digests"]["all-again"]
               and x["recipe"].endswith("-wider") for x in third["runs"])
    # a test set of the same name and other crops is scored again, never read back
    other = TestSet("dataset", dataset=Recipe("held-out", dataset=str(out),
                                                          split_file=str(split), split="test",
                                                          crops=3))  # 3 of its crops
    fourth = runs.run(tmp_path / "root", [Train(plan[0].recipe, (other,))], settings,
                       progress=lambda m: None)
    assert fourth["stages_s"]["train_s"] == 0.0
    digest = fourth["recipes"]["all"]["test_digests"]["held-out"]
    assert digest != doc["recipes"]["all"]["test_digests"]["held-out"]
    assert all(x["scores"]["held-out"]["test_digest"] == digest for x in fourth["runs"])
    assert fourth["recipes"]["all"]["floors"]["held-out"]["blind"]["all"]["n"] > 0


@pytest.mark.slow
def test_a_view_prior_biases_its_training_parts_only(tiny):
    """The `prior` learner: a bias row per training part (by source digest); the crops of a
    part it was not trained on get none, so their scores are the two towers' alone."""
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import dataclasses

    import torch

    from scenegen.learn import data, learners, network

    out, split = tiny
    train = data.load(out, size=32, masks=True, split="train", split_file=split)
    test = data.load(out, size=32, masks=True, split="test", split_file=split)
    lr = dataclasses.replace(learners.LEARNERS["scenegen-part-prior"], steps=3, models_per_step=2)
    net, _ = network.train(train, "symmetry-aware", lr, seed=0)
    assert net.bias.shape == (len(train.models), 80) and float(net.bias.detach().abs().sum()) > 0
    assert (net.part_index(train) == train.model).all()
    assert (net.part_index(test) == -1).all()  # no test part is a training part
    with torch.no_grad():
        net.bias.fill_(5.0)
    plain = network.PoseNet(dataclasses.replace(lr, prior=False))
    plain.load_state_dict({k: v for k, v in net.state_dict().items() if k != "bias"})
    assert np.allclose(network.predict(net, test), network.predict(plain, test), atol=1e-6)
    assert not np.allclose(network.predict(net, train), network.predict(plain, train))
    assert "prior" not in learners.DEFAULT.key() and lr.key()["prior"] is True


@pytest.mark.slow
def test_every_learner_choice_trains_and_scores(tiny, tmp_path):
    """Each of learners.LEARNERS (the paper's, the raw hinge, the mask channel, 64 px, ...)
    trains a few steps on the tiny build, scores, saves and loads back to the same scores."""
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import dataclasses

    from scenegen.learn import data, learners, network, runs

    out, _ = tiny
    for learner in learners.LEARNERS.values():
        crops = data.load(out, size=learner.size, view_size=learner.view_size,
                          masks=learner.mask, mask_source=learner.mask_source)
        mod = runs.learner_module(learner)  # network.py, or regress.py for a rotation head
        net, info = mod.train(crops, "symmetry-aware",
                              dataclasses.replace(learner, steps=3, models_per_step=2), seed=0)
        assert info["steps"] == 3 and info["learner"]["name"] == learner.name
        got = mod.evaluate(net, crops)
        assert got["all"]["n"] == len(crops) and 0 <= got["all"]["R@20"] <= 1
        mod.save(net, tmp_path / "net.pt")
        back = mod.load(tmp_path / "net.pt")
        assert np.array_equal(mod.predict(back, crops), mod.predict(net, crops)), learner
    with pytest.raises(ValueError, match="load them with masks=True"):
        network.train(data.load(out, size=32), "symmetry-aware", learners.DEFAULT, steps=1)
    # a per-part head knows its training parts only: other parts' crops are refused by name
    from scenegen.learn import regress

    lr = dataclasses.replace(learners.LEARNERS["rotation-6d-per-part"], steps=2)
    first = crops.subset(np.nonzero(crops.model == crops.model[0])[0])
    net, _ = regress.train(first, "naive", lr, seed=0)
    assert net.parts == tuple(first.sha256) and len(net.parts) == 1
    other = sorted(set(crops.models) - set(first.models))
    assert other  # the tiny build has several parts
    with pytest.raises(ValueError, match="score it on seen parts") as refused:
        regress.evaluate(net, crops)
    assert other[0] in str(refused.value) and f"not {len(other)} of" in str(refused.value)


@pytest.mark.slow
def test_shuffled_view_labels_score_at_chance_on_seen_parts_and_the_true_ones_above_it(
        seen_parts):
    """Set 1 (the training parts in scenes of another seed): the default learner trained on
    the true labels scores far above the set's chance level, and on labels shuffled among
    the crops of each part (each part's resting poses kept, what a crop shows lost) at it.
    Measured here with the detector-like mask input (seeds 0, 1, 2; 430 training crops, 269
    test crops, chance 0.398): true 0.569, 0.580, 0.587; shuffled 0.323, 0.335, 0.342. CI's
    CPU (other render kernels and float paths) gave seed 0 true 0.543, shuffled 0.335: a
    bound of chance + 0.15 failed there by 0.005. R@20's binomial spread on 269 crops is
    0.03, so the bounds are: true at least chance + 0.10 and at least 0.12 over shuffled,
    shuffled within 0.12 of chance."""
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
    assert got["true"] >= chance + 0.10, (got, chance)
    assert got["true"] - got["shuffled"] >= 0.12, (got, chance)
    assert abs(got["shuffled"] - chance) <= 0.12, (got, chance)


@pytest.mark.slow
def test_the_stopping_rule_keeps_the_network_of_its_best_validation_score(tiny):
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    from scenegen.learn import data, learners, network

    out, _ = tiny
    crops = data.load(out, size=32, masks=True)
    fit, val = crops.hold_out(0.34, seed=0)
    assert set(fit.models).isdisjoint(val.models) and len(fit) + len(val) == len(crops)
    for margin in learners.MARGINS:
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
    forked): every rank reads as many samples, and their union is every sample (padded by
    fewer than `world` repeats)."""
    torch = pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import importlib.util
    from pathlib import Path

    from scenegen import dataset

    spec = importlib.util.spec_from_file_location(
        "read_distributed", Path(__file__).resolve().parents[1] / "examples" / "read_distributed.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    every = [s["sample_id"] for s in dataset.open(many_shards)]
    got, counts = [], []
    for rank in range(world):
        shards = example.Shards(str(many_shards), seed=3, rank=rank, world=world)
        shards.set_epoch(1)
        loader = torch.utils.data.DataLoader(shards, batch_size=None, num_workers=2)
        mine = [b["sample_id"] for b in loader]
        got += mine
        counts.append(len(mine))
    assert len(set(counts)) == 1 and set(got) == set(every) and len(every) > 0
    assert 0 <= len(got) - len(every) < world


def test_a_saved_network_is_reused_whatever_the_runs_list_of_seeds():
    """A network's inputs are its own seed, recipe, learner and settings, not the list of
    seeds the run asked for (a --seeds 1 run reuses a 3-seed run's seed 0) nor its test
    sets; any other setting makes it another network."""
    from scenegen.learn.runs import _same_network

    base = {"recipe": {"name": "r"}, "seed": 0, "tests": ["a"],
            "settings": {"seeds": [0, 1, 2], "steps": None, "n_views": 80}}
    assert _same_network(base, {**base, "tests": ["b"],
                                "settings": {**base["settings"], "seeds": [0]}})
    assert not _same_network(base, {**base, "seed": 1})
    assert not _same_network(base, {**base, "settings": {**base["settings"], "n_views": 168}})


@pytest.mark.slow  # one build of 10 scenes at the learn preset (about 20 s)
def test_a_folder_of_cad_files_is_built_as_the_benchmark_builds_its_own_test_sets(
        tmp_path, three_demo_models):
    """`teach.py --test-models DIR:LABELS`: the demo parts built with the settings of the
    benchmark's generated test sets (learn preset, 3 + 1 cameras, 64 px crops, 32 px depth
    views, convex hulls, the labels file's symmetries), once: a second build reuses it."""
    from scenegen.learn import builds, data
    from scenegen.learn.recipes import TestSet, models_test_set

    models, labels = three_demo_models(tmp_path / "models")
    spec = models_test_set("mine", models, labels, crops=30)
    generated = TestSet("held-out-parts").recipe(None)
    assert spec.recipe(None).config_sets() == generated.config_sets()
    assert spec.recipe(None).preset == generated.preset == "learn"
    b = builds.build(tmp_path / "root", spec.recipe(None), progress=lambda m: None)
    assert b.crops >= 30
    cfg = json.loads((b.path / "plan.json").read_text())["config"]
    assert (cfg["render"]["preset"], cfg["crops"]["size"], cfg["labels"]["depth_view_size"],
            cfg["cameras"]["n_oblique"], cfg["cameras"]["n_overhead"]) == ("learn", 64, 32, 3, 1)
    crops = data.load(b.path, size=32, masks=True)
    assert len(crops) == b.crops and crops.symmetric.any()  # the hex nut's labels
    again = builds.build(tmp_path / "root", spec.recipe(None), progress=lambda m: None)
    assert again.path == b.path and again.crops == b.crops


@pytest.mark.parametrize("orders", [(1, 1, 1), (2, 2, 6), (1, 1, 4), (2, 2, 0), (1, 1, 0)])
def test_the_regression_loss_is_zero_for_a_pose_and_each_symmetric_twin(orders):
    """The rotation learner's symmetry-aware loss: 0 for the truth times any element of the
    part's group (a continuous axis at any angle), sin^2 of the symmetry-aware d_rot that
    posemath.labels computes (its own code) for any other prediction; the naive loss is
    not 0 for a twin."""
    pytest.importorskip("torch", reason="`make test` installs torch==2.13.0 (CPU)")
    import torch

    from scenegen.learn import regress
    from scenegen.posemath.labels import sym_d_rot
    from scenegen.posemath.rotations import matrix_to_quat, quat_to_matrix, random_rotations
    from scenegen.posemath.symmetry import group

    rng = np.random.default_rng(4)
    g = group(orders)
    twins = g.sampled(7.0)  # (G, 3, 3), the continuous axis every 7 degrees
    truth = random_rotations(rng, 1)[0]
    mats = np.zeros((1, len(g.discrete), 3, 3))
    mats[0] = quat_to_matrix(g.discrete)
    axis = np.zeros((1, 3)) if g.axis is None else g.axis[None]

    def lossof(pred, m=mats, a=axis):
        t = [torch.tensor(x, dtype=torch.float64) for x in (pred[None], truth[None], m, a)]
        return float(regress.loss(*t)[0])

    for s in twins:
        assert lossof(truth @ s) == pytest.approx(0.0, abs=1e-6)
    if len(twins) > 1:
        naive = [lossof(truth @ s, np.eye(3)[None, None], np.zeros((1, 3))) for s in twins[1:]]
        assert min(naive) > 1e-3
    for p in random_rotations(rng, 20):
        want = sym_d_rot(matrix_to_quat(truth)[None], matrix_to_quat(p)[None], g)[0, 0]
        assert lossof(p) == pytest.approx(np.sin(want) ** 2, abs=1e-6)


def test_a_held_out_set_keeps_no_rescaled_copy_of_a_training_part(tmp_path):
    """novelty.select_new: candidates that are a training part rescaled (and turned), or
    the same part again, are left out; every kept part is at least MIN_DISTANCE from every
    training part by the scale-free descriptor, and novelty.json says how far."""
    import subprocess
    import sys

    import trimesh

    from scenegen.learn import novelty

    def generate(count, seed, out):
        subprocess.run([sys.executable, "-m", "scenegen", "models", "generate", "--count",
                        str(count), "--seed", str(seed), "--out", str(out)], check=True,
                       capture_output=True, timeout=300)
        return out

    train, cand = generate(20, 1, tmp_path / "train"), generate(40, 902, tmp_path / "cand")
    labels = json.loads((cand / "symmetry_labels.json").read_text())
    src = sorted(train.glob("*.stl"))[:3]
    for i, p in enumerate(src):  # copies of training parts, rescaled and turned, first
        m = trimesh.load(p, force="mesh")
        m.apply_scale(1.5 + i)
        m.apply_transform(trimesh.transformations.rotation_matrix(0.3 * (i + 1), [1, 1, 0]))
        name = f"0000{i}_copy.stl"
        m.export(cand / name)
        labels["models"][name] = json.loads((train / "symmetry_labels.json").read_text()
                                            )["models"][p.name]
    (cand / "symmetry_labels.json").write_text(json.dumps(labels))
    rep = novelty.select_new(cand, [train], 3, tmp_path / "new")
    kept = [e["part"] for e in rep["kept"]]
    assert len(kept) == 3 and not any("copy" in k for k in kept), rep["kept"]
    assert all(e["distance"] >= novelty.MIN_DISTANCE for e in rep["kept"])
    assert rep["left_out_too_near"] >= 3
    d = novelty.distances(novelty.descriptor(trimesh.load(cand / "00000_copy.stl", force="mesh")),
                          novelty.descriptor(trimesh.load(src[0], force="mesh")))
    assert d[0, 0] < 0.02  # the descriptor is scale- and rotation-free
    new = tmp_path / "new"
    assert sorted(p.name for p in new.glob("*.stl")) == sorted(kept)
    assert set(json.loads((new / "symmetry_labels.json").read_text())["models"]) == set(kept)
    assert not list(new.glob("*.npz")) and not list(train.glob("*.npz"))  # caches beside


def test_every_table_of_what_the_data_teaches_is_its_committed_json():
    """Each benchmark table in the README follows a marker naming its JSON
    (`<!-- table: benchmarks/results/NAME.json -->`) and is exactly what report.format_table
    prints from it: no number typed by hand, none left from an older run."""
    import re
    from pathlib import Path

    from scenegen.learn import report

    root = Path(__file__).resolve().parents[1]
    readme = (root / "README.md").read_text()
    found = re.findall(r"<!-- table: (\S+) -->\n((?:\|.*\n)+)", readme)
    assert len(found) >= 2, "the README's benchmark tables lost their markers"
    markers = re.findall(r"<!-- table: (\S+) -->", readme)
    assert len(markers) == len(found), "a table marker with no table under it"
    for rel, block in found:
        doc = json.loads((root / rel).read_text())
        assert block.strip() == report.format_table(doc).strip(), rel
