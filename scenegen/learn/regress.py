"""The symmetry labels judged where most pose trainers meet symmetry: a network that regresses
one rotation (as PoseCNN, GDR-Net and EPOS-like heads do) instead of ranking views.

The crop tower is the paper's g_rgb (network.branch, RGB and the learner's mask channel),
followed by a 6D rotation head (Zhou et al., "On the Continuity of Rotation Representations
in Neural Networks", 2019: two 3-vectors made orthonormal by Gram-Schmidt, the third their
cross product). It predicts each crop's allocentric rotation R (model to camera).

Two heads (the learner's `head`):
- "rotation": one rotation for any part. The rotation is of the part's own model frame,
  which the generator and the CAD file fix, not a frame shared by the parts: with nothing
  telling it which part it sees, the head must tell each part's frame from its crop alone.
- "rotation-per-part": one output per training part, the crop's own part's chosen (PoseCNN's
  class-specific rotation branch; GDR-Net's per-object heads): the instance-level regressor
  those trainers are. It knows only its training parts (`parts`, by source digest), so it is
  scored on seen parts alone.

Its loss is 1 - cos^2 of half the geodesic angle between the prediction P and the truth,
sin^2(theta / 2) = (3 - tr(P^T R)) / 4, a smooth function of the paper's d_rot:
- "symmetry-aware": minimised over the part's symmetry group (every R S equally right): the
  discrete elements D each, and a continuous axis a in closed form, max over phi of
  tr(M rot(a, phi)) = a^T M a + sqrt((tr M - a^T M a)^2 + tr(M [a]x)^2), M = P^T R D;
- "naive": the pose alone (the symmetric twins of a pose are wrong answers).
It is zero for a pose and for each of its symmetric twins (symmetry-aware).

Scored as every table scores (scoring.metrics): the symmetry-aware d_rot of the predicted
rotation to the truth (posemath.labels.sym_d_rot, numpy, exact for a continuous axis), R@20,
R@40 and its mean; the blind floor of a one-rotation answer is the best single view
(floors.best_cover with k = 1).
"""

from __future__ import annotations

import time

import numpy as np
import torch
from torch import nn

from .data import CropSet
from .learners import MARGINS
from .scoring import metrics


def rot6d_to_matrix(x: torch.Tensor) -> torch.Tensor:
    """(B, 6) -> (B, 3, 3) rotation matrices whose columns are Gram-Schmidt of x's halves."""
    a, b = x[:, :3], x[:, 3:]
    c1 = nn.functional.normalize(a, dim=1)
    c2 = nn.functional.normalize(b - (c1 * b).sum(dim=1, keepdim=True) * c1, dim=1)
    return torch.stack([c1, c2, torch.cross(c1, c2, dim=1)], dim=-1)


class RotationNet(nn.Module):
    """The paper's crop tower and a 6D rotation head: one for any part, or one per part of
    `parts` (source digests) with the "rotation-per-part" head."""

    def __init__(self, learner, parts: tuple[str, ...] | list[str] = ()):
        from .network import branch

        super().__init__()
        self.learner = learner
        self.parts = tuple(parts) if learner.head == "rotation-per-part" else ()
        if learner.head == "rotation-per-part" and not self.parts:
            raise ValueError(f"learner {learner.name}: a per-part head needs its parts")
        self.init_kwargs = {"parts": list(self.parts)} if self.parts else {}  # network.save
        self.g_rgb = branch(4 if learner.mask else 3, learner.size)
        self.head = nn.Sequential(nn.ReLU(), nn.Linear(64, 6 * max(1, len(self.parts))))

    def forward(self, img: torch.Tensor, part: torch.Tensor | None = None) -> torch.Tensor:
        """(B, C, S, S) crops -> (B, 3, 3) rotations; `part` (B,): each crop's index in
        `parts` (per-part head only)."""
        out = self.head(self.g_rgb(img))
        if self.parts:
            out = out.view(len(out), len(self.parts), 6)[torch.arange(len(out)), part]
        return rot6d_to_matrix(out)

    def part_of(self, crops: CropSet) -> np.ndarray:
        """(N,) each crop's index in `parts` (zeros without a per-part head); ValueError
        naming a part this network was not trained on."""
        if not self.parts:
            return np.zeros(len(crops), np.int64)
        index = {d: i for i, d in enumerate(self.parts)}
        keys = crops.part_keys()
        unknown = sorted({crops.models[m] for m in np.unique(crops.model)
                          if keys[m] not in index})
        if unknown:
            raise ValueError(f"a per-part rotation head knows only its {len(self.parts)} "
                             f"training parts, not {len(unknown)} of these crops' "
                             f"(e.g. {unknown[0]}): score it on seen parts")
        return np.asarray([index[keys[m]] for m in crops.model], np.int64)


def groups(crops: CropSet, margin: str) -> tuple[np.ndarray, np.ndarray]:
    """Each model's symmetry group as the loss takes it: (M, D, 3, 3) discrete elements
    (padded by repeating the identity), (M, 3) the continuous axis (zeros: none); the naive
    margin's group is the identity alone."""
    from ..posemath.rotations import quat_to_matrix
    from ..posemath.symmetry import group

    m = len(crops.models)
    if margin == "naive" or not crops.sym_orders:
        return np.tile(np.eye(3), (m, 1, 1, 1)), np.zeros((m, 3))
    gs = [group(tuple(o)) for o in crops.sym_orders]
    d = max(len(g.discrete) for g in gs)
    mats = np.tile(np.eye(3), (m, d, 1, 1))
    axes = np.zeros((m, 3))
    for i, g in enumerate(gs):
        mats[i, :len(g.discrete)] = quat_to_matrix(g.discrete)
        if g.axis is not None:
            axes[i] = g.axis
    return mats, axes


def loss(pred: torch.Tensor, truth: torch.Tensor, mats: torch.Tensor, axes: torch.Tensor
         ) -> torch.Tensor:
    """(B,) sin^2 of half the smallest geodesic angle between `pred` (B, 3, 3) and the
    truth `truth` (B, 3, 3) times any element of its group (`mats` (B, D, 3, 3), `axes`
    (B, 3): module docstring)."""
    m = torch.einsum("bji,bjk,bdkl->bdil", pred, truth, mats)  # P^T R D
    tr = m.diagonal(dim1=-2, dim2=-1).sum(-1)  # (B, D)
    a = axes[:, None, :].expand(-1, m.shape[1], -1)  # (B, D, 3)
    alpha = torch.einsum("bdi,bdij,bdj->bd", a, m, a)
    zero = torch.zeros_like(a[..., 0])
    k = torch.stack([torch.stack([zero, -a[..., 2], a[..., 1]], -1),
                     torch.stack([a[..., 2], zero, -a[..., 0]], -1),
                     torch.stack([-a[..., 1], a[..., 0], zero], -1)], -2)  # [a]x
    gamma = (m * k.transpose(-1, -2)).sum((-1, -2))
    has = (axes.abs().sum(dim=1) > 0)[:, None]
    best = torch.where(has, alpha + torch.sqrt((tr - alpha) ** 2 + gamma ** 2 + 1e-12), tr)
    return ((3.0 - best.max(dim=1).values) / 4.0).clamp(min=0.0)


def train(crops: CropSet, margin: str, learner, seed: int = 0, on=None, log=None,
          **_) -> tuple[RotationNet, dict]:
    """A RotationNet trained on `crops` with `margin`'s loss (the learner's steps, lr,
    batch, models_per_step, augment), from `seed`; returns it and the same info dict as
    network.train."""
    from .network import _augment, _batches, _descend, device, inputs, trained_info

    if margin not in MARGINS:
        raise ValueError(f"margin {margin!r}: one of {', '.join(MARGINS)}")
    if not len(crops) or crops.quat is None:
        raise ValueError("no crops with rotations to train on (data.load gives them)")
    from ..posemath.rotations import quat_to_matrix

    on = on or device()
    t0 = time.perf_counter()
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = RotationNet(learner, crops.part_keys()).to(on)
    opt = torch.optim.Adam(net.parameters(), lr=learner.lr)
    x = torch.from_numpy(inputs(crops, learner)).to(on)
    truth = torch.from_numpy(quat_to_matrix(crops.quat).astype(np.float32)).to(on)
    mats, axes = groups(crops, margin)
    mats = torch.from_numpy(mats.astype(np.float32)).to(on)
    axes = torch.from_numpy(axes.astype(np.float32)).to(on)
    model = torch.from_numpy(crops.model).to(on)
    part = torch.from_numpy(net.part_of(crops)).to(on)
    draw = _batches(crops, rng, learner.batch, learner.models_per_step)
    losses = []
    net.train()
    for step in range(1, learner.steps + 1):
        rows = torch.from_numpy(draw()).to(on)
        xb = _augment(x[rows], rng) if learner.augment else x[rows]
        m = model[rows]
        losses.append(_descend(opt, loss(net(xb, part[rows]), truth[rows], mats[m],
                                         axes[m]).mean()))
        if log is not None and (step % 50 == 0 or step == learner.steps):
            log(step, float(np.mean(losses[-50:])))
    return net, trained_info(t0, learner.steps, losses, on, learner)


def save(net: RotationNet, path) -> None:
    """The network's learner and weights to `path` (network.save's format)."""
    from . import network

    network.save(net, path)


def load(path) -> RotationNet:
    """The RotationNet `save` wrote, on the device network.device() picks."""
    from . import network

    return network.load(path, RotationNet)


@torch.no_grad()
def predict(net: RotationNet, crops: CropSet, chunk: int = 256) -> np.ndarray:
    """(N, 4) each crop's predicted rotation as a quaternion (w, x, y, z)."""
    from ..posemath.rotations import matrix_to_quat
    from .network import inputs

    on = next(net.parameters()).device
    net.eval()
    if not len(crops):
        return np.zeros((0, 4))
    x = inputs(crops, net.learner)
    part = torch.from_numpy(net.part_of(crops))
    out = [net(torch.from_numpy(x[a:a + chunk]).to(on), part[a:a + chunk].to(on)).cpu().numpy()
           for a in range(0, len(crops), chunk)]
    return matrix_to_quat(np.concatenate(out).astype(np.float64))


def errors_deg(crops: CropSet, pred_quat: np.ndarray) -> np.ndarray:
    """(N,) degrees: the symmetry-aware d_rot of each predicted rotation to its crop's."""
    from ..posemath.labels import sym_d_rot
    from ..posemath.symmetry import group

    out = np.zeros(len(crops))
    for i, orders in enumerate(crops.sym_orders):
        rows = np.nonzero(crops.model == i)[0]
        if len(rows):
            g = group(tuple(orders))
            out[rows] = [sym_d_rot(crops.quat[r][None], pred_quat[r][None], g)[0, 0]
                         for r in rows]
    return np.degrees(out)


def evaluate(net: RotationNet, crops: CropSet, by: str = "symmetry-aware") -> dict:
    """{"all", "symmetric", "asymmetric"}: scoring.metrics of the symmetry-aware error of
    the predicted rotation (the same form as network.evaluate's)."""
    err = errors_deg(crops, predict(net, crops))
    sym = crops.symmetric_rows()
    return {"all": metrics(err), "symmetric": metrics(err[sym]),
            "asymmetric": metrics(err[~sym])}
