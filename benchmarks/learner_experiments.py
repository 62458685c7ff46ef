"""The learner experiments of 2026-12-22 (README "What the data teaches", "The learner's
choices"), as they were run: one network per call, seed 0, the symmetry-aware margin,
trained on one fixed train set and scored on the three test sets, one JSON line appended
to ROOT/results.jsonl (benchmarks/results/learner-experiments-2026-12-22.jsonl holds the
lines of that day).

    SCENEGEN_EXP_ROOT=/tmp/exp python benchmarks/learner_experiments.py NAME key=value ...
    e.g.  ... ce-mask loss=ce mask=1 per=8        ... sm loss=softmax

keys (defaults): size=32 vsize=32 mask=0 seed=0 lr=3e-4 temp=0 margin=sym loss=raw
(raw: the hinge on raw scores; softmax / softmax-t: on their softmax, the paper's form, with
a fixed or a learned temperature; ce: soft cross-entropy towards softmax(-d / 0.1 rad), what
scenegen.learn's default learner became) steps=1000 models=4 per=8 (crops a model a step)
aug=0. A one-off research script kept for the record, not a supported tool: the supported
comparison is `benchmarks/teach.py --learners`. Needs torch. ROOT holds the four builds,
made by benchmarks/learner_experiments_build.sh (about 25 minutes here; ROOT is about
0.9 GB, remove it when done).
"""

import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch import nn

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from scenegen.learn import data as ldata
from scenegen.learn.network import branch
from scenegen.learn.scoring import best_match, chance, metrics, top_k

ROOT = Path(os.environ.get("SCENEGEN_EXP_ROOT", "/tmp/exp"))
torch.set_num_threads(2)


def cached(name, size, masks):
    p = ROOT / f"cache-{name}-{size}{'-m' if masks else ''}.npz"
    if p.exists():
        z = np.load(p, allow_pickle=True)
        return {k: z[k] for k in z.files}
    cs = ldata.load(ROOT / name, size=size)
    d = {
        "rgb": cs.rgb,
        "sym": cs.sym_dist,
        "naive": cs.naive_dist,
        "model": cs.model,
        "views": cs.views,
        "symmetric": cs.symmetric,
        "models": np.array(cs.models, dtype=object),
    }
    if masks:
        from scenegen import dataset

        ds = dataset.open(ROOT / name)
        m = []
        for a in range(0, len(ds), 512):
            b = ds.batch(np.arange(a, min(len(ds), a + 512)))
            m.append(ldata.area_resize(b["mask"].astype(np.float32), size)[:, None])
        d["mask"] = np.concatenate(m)
    np.savez(p, **d)
    return d


class Net(nn.Module):
    def __init__(self, size, in_ch, vsize, temp):
        super().__init__()
        self.g_rgb, self.g_depth = branch(in_ch, size), branch(1, vsize)
        self.log_t = nn.Parameter(torch.tensor(float(np.log(temp)))) if temp else None

    def emb_rgb(self, x):
        return nn.functional.normalize(self.g_rgb(x), dim=1)

    def emb_views(self, v):
        m, n = v.shape[:2]
        return nn.functional.normalize(self.g_depth(v.flatten(0, 1)), dim=1).view(m, n, -1)


def run(cfg):
    size, vsize = cfg["size"], cfg["vsize"]
    masks = cfg["mask"]
    tr = cached("train", size, masks)
    if vsize != size:
        trv = cached("train", vsize, False)
        tr["views"] = trv["views"]
    tests = {}
    for t in ("set1", "set2", "set3"):
        if (ROOT / t / "manifest.json").exists():
            d = cached(t, size, masks)
            if vsize != size:
                d["views"] = cached(t, vsize, False)["views"]
            tests[t] = d
    torch.manual_seed(cfg["seed"])
    rng = np.random.default_rng(cfg["seed"])
    net = Net(size, 4 if masks else 3, vsize, cfg["temp"])
    opt = torch.optim.Adam(net.parameters(), lr=cfg["lr"])
    x = torch.from_numpy(tr["rgb"])
    if masks:
        x = torch.cat([x, torch.from_numpy(tr["mask"])], 1)
    views = torch.from_numpy(tr["views"])
    dist = torch.from_numpy(tr["sym"] if cfg["margin"] == "sym" else tr["naive"])
    model = tr["model"]
    by_model = [np.nonzero(model == m)[0] for m in range(len(tr["views"]))]
    w = np.array([len(r) for r in by_model], float)
    present = np.nonzero(w)[0]
    p = w[present] / w[present].sum()
    M, per = cfg["models"], cfg["per"]
    t0 = time.perf_counter()
    losses = []
    for step in range(1, cfg["steps"] + 1):
        ms = rng.choice(present, size=M, replace=False, p=p)
        rows = np.concatenate([rng.choice(by_model[m], size=per) for m in ms])
        local = torch.arange(M).repeat_interleave(per)
        xb = x[rows]
        if cfg["aug"]:
            xb = augment(xb, rng, masks)
        e = net.emb_rgb(xb)
        ev = net.emb_views(views[ms])
        s = torch.einsum("bd,bvd->bv", e, ev[local])
        d = dist[rows]
        loss = loss_fn(cfg["loss"], s, d, net)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss))
        if step % 200 == 0:
            print(
                f"  step {step} loss {np.mean(losses[-200:]):.4f} {time.perf_counter() - t0:.0f}s",
                flush=True,
            )
    train_s = time.perf_counter() - t0
    out = {"cfg": cfg, "train_s": round(train_s, 1), "loss": float(np.mean(losses[-100:]))}
    sub = np.random.default_rng(0).choice(len(model), min(1500, len(model)), replace=False)
    evs = {
        "train": {
            k: (v[sub] if k in ("rgb", "sym", "naive", "model", "mask") else v)
            for k, v in tr.items()
        },
        **tests,
    }
    for name, d in evs.items():
        out[name] = evaluate(net, d, masks)
    print(json.dumps({k: v for k, v in out.items() if k != "cfg"}))
    return out


def augment(xb, rng, masks):
    b = xb.shape[0]
    rgb = xb[:, :3]
    gain = torch.from_numpy(rng.uniform(0.7, 1.3, (b, 1, 1, 1)).astype(np.float32))
    bias = torch.from_numpy(rng.uniform(-0.1, 0.1, (b, 1, 1, 1)).astype(np.float32))
    tint = torch.from_numpy(rng.uniform(0.85, 1.15, (b, 3, 1, 1)).astype(np.float32))
    rgb = (rgb * gain * tint + bias).clamp(0, 1)
    noise = torch.from_numpy(rng.normal(0, 0.03, rgb.shape).astype(np.float32))
    rgb = (rgb + noise).clamp(0, 1)
    out = torch.cat([rgb, xb[:, 3:]], 1) if masks else rgb
    # shifts of up to 2 px
    sh = rng.integers(-2, 3, size=2)
    out = torch.roll(out, shifts=(int(sh[0]), int(sh[1])), dims=(2, 3))
    return out


def loss_fn(kind, s, d, net):
    if kind == "raw":
        f = s
    elif kind in ("softmax", "softmax-t"):
        t = torch.exp(net.log_t) if net.log_t is not None else 1.0
        f = torch.softmax(s / t, dim=1)
    if kind in ("raw", "softmax", "softmax-t"):
        best = d.argmin(dim=1, keepdim=True)
        margin = d - d.gather(1, best)
        return (margin + f - f.gather(1, best)).clamp(min=0).sum(dim=1).mean()
    if kind == "ce":  # soft targets from distances, learnable temperature
        t = torch.exp(net.log_t)
        tgt = torch.softmax(-d / 0.1, dim=1)  # radians: 0.1 rad = 5.7 deg
        return -(tgt * torch.log_softmax(s / t, dim=1)).sum(dim=1).mean()
    raise ValueError(kind)


@torch.no_grad()
def evaluate(net, d, masks):
    x = torch.from_numpy(d["rgb"])
    if masks:
        x = torch.cat([x, torch.from_numpy(d["mask"])], 1)
    ev = torch.cat(
        [
            net.emb_views(torch.from_numpy(d["views"][a : a + 16]))
            for a in range(0, len(d["views"]), 16)
        ]
    )
    model = torch.from_numpy(d["model"])
    sc = []
    for a in range(0, len(x), 256):
        sc.append(
            torch.einsum("bd,bvd->bv", net.emb_rgb(x[a : a + 256]), ev[model[a : a + 256]]).numpy()
        )
    sc = np.concatenate(sc)
    deg = np.degrees(d["sym"])
    k = top_k(deg.shape[1])
    best = best_match(sc, deg, k)
    symm = d["symmetric"][d["model"]]
    ch = chance(deg, k)["R@20"]
    return {
        "R@20": round(100 * metrics(best)["R@20"], 1),
        "chance": round(100 * ch, 1),
        "sym": round(100 * metrics(best[symm])["R@20"], 1),
        "asym": round(100 * metrics(best[~symm])["R@20"], 1) if (~symm).any() else None,
        "n": int(len(best)),
    }


if __name__ == "__main__":
    cfg = {
        "size": 32,
        "vsize": 32,
        "mask": False,
        "seed": 0,
        "lr": 3e-4,
        "temp": 0.0,
        "margin": "sym",
        "loss": "raw",
        "steps": 1000,
        "models": 4,
        "per": 8,
        "aug": False,
    }
    name = sys.argv[1]
    for kv in sys.argv[2:]:
        k, v = kv.split("=")
        cfg[k] = type(cfg[k])(v) if not isinstance(cfg[k], bool) else v in ("1", "true", "True")
    if cfg["loss"] in ("softmax-t", "ce") and not cfg["temp"]:
        cfg["temp"] = 0.1
    res = run(cfg)
    with open(ROOT / "results.jsonl", "a") as f:
        f.write(json.dumps({"name": name, **res}) + "\n")
