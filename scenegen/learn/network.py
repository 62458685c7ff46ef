"""The paper's pose network ("Pose Estimation for Objects with Rotational Symmetry", Section
III-A), its loss and its training, in PyTorch (not a scenegen dependency: only this module
imports it).

g_rgb embeds an RGB crop and g_depth a depth view of the CAD model, each
C(8, 32, 2) - ReLU - P(2, 1) - C(4, 64, 1) - ReLU - P(2, 1) - C(3, 64, 1) - ReLU - P(2, 1) -
FC(124) - ReLU - FC(64) - L2 norm; the score of crop x and view v_j is
f(x, v_j) = g_rgb(x) . g_depth(v_j). The loss is the paper's structured hinge,
sum_j max(0, m_j + f(x, v_j) - f(x, v_bar)), v_bar the crop's nearest view under the margin's
distance and m_j = d(v, v_j) - d(v, v_bar) in radians, where d is
  - symmetry-aware: d_rot minimised over the model's symmetry group (`CropSet.sym_dist`), or
  - naive: d_rot of the pose alone (`CropSet.naive_dist`), what training without symmetry
    labels amounts to.
Each training step embeds the depth views of each model in the batch once (not once per
crop); evaluation embeds every model's views once. Inputs are as small as the CropSet was
loaded (32 px by default: the paper's network takes small inputs; the fully connected layer
is sized for it).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from torch import nn

from .data import CropSet
from .scoring import best_match, metrics, top_k

MARGINS = ("symmetry-aware", "naive")


def device() -> torch.device:
    """A CUDA GPU where torch finds one, else the CPU."""
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def _side(size: int) -> int:
    for k, s in ((8, 2), (2, 1), (4, 1), (2, 1), (3, 1), (2, 1)):
        size = (size - k) // s + 1
    if size < 1:
        raise ValueError("inputs under 22 pixels are too small for the paper's network")
    return size


def branch(channels: int, size: int) -> nn.Sequential:
    """The paper's g_rgb (3 channels) or g_depth (1 channel) for `size` x `size` inputs."""
    side = _side(size)
    return nn.Sequential(
        nn.Conv2d(channels, 32, 8, stride=2), nn.ReLU(), nn.MaxPool2d(2, 1),
        nn.Conv2d(32, 64, 4, stride=1), nn.ReLU(), nn.MaxPool2d(2, 1),
        nn.Conv2d(64, 64, 3, stride=1), nn.ReLU(), nn.MaxPool2d(2, 1),
        nn.Flatten(), nn.Linear(64 * side * side, 124), nn.ReLU(), nn.Linear(124, 64))


class PoseNet(nn.Module):
    def __init__(self, size: int = 32):
        super().__init__()
        self.size = size
        self.g_rgb, self.g_depth = branch(3, size), branch(1, size)

    def embed_rgb(self, img: torch.Tensor) -> torch.Tensor:
        """(B, 3, S, S) -> (B, 64) unit vectors."""
        return nn.functional.normalize(self.g_rgb(img), dim=1)

    def embed_views(self, views: torch.Tensor) -> torch.Tensor:
        """(M, V, 1, S, S) depth views of M models -> (M, V, 64) unit vectors."""
        m, v = views.shape[:2]
        return nn.functional.normalize(self.g_depth(views.flatten(0, 1)), dim=1).view(m, v, -1)

    def scores(self, e_img: torch.Tensor, e_views: torch.Tensor, model: torch.Tensor
               ) -> torch.Tensor:
        """(B, V) f(x, v_j): each crop's embedding (B, 64) against its model's views
        (`e_views` (M, V, 64), `model` (B,) indices into it)."""
        return torch.einsum("bd,bvd->bv", e_img, e_views[model])


def hinge(scores: torch.Tensor, dist: torch.Tensor) -> torch.Tensor:
    """The paper's structured hinge loss, averaged over the batch: `dist` (B, V) radians."""
    best = dist.argmin(dim=1, keepdim=True)
    margin = dist - dist.gather(1, best)
    return (margin + scores - scores.gather(1, best)).clamp(min=0).sum(dim=1).mean()


# Adam's rate: the paper trains its CNNs at 1e-4 until validation stops improving; 1e-3
# underfits here (the quick run's networks reached R@20 42 % on their own training crops,
# chance 29 %) and 3e-4 fits them (87 % after 1,200 steps on 548 crops of 27 parts)
LR = 3e-4


def train(crops: CropSet, margin: str, seed: int = 0, steps: int = 400, batch: int = 32,
          models_per_step: int = 4, lr: float = LR, on: torch.device | None = None,
          log=None, val: CropSet | None = None, eval_every: int = 100,
          patience: int = 4) -> tuple[PoseNet, dict]:
    """A PoseNet trained on `crops` for at most `steps` steps of `batch` crops drawn with
    `seed` (the same seed gives the same network on the same device); returns it and
    {"seconds", "steps", "loss_first", "loss_last", "device"}. `log(step, loss)` is called
    every 50 steps.

    With `val` (crops of other models than `crops`'), the paper's stopping rule: every
    `eval_every` steps the network is scored on `val` by the margin's own distances (the
    naive margin never sees a symmetry label), training stops when `patience` scores in a
    row did not improve on the best, and the best-scoring network is returned ("best_step",
    "val_R@20", "val_curve" in the dict). Without, the network of the last step.

    A step's crops are `batch // models_per_step` crops of each of `models_per_step` models
    (drawn in proportion to their crops): the cost of a step is its models' depth views
    (80 each), embedded once per step, so a few models a step keep it cheap (measured on 2
    cores at 32 px: 4 models 0.23 s a step, 8 models 0.45 s)."""
    if margin not in MARGINS:
        raise ValueError(f"margin {margin!r}: one of {', '.join(MARGINS)}")
    if not len(crops):
        raise ValueError("no crops to train on")
    on = on or device()
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = PoseNet(crops.rgb.shape[-1]).to(on)
    opt = torch.optim.Adam(net.parameters(), lr=lr)
    rgb = torch.from_numpy(crops.rgb).to(on)
    views = torch.from_numpy(crops.views).to(on)
    dist = torch.from_numpy(crops.sym_dist if margin == "symmetry-aware" else crops.naive_dist).to(on)
    model = torch.from_numpy(crops.model).to(on)
    draw = _batches(crops, rng, batch, models_per_step)
    losses = []
    best = {"score": -1.0, "step": 0, "state": None}
    curve = []
    net.train()
    step = 0
    for step in range(1, steps + 1):
        rows = torch.from_numpy(draw()).to(on)
        used, local = torch.unique(model[rows], return_inverse=True)
        e_views = net.embed_views(views[used])  # once per model of the batch
        loss = hinge(net.scores(net.embed_rgb(rgb[rows]), e_views, local), dist[rows])
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
        if log is not None and (step % 50 == 0 or step == steps):
            log(step, float(np.mean(losses[-50:])))
        if val is not None and len(val) and (step % eval_every == 0 or step == steps):
            score = evaluate(net, val, margin)["all"]["R@20"]
            net.train()
            curve.append([step, score])
            if score > best["score"]:
                best = {"score": score, "step": step,
                        "state": {k: v.detach().clone() for k, v in net.state_dict().items()}}
            elif step - best["step"] >= patience * eval_every:
                break
    info = {"seconds": round(time.perf_counter() - t0, 2), "steps": step,
            "loss_first": float(np.mean(losses[:20])),
            "loss_last": float(np.mean(losses[-20:])), "device": str(on)}
    if best["state"] is not None:
        net.load_state_dict(best["state"])
        info.update({"best_step": best["step"], "val_R@20": best["score"], "val_curve": curve})
    return net, info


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


def save(net: PoseNet, path) -> None:
    """The network's weights to `path` (torch's format)."""
    torch.save(net.state_dict(), path)


def load(path, size: int) -> PoseNet:
    """A PoseNet for `size` px inputs with the weights `save` wrote, on `device()`."""
    net = PoseNet(size)
    net.load_state_dict(torch.load(path, map_location="cpu"))
    return net.to(device())


@torch.no_grad()
def predict(net: PoseNet, crops: CropSet, chunk: int = 256) -> np.ndarray:
    """(N, V) scores of every crop against its model's views (each model's views embedded once)."""
    on = next(net.parameters()).device
    net.eval()
    if not len(crops):
        return np.zeros((0, crops.sym_dist.shape[1]), np.float32)
    e_views = torch.cat([net.embed_views(torch.from_numpy(crops.views[a:a + 16]).to(on))
                         for a in range(0, len(crops.views), 16)])
    model = torch.from_numpy(crops.model).to(on)
    out = []
    for a in range(0, len(crops), chunk):
        img = torch.from_numpy(crops.rgb[a:a + chunk]).to(on)
        out.append(net.scores(net.embed_rgb(img), e_views, model[a:a + chunk]).cpu().numpy())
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
