"""The smallest complete trainer on a scenegen dataset: an embedding of crops and depth views.

    python examples/train_embedding.py DATASET [--minutes 3] [--batch 32] [--workers 2]

Follows the paper's idea in miniature: a small CNN embeds an RGB crop, another embeds depth
views of the model, and a crop is pulled towards the depth view of its labelled viewpoint and
away from the others (symmetry-aware: every "equally right" view counts as a positive). Reads
only the documented interface: `scenegen.dataset.open`, `Dataset.__getitem__` and
`Dataset.depth_views`. Needs PyTorch (not a scenegen dependency).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

import scenegen.dataset

try:
    import torch
    from torch import nn
except ImportError:  # said clearly in main()
    torch = None

if torch is not None:
    class Crops(torch.utils.data.Dataset):
        """Crop, the symmetry-aware 'equally right' views, and the model id. Defined at module
        level so spawned DataLoader workers can unpickle it."""

        def __init__(self, root, split, views):
            self.ds = scenegen.dataset.open(root, split=split)  # pickles: spawned workers ok
            self.views = views

        def __len__(self):
            return len(self.ds)

        def __getitem__(self, i):
            s = self.ds[i]
            img = torch.from_numpy(s["rgb"]).permute(2, 0, 1).float() / 255.0
            dist = np.asarray(s[f"view_dist_{self.views}"], dtype=np.float32)
            positive = torch.from_numpy(dist <= dist.min() + 1.0)
            return img, positive, s["model_id"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset")
    ap.add_argument("--minutes", type=float, default=3.0)
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--views", type=int, default=80, choices=[80, 168])
    args = ap.parse_args(argv)
    if torch is None:
        print("examples/train_embedding.py needs PyTorch, which scenegen does not install: "
              "pip install torch (a CPU build is enough to try it)", file=sys.stderr)
        return 2

    def encoder(channels):
        return nn.Sequential(
            nn.Conv2d(channels, 16, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(16, 32, 5, stride=2, padding=2), nn.ReLU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.ReLU(),
            nn.AdaptiveAvgPool2d(1), nn.Flatten(), nn.Linear(64, 64))

    train = Crops(args.dataset, "train", args.views)
    if len(train) == 0:
        print(f"{args.dataset}: no training samples", file=sys.stderr)
        return 2
    loader = torch.utils.data.DataLoader(
        train, batch_size=args.batch, shuffle=True, num_workers=args.workers,
        multiprocessing_context="spawn" if args.workers else None, drop_last=True)
    f_img, f_depth = encoder(3), encoder(1)
    opt = torch.optim.Adam(list(f_img.parameters()) + list(f_depth.parameters()), lr=1e-3)
    depth_cache: dict = {}

    def views_of(mid):
        if mid not in depth_cache:
            depth_cache[mid] = torch.from_numpy(
                np.ascontiguousarray(train.ds.depth_views(mid, args.views)))[:, None]
        return depth_cache[mid]

    t_end = time.monotonic() + 60 * args.minutes
    step = 0
    while time.monotonic() < t_end:
        for img, positive, mids in loader:
            e_img = nn.functional.normalize(f_img(img), dim=1)
            loss = 0.0
            for k, mid in enumerate(mids):  # contrast the crop against its model's views
                e_views = nn.functional.normalize(f_depth(views_of(mid)), dim=1)
                logits = e_views @ e_img[k] / 0.1
                log_p = logits.log_softmax(0)
                loss = loss - torch.logsumexp(log_p[positive[k]], 0)
            loss = loss / len(mids)
            opt.zero_grad()
            loss.backward()
            opt.step()
            if step % 10 == 0:
                print(f"step {step}: loss {loss.item():.3f}", flush=True)
            step += 1
            if time.monotonic() >= t_end:
                break
    print(f"trained {step} steps of {args.batch} crops")
    return 0


if __name__ == "__main__":
    sys.exit(main())
