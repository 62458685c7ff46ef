"""The paper's pose-embedding network trained on a scenegen dataset, with symmetry-aware and
naive margins, scored by R@20, R@40 and d_rot,avg on objects it never saw.

    python examples/train_pose.py DATASET [--learner scenegen | paper | ...] [--steps N]
        [--batch N] [--lr R] [--size 32] [--views 80] [--split-seed 0 | --split-file FILE]

The network, its loss and its scoring are scenegen.learn's (the one home the recipe
benchmark, benchmarks/learn/teach.py, shares): g_rgb embeds a crop (its RGB, and its visible mask
as a fourth channel where the learner takes it) and g_depth a depth view of the CAD model,
each C(8, 32, 2) - ReLU - P(2, 1) - C(4, 64, 1) - ReLU - P(2, 1) - C(3, 64, 1) - ReLU -
P(2, 1) - FC(124) - ReLU - FC(64) - L2 norm, scored f(x, v_j) = g_rgb(x) . g_depth(v_j).
--learner picks how it is trained (scenegen.learn.learners.LEARNERS): the default,
"scenegen", is the one measured best here (soft cross-entropy towards the views near the
pose, with the mask channel: README "What the data teaches"); "paper" is the paper's
structured hinge. Either way the margin is d_rot with the model's symmetries (`view_dist_N`,
what scenegen labels) or without them (naive); --steps, --batch and --lr default to the
learner's. Both margins are trained from the same seed (stopped earlier by the paper's rule
where the split has validation objects: when their R@20, by the margin's own distances,
stopped improving; the best network is kept) and scored on the test split (objects disjoint from training:
scenegen splits by model) as the paper scores them: a crop counts at R@t when one of its
top-k views (k = 5 % of the views: 4 of 80) lies within t degrees of its pose,
symmetry-aware; the test split's chance level is printed beside them.

The crops and depth views are read once through the documented interface
(`scenegen.dataset.open`, `Dataset.batch`, `Dataset.depth_views`), downsampled to --size
pixels and held in memory (scenegen/learn/data.py): a few MB for a few thousand crops. Each
step embeds the depth views of each model in its batch once, not once per crop. Peak memory
at the defaults on a 2,000-crop dataset: printed at the end (ru_maxrss). Needs PyTorch (`pip
install torch==2.13.0`, a CPU build; not a scenegen dependency); a CUDA GPU is used where
torch finds one.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

import numpy as np

try:
    import torch
except ImportError:  # said clearly in main()
    torch = None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--learner", default="scenegen", help="how the network is trained: "
                    "scenegen (the default, measured best) or one of scenegen.learn.network."
                    "LEARNERS, e.g. paper")
    ap.add_argument("--steps", type=int, help="training steps per margin (default: the "
                    "learner's)")
    ap.add_argument("--batch", type=int, help="crops per step (default: the learner's)")
    ap.add_argument("--size", type=int, default=32, help="pixels the crops and views are "
                                                         "downsampled to (at least 22)")
    ap.add_argument("--threads", type=int, help="torch threads (default: torch's, the cores)")
    ap.add_argument("--views", type=int, default=80, choices=[80, 168])
    ap.add_argument("--lr", type=float, help="Adam's rate (default: the learner's)")
    ap.add_argument("--split-seed", type=int, default=0, help="the seeded split by model")
    ap.add_argument("--split-file", help='JSON {"train": [...], "val": [...], "test": [...]} '
                                         "of model ids or source paths (instead of the seed)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import math

    for bad, why in ((args.steps is not None and args.steps < 1,
                      f"--steps {args.steps}: at least 1"),
                     (args.batch is not None and args.batch < 1,
                      f"--batch {args.batch}: at least 1"),
                     (args.size < 22, f"--size {args.size}: at least 22 (the network's "
                                      f"three convolutions)"),
                     (args.threads is not None and args.threads < 1,
                      f"--threads {args.threads}: at least 1"),
                     (args.lr is not None and not (math.isfinite(args.lr) and args.lr > 0),
                      f"--lr {args.lr}: a finite rate above 0"),
                     (not (Path(args.dataset) / "manifest.json").exists(),
                      f"{args.dataset}: no manifest.json; is it a scenegen dataset? "
                      f"(scenegen build --out {args.dataset})"),
                     (args.split_file is not None and not Path(args.split_file).is_file(),
                      f"--split-file {args.split_file}: no such file")):
        if bad:
            print(f"error: {why}", file=sys.stderr)
            return 2
    if torch is None:
        print("examples/train_pose.py needs PyTorch, which scenegen does not install: "
              "pip install torch==2.13.0 (a CPU build is enough to try it)", file=sys.stderr)
        return 2
    import resource

    from scenegen.errors import ScenegenError
    from scenegen.learn import data, learners, network, scoring

    torch.set_num_threads(args.threads or torch.get_num_threads())
    base = learners.DEFAULT if args.learner == "scenegen" else learners.LEARNERS.get(args.learner)
    if base is None:
        print(f"error: --learner {args.learner}: one of scenegen, "
              f"{', '.join(learners.LEARNERS)}", file=sys.stderr)
        return 2
    chosen = {k: v for k, v in (("steps", args.steps), ("batch", args.batch), ("lr", args.lr))
              if v is not None}
    try:
        learner = dataclasses.replace(base, size=args.size, view_size=args.size, **chosen)
    except ValueError as exc:  # a size under 22 px, steps or a rate out of range
        print(f"error: {exc}", file=sys.stderr)
        return 2

    def crops(split):
        return data.load(args.dataset, size=args.size, n_views=args.views, split=split,
                         split_file=args.split_file, split_seed=args.split_seed,
                         masks=learner.mask, mask_source=learner.mask_source)

    try:
        train = crops("train")
        test_split = "test"
        test = crops("test")
        val = crops("val")
        if not len(test):  # said below: what it is scored on instead, and why
            n_models = len(train.models) + len(val.models)
            test_split, test, val = "val", val, None
    except ScenegenError as exc:  # a damaged dataset, a split file that names no model
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if not len(train) or not len(test):
        print(f"{args.dataset}: needs samples of training and of held-out objects (train "
              f"{len(train)} crops of {len(train.models)} models; test and val "
              f"{len(test)} of {len(test.models)}): build over more models, or give another "
              f"--split-seed or a --split-file", file=sys.stderr)
        return 2
    if test_split == "val":
        print(f"the test split has no model (0 of {n_models}: the seeded split gives 80 / 10 / 10 "
              f"% of the models by id): scored on the val split's {len(test.models)} model(s) "
              f"instead, with no early stopping; a --split-file sets the splits")
    print(f"{len(train)} training crops of {len(train.models)} models, {len(test)} {test_split} "
          f"crops of {len(test.models)} other models; {args.views} views at {args.size} px; "
          f"{network.device()}")
    results = {}
    for margin in learners.MARGINS:
        net, info = network.train(train, margin, learner, seed=args.seed, val=val,
                                  log=lambda step, loss, m=margin: print(
                                      f"[{m}] step {step}: loss {loss:.3f}", flush=True))
        results[margin] = network.evaluate(net, test)["all"]
        best = (f"; kept step {info['best_step']}, validation R@20 {100 * info['val_R@20']:.1f}%"
                if "best_step" in info else "")
        print(f"[{margin}] trained {info['steps']} steps of {learner.batch} in "
              f"{info['seconds']:.0f} s{best}")
    k = scoring.top_k(args.views)
    ch = scoring.chance(np.degrees(test.sym_dist), k)
    print(f"\nR@t on {len(test)} {test_split} crops (top {k} of {args.views} views, "
          f"symmetry-aware d_rot):")
    print(f"  {'margin':<16}{'R@20':>8}{'R@40':>8}{'d_rot,avg':>11}")
    for margin, r in [*results.items(), ("chance", ch)]:
        print(f"  {margin:<16}{100 * r['R@20']:>7.1f}%{100 * r['R@40']:>7.1f}%"
              f"{r['d_rot_avg']:>10.1f}°")
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory {peak:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
