"""The paper's pose network ("Pose Estimation for Objects with Rotational Symmetry", Section
III), its losses and its training, in PyTorch (not a scenegen dependency: only this module and
regress.py import it).

g_rgb embeds a crop and g_depth a depth view of the CAD model, each
C(8, 32, 2) - ReLU - P(2, 1) - C(4, 64, 1) - ReLU - P(2, 1) - C(3, 64, 1) - ReLU - P(2, 1) -
FC(124) - ReLU - FC(64) - L2 norm; s(x, v_j) = g_rgb(x) . g_depth(v_j) is their score, and a
crop's pose is the view of the highest score. How it is trained is a `Learner`
(learners.py). Each training step embeds the depth views of each model in the batch once
(not once per crop); evaluation embeds every model's views once.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import torch
from torch import nn

from .data import CropSet
from .learners import DEFAULT, MARGINS, Learner, side
from .scoring import best_match, metrics, top_k


def device() -> torch.device:
    """A CUDA GPU where torch finds one, else the CPU."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def branch(channels: int, size: int) -> nn.Sequential:
    """The paper's g_rgb (3 channels, 4 with the mask) or g_depth (1) for `size` px inputs."""
    side_px = side(size)
    return nn.Sequential(
        nn.Conv2d(channels, 32, 8, stride=2), nn.ReLU(), nn.MaxPool2d(2, 1),
        nn.Conv2d(32, 64, 4, stride=1), nn.ReLU(), nn.MaxPool2d(2, 1),
        nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(), nn.MaxPool2d(2, 1),
        nn.Flatten(), nn.Linear(64 * side_px * side_px, 124), nn.ReLU(), nn.Linear(124, 64))


class PoseNet(nn.Module):
    """The two towers; with the learner's `prior`, a view bias per training part (`parts`:
    their keys, CropSet.part_keys; `n_views` a part)."""

    def __init__(self, learner: Learner = DEFAULT, parts=(), n_views: int = 0):
        super().__init__()
        self.learner = learner
        self.g_rgb = branch(4 if learner.mask else 3, learner.size)
        self.g_depth = branch(1, learner.view_size)
        # soft-ce's temperature, learned (log of it); the paper's softmax has none
        self.log_t = nn.Parameter(torch.tensor(math.log(0.1))) if learner.loss == "soft-ce" \
            else None
        self.parts = tuple(parts) if learner.prior else ()
        if learner.prior and not (self.parts and n_views):
            raise ValueError(f"learner {learner.name}: a view prior needs its parts and views")
        self.bias = nn.Parameter(torch.zeros(len(self.parts), n_views)) if self.parts else None
        self.init_kwargs = {"parts": list(self.parts), "n_views": n_views} if self.parts else {}

    def part_index(self, crops: CropSet) -> np.ndarray:
        """(N,) each crop's training part (its row of `bias`), -1 for a part the prior
        was not trained on (its bias is then zero)."""
        index = {k: i for i, k in enumerate(self.parts)}
        of_model = np.asarray([index.get(k, -1) for k in crops.part_keys()], np.int64)
        return of_model[crops.model] if len(crops) else np.zeros(0, np.int64)

    def embed_rgb(self, img: torch.Tensor) -> torch.Tensor:
        """(B, C, S, S) -> (B, 64) unit vectors."""
        return nn.functional.normalize(self.g_rgb(img), dim=1)

    def embed_views(self, views: torch.Tensor) -> torch.Tensor:
        """(M, V, 1, S, S) depth views of M models -> (M, V, 64) unit vectors."""
        m, v = views.shape[:2]
        return nn.functional.normalize(self.g_depth(views.flatten(0, 1)), dim=1).view(m, v, -1)

    def scores(self, e_img: torch.Tensor, e_views: torch.Tensor, model: torch.Tensor,
               part: torch.Tensor | None = None) -> torch.Tensor:
        """(B, V) s(x, v_j): each crop's embedding (B, 64) against its model's views
        (`e_views` (M, V, 64), `model` (B,) indices into it), plus its part's view bias
        with a prior (`part` (B,): part_index)."""
        s = torch.einsum("bd,bvd->bv", e_img, e_views[model])
        if self.bias is not None and part is not None:
            s = s + self.bias[part.clamp(min=0)] * (part >= 0).unsqueeze(1).to(s.dtype)
        return s


def hinge(f: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """The paper's structured hinge, averaged over the batch: `f` (B, V) the scores it
    compares (the softmax probabilities, or the raw scores), `dist` (B, V) radians."""
    best = dist.argmin(dim=1, keepdim=True)
    margin = dist - dist.gather(1, best)
    return (margin + f - f.gather(1, best)).clamp(min=0).sum(dim=1).mean()


def loss_of(net: PoseNet, s: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """The learner's loss of scores `s` (B, V) against distances `dist` (B, V) radians."""
    kind = net.learner.loss
    if kind == "hinge":
        return hinge(s, dist)
    if kind == "hinge-softmax":
        return hinge(torch.softmax(s, dim=1), dist)
    target = torch.softmax(-dist / net.learner.target_width_rad, dim=1)
    return -(target * torch.log_softmax(s / torch.exp(net.log_t), dim=1)).sum(dim=1).mean()


def inputs(crops: CropSet, learner: Learner) -> np.ndarray:
    """(N, C, S, S) the network's input: the crops' RGB, and their masks with `mask`."""
    if learner.size != crops.rgb.shape[-1]:
        raise ValueError(f"the crops are {crops.rgb.shape[-1]} px, the learner takes "
                         f"{learner.size}: load them at its size")
    if not learner.mask:
        return crops.rgb
    if crops.mask is None:
        raise ValueError("the learner takes the crops' masks: load them with masks=True")
    if crops.mask_source != learner.mask_source:
        raise ValueError(f"the learner takes {learner.mask_source} masks, the crops hold "
                         f"{crops.mask_source} ones: load them with "
                         f"mask_source={learner.mask_source!r}")
    return np.concatenate([crops.rgb, crops.mask], axis=1)


def _augment(x: torch.Tensor, rng: np.random.Generator) -> torch.Tensor:
    """Brightness, contrast, tint and noise on the RGB channels, a shift of up to 2 px of
    every channel, each drawn per crop from `rng`."""
    b = x.shape[0]

    def u(lo, hi, shape):
        return torch.from_numpy(rng.uniform(lo, hi, shape).astype(np.float32)).to(x.device)

    rgb = x[:, :3] * u(0.7, 1.3, (b, 1, 1, 1)) * u(0.85, 1.15, (b, 3, 1, 1)) + u(-0.1, 0.1, (b, 1, 1, 1))
    rgb = rgb + torch.from_numpy(rng.normal(0, 0.03, tuple(rgb.shape)).astype(np.float32)).to(x.device)
    out = torch.cat([rgb.clamp(0, 1), x[:, 3:]], dim=1)
    dy, dx = (int(v) for v in rng.integers(-2, 3, size=2))
    return torch.roll(out, shifts=(dy, dx), dims=(2, 3))


def train(crops: CropSet, margin: str, learner: Learner = DEFAULT, seed: int = 0,
          on: torch.device | None = None, log=None, val: CropSet | None = None,
          eval_every: int = 100, patience: int = 4, **overrides) -> tuple[PoseNet, dict]:
    """A PoseNet trained on `crops` the `learner`'s way (`overrides`: any of its fields,
    e.g. steps=, lr=) from `seed` (the same seed gives the same network on the same
    device); returns it and {"seconds", "steps", "loss_first", "loss_last", "device",
    "learner"}. `log(step, loss)` is called every 50 steps.

    With `val` (crops of other models than `crops`'), the paper's stopping rule: every
    `eval_every` steps the network is scored on `val` by the margin's own distances (the
    naive margin never sees a symmetry label), training stops when `patience` scores in a
    row did not improve on the best, and the best-scoring network is returned ("best_step",
    "val_R@20", "val_curve" in the dict). Without, the network of the last step.

    A step's crops are `batch // models_per_step` crops of each of `models_per_step` models
    (drawn in proportion to their crops): the cost of a step is its models' depth views
    (80 each), embedded once per step, so a few models a step keep it cheap."""
    learner = _learner_for(crops, margin, learner, overrides)
    on = on or device()
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = PoseNet(learner, crops.part_keys(), crops.sym_dist.shape[1]).to(on)
    opt = torch.optim.Adam(net.parameters(), lr=learner.lr)
    x, views, dist, model = _on_device(crops, learner, margin, on)
    part = model  # with a prior, its parts are these crops' models, in their order
    draw = _batches(crops, rng, learner.batch, learner.models_per_step)
    losses = []
    stop = _BestOnVal(val, margin, eval_every, patience, learner.steps)
    net.train()
    step = 0
    for step in range(1, learner.steps + 1):
        rows = torch.from_numpy(draw()).to(on)
        used, local = torch.unique(model[rows], return_inverse=True)
        e_views = net.embed_views(views[used])  # once per model of the batch
        xb = _augment(x[rows], rng) if learner.augment else x[rows]
        s = net.scores(net.embed_rgb(xb), e_views, local, part[rows] if learner.prior else None)
        losses.append(_descend(opt, loss_of(net, s, dist[rows])))
        if log is not None and (step % 50 == 0 or step == learner.steps):
            log(step, float(np.mean(losses[-50:])))
        if stop.after(net, step):
            break
    info = trained_info(t0, step, losses, on, learner)
    stop.restore(net, info)
    return net, info


def _learner_for(crops: CropSet, margin: str, learner: Learner, overrides: dict) -> Learner:
    """train's learner with its `overrides`; ValueError for an unknown margin, no crops or
    a regression head (regress.py trains those)."""
    if margin not in MARGINS:
        raise ValueError(f"margin {margin!r}: one of {', '.join(MARGINS)}")
    if not len(crops):
        raise ValueError("no crops to train on")
    learner = dataclasses.replace(learner, **overrides) if overrides else learner
    if learner.regresses:
        raise ValueError(f"learner {learner.name}: a {learner.head} head trains in "
                         f"regress.py (runs.learner_module picks it)")
    return learner


def _on_device(crops: CropSet, learner: Learner, margin: str, on) -> tuple:
    """(inputs, depth views, the margin's view distances, model index) of the crops as
    tensors on `on`."""
    dist = crops.sym_dist if margin == "symmetry-aware" else crops.naive_dist
    return (torch.from_numpy(inputs(crops, learner)).to(on),
            torch.from_numpy(crops.views).to(on), torch.from_numpy(dist).to(on),
            torch.from_numpy(crops.model).to(on))


def _descend(opt, loss: torch.Tensor) -> float:
    """One optimiser step down `loss`; returns its value."""
    opt.zero_grad()
    loss.backward()
    opt.step()
    return float(loss.detach())


class _BestOnVal:
    """The paper's stopping rule (train's docstring): `after(net, step)` scores the network
    on `val` every `every` steps (and at the last) and says whether to stop; `restore`
    loads the best-scoring network back and records it. Without `val`, never stops."""

    def __init__(self, val: CropSet | None, margin: str, every: int, patience: int,
                 steps: int):
        self.val, self.margin, self.every, self.patience, self.steps = (
            val, margin, every, patience, steps)
        self.best = {"score": -1.0, "step": 0, "state": None}
        self.curve: list = []

    def after(self, net: PoseNet, step: int) -> bool:
        if self.val is None or not len(self.val) or (step % self.every and step != self.steps):
            return False
        score = evaluate(net, self.val, self.margin)["all"]["R@20"]
        net.train()
        self.curve.append([step, score])
        if score > self.best["score"]:
            self.best = {"score": score, "step": step,
                         "state": {k: v.detach().clone() for k, v in net.state_dict().items()}}
            return False
        return step - self.best["step"] >= self.patience * self.every

    def restore(self, net: PoseNet, info: dict) -> None:
        if self.best["state"] is not None:
            net.load_state_dict(self.best["state"])
            info.update({"best_step": self.best["step"], "val_R@20": self.best["score"],
                         "val_curve": self.curve})


def trained_info(t0: float, steps: int, losses: list, on, learner: Learner) -> dict:
    """What a training returns beside its network (network.train's, regress.train's)."""
    return {"seconds": round(time.perf_counter() - t0, 2), "steps": steps,
            "loss_first": float(np.mean(losses[:20])),
            "loss_last": float(np.mean(losses[-20:])), "device": str(on),
            "learner": learner.key()}


def _batches(crops: CropSet, rng: np.random.Generator, batch: int, models_per_step: int):
    """draw() -> a step's crop rows: `batch // models_per_step` crops of each of
    `models_per_step` models drawn without replacement, in proportion to their crops."""
    by_model = [np.nonzero(crops.model == m)[0] for m in range(len(crops.models))]
    weight = np.array([len(r) for r in by_model], dtype=np.float64)
    present = np.nonzero(weight)[0]
    n = min(models_per_step, len(present))
    per = max(1, batch // max(1, n))
    p = weight[present] / weight[present].sum()

    def draw() -> np.ndarray:
        ms = rng.choice(present, size=n, replace=False, p=p)
        return np.concatenate([rng.choice(by_model[m], size=per) for m in ms])

    return draw


def save(net: nn.Module, path) -> None:
    """The network's learner and weights to `path` (torch's format); a PoseNet or a
    regress.RotationNet."""
    torch.save({"learner": net.learner.key(), "state": net.state_dict(),
                "init": getattr(net, "init_kwargs", {})}, path)


def learner_of_doc(doc: dict) -> Learner:
    """The Learner a saved network's file records (one saved before mask_source: exact)."""
    return Learner(**{"mask_source": "exact", **doc["learner"]})


def load(path, net_class=None) -> nn.Module:
    """The network `save` wrote (a `net_class`, default PoseNet), on `device()`."""
    doc = torch.load(path, map_location="cpu")
    net = (net_class or PoseNet)(learner_of_doc(doc), **doc.get("init", {}))
    net.load_state_dict(doc["state"])
    return net.to(device())


@torch.no_grad()
def predict(net: PoseNet, crops: CropSet, chunk: int = 256) -> np.ndarray:
    """(N, V) scores of every crop against its model's views (each model's views embedded once)."""
    on = next(net.parameters()).device
    net.eval()
    if not len(crops):
        return np.zeros((0, crops.sym_dist.shape[1]), np.float32)
    x = inputs(crops, net.learner)
    e_views = torch.cat([net.embed_views(torch.from_numpy(crops.views[a:a + 16]).to(on))
                         for a in range(0, len(crops.views), 16)])
    model = torch.from_numpy(crops.model).to(on)
    part = torch.from_numpy(net.part_index(crops)).to(on) if net.bias is not None else None
    out = []
    for a in range(0, len(crops), chunk):
        img = torch.from_numpy(x[a:a + chunk]).to(on)
        out.append(net.scores(net.embed_rgb(img), e_views, model[a:a + chunk],
                              None if part is None else part[a:a + chunk]).cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, crops.sym_dist.shape[1]), np.float32)


def evaluate(net: PoseNet, crops: CropSet, by: str = "symmetry-aware") -> dict:
    """The paper's scores on `crops`, symmetry-aware (`by="naive"`: by the pose alone, what
    a pipeline without symmetry labels can measure): {"all", "symmetric", "asymmetric"}, each
    `scoring.metrics` (R@20, R@40, d_rot_avg, n)."""
    dist = crops.sym_dist if by == "symmetry-aware" else crops.naive_dist
    k = top_k(dist.shape[1])
    best = best_match(predict(net, crops), np.degrees(dist), k)
    sym = crops.symmetric_rows()
    return {"all": metrics(best), "symmetric": metrics(best[sym]),
            "asymmetric": metrics(best[~sym])}
