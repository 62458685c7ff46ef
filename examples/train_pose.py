"""The paper's pose-embedding network trained on a scenegen dataset, with symmetry-aware and
naive margins, scored by R@20 and R@40 on objects it never saw.

    python examples/train_pose.py DATASET [--steps 300] [--batch 16] [--workers 2]
        [--views 80] [--lr 1e-4] [--split-seed 0]

The network (the paper, "Pose Estimation"): g_rgb embeds an RGB crop and g_depth a depth view
of the CAD model, each C(8, 32, 2) - ReLU - P(2, 1) - C(4, 64, 1) - ReLU - P(2, 1) -
C(3, 64, 1) - ReLU - P(2, 1) - FC(124) - ReLU - FC(64) - L2 norm; the score of crop x and
view v_j is f(x, v_j) = g_rgb(x) . g_depth(v_j). The loss is the paper's structured hinge,
sum_j max(0, m_j + f(x, v_j) - f(x, v_bar)), with v_bar the labelled nearest view and the
margin m_j = d_rot(v, v_j) - d_rot(v, v_bar) in radians, where d_rot is
  - symmetry-aware: the dataset's `view_dist_N` (minimum over the model's symmetry group),
    v_bar = `view_N` (what scenegen labels), or
  - naive: the same distance ignoring symmetry (from `quat_allo` and the view quaternions),
    v_bar its own nearest view: what a pipeline without symmetry labels trains on.
Both are trained for --steps steps from the same seed and scored on the test split (objects
disjoint from training: scenegen splits by model) as the paper scores them: a crop counts at
R@t when one of its top-k views (k = 5 % of the views: 4 of 80, 8 of 168) lies within t
degrees of its pose, symmetry-aware.

Reads only the documented interface (`scenegen.dataset.open` with `split=`, `Dataset[i]`,
`Dataset.depth_views`) inside a torch DataLoader with spawned worker processes (and pinned
memory where there is a GPU). Needs PyTorch (`pip install torch`; not a scenegen dependency).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

import scenegen.dataset
from scenegen.posemath.rotations import d_rot
from scenegen.posemath.views import view_quats

try:
    import torch
    from torch import nn
except ImportError:  # said clearly in main()
    torch = None

if torch is not None:
    class Crops(torch.utils.data.Dataset):
        """(crop, symmetry-aware distances to the views, naive distances, model id) of one
        split. Module level, so spawned DataLoader workers can unpickle it."""

        def __init__(self, root, split, n_views, split_seed=0, split_file=None):
            self.ds = scenegen.dataset.open(root, split=split, split_seed=split_seed,
                                            split_file=split_file)
            self.n_views = n_views
            self.view_q = view_quats(n_views)

        def __len__(self):
            return len(self.ds)

        def __getitem__(self, i):
            s = self.ds[i]
            img = torch.from_numpy(np.ascontiguousarray(s["rgb"])).permute(2, 0, 1).float() / 255.0
            sym = np.radians(np.asarray(s[f"view_dist_{self.n_views}"], np.float32))
            naive = d_rot(np.asarray(s["quat_allo"])[None], self.view_q)[0].astype(np.float32)
            return img, torch.from_numpy(sym), torch.from_numpy(naive), s["model_id"]

    def branch(channels: int) -> nn.Module:
        """The paper's g_rgb (3 channels) or g_depth (1 channel)."""
        return nn.Sequential(
            nn.Conv2d(channels, 32, 8, stride=2), nn.ReLU(), nn.MaxPool2d(2, 1),
            nn.Conv2d(32, 64, 4, stride=1), nn.ReLU(), nn.MaxPool2d(2, 1),
            nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(), nn.MaxPool2d(2, 1),
            nn.Flatten(), nn.LazyLinear(124), nn.ReLU(), nn.Linear(124, 64))

    class PoseNet(nn.Module):
        def __init__(self):
            super().__init__()
            self.g_rgb, self.g_depth = branch(3), branch(1)

        def scores(self, img, views):
            """(B, N) f(x, v_j) of crops (B, 3, S, S) against each one's views (B, N, 1, s, s)."""
            e_img = nn.functional.normalize(self.g_rgb(img), dim=1)
            b, n = views.shape[:2]
            e_v = nn.functional.normalize(self.g_depth(views.flatten(0, 1)), dim=1).view(b, n, -1)
            return torch.einsum("bd,bnd->bn", e_img, e_v)


def hinge(scores, dist):
    """The paper's structured hinge loss, averaged over the batch: dist (B, N) radians."""
    best = dist.argmin(dim=1, keepdim=True)
    margin = dist - dist.gather(1, best)
    return (margin + scores - scores.gather(1, best)).clamp(min=0).sum(dim=1).mean()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--steps", type=int, default=300, help="training steps per margin")
    ap.add_argument("--batch", type=int, default=16)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--views", type=int, default=80, choices=[80, 168])
    ap.add_argument("--lr", type=float, default=1e-4)
    ap.add_argument("--split-seed", type=int, default=0, help="the seeded split by model")
    ap.add_argument("--split-file", help='JSON {"train": [...], "val": [...], "test": [...]} '
                                         "of model ids or source paths (instead of the seed)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    import math

    for bad, why in ((args.steps < 1, f"--steps {args.steps}: at least 1"),
                     (args.batch < 1, f"--batch {args.batch}: at least 1"),
                     (args.workers < 0, f"--workers {args.workers}: 0 or more"),
                     (not (math.isfinite(args.lr) and args.lr > 0),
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
              "pip install torch (a CPU build is enough to try it)", file=sys.stderr)
        return 2
    def crops(split):
        return Crops(args.dataset, split, args.views, args.split_seed, args.split_file)

    from scenegen.errors import ScenegenError

    try:
        train = crops("train")
    except ScenegenError as exc:  # a damaged dataset, a split file that names no model
        print(f"error: {exc}", file=sys.stderr)
        return 2
    test_split = next((s for s in ("test", "val") if len(crops(s))), None)
    if len(train) == 0 or test_split is None:
        print(f"{args.dataset}: needs samples of training and of held-out objects (train "
              f"{len(train)}; test and val empty): build over more models, or give another "
              f"--split-seed", file=sys.stderr)
        return 2
    test = crops(test_split)
    print(f"{len(train)} training crops, {len(test)} {test_split} crops of other objects; "
          f"{args.views} views")
    views: dict = {}

    def views_of(ds, mids):
        for m in set(mids) - set(views):
            views[m] = torch.from_numpy(np.array(ds.depth_views(m, args.views)))[:, None]
        return torch.stack([views[m] for m in mids])

    def loader(ds, shuffle):
        g = torch.Generator().manual_seed(args.seed)
        return torch.utils.data.DataLoader(
            ds, batch_size=args.batch, shuffle=shuffle, generator=g, num_workers=args.workers,
            multiprocessing_context="spawn" if args.workers else None,
            pin_memory=torch.cuda.is_available(),
            persistent_workers=bool(args.workers))

    results = {}
    for margin in ("symmetry-aware", "naive"):
        torch.manual_seed(args.seed)
        net = PoseNet()
        net.scores(torch.zeros(1, 3, *train.ds[0]["rgb"].shape[:2]),
                   views_of(train.ds, [train.ds[0]["model_id"]]))  # size the lazy layers
        opt = torch.optim.Adam(net.parameters(), lr=args.lr)
        step, t0 = 0, time.monotonic()
        while step < args.steps:
            for img, sym, naive, mids in loader(train, True):
                loss = hinge(net.scores(img, views_of(train.ds, mids)),
                             sym if margin == "symmetry-aware" else naive)
                opt.zero_grad()
                loss.backward()
                opt.step()
                step += 1
                if step % 20 == 0 or step == args.steps:
                    print(f"[{margin}] step {step}: loss {loss.item():.3f}", flush=True)
                if step >= args.steps:
                    break
        k = max(1, round(0.05 * args.views))
        best = []
        net.eval()
        with torch.no_grad():
            for img, sym, _, mids in loader(test, False):
                top = net.scores(img, views_of(test.ds, mids)).topk(k, dim=1).indices
                best.append(np.degrees(sym.gather(1, top).min(dim=1).values.numpy()))
        best = np.concatenate(best)
        results[margin] = {t: float((best < t).mean()) for t in (20, 40)}
        print(f"[{margin}] trained {step} steps of {args.batch} in {time.monotonic() - t0:.0f} s")
    print(f"\nR@t on {len(test)} {test_split} crops (top {k} of {args.views} views, "
          f"symmetry-aware d_rot):")
    print(f"  {'margin':<16}{'R@20':>8}{'R@40':>8}")
    for margin, r in results.items():
        print(f"  {margin:<16}{100 * r[20]:>7.1f}%{100 * r[40]:>7.1f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
