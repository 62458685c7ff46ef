"""How a pose network is trained: a `Learner`, the choices the recipe benchmark compares
(`LEARNERS`) and the default (numpy-free and torch-free: a recipe names its learner without
importing PyTorch; network.py and regress.py train them).

- `loss`:
  - "hinge-softmax", the paper's (Section III-B): f(x, v_j) = softmax_j s(x, v_j) and the
    structured hinge sum_j max(0, m_j + f(x, v_j) - f(x, v_bar)), v_bar the crop's nearest
    view under the labels' distance d and m_j = d(v, v_j) - d(v, v_bar) in radians. The
    probabilities differ by less than the margins, so every term is active and the loss is
    the margins' sum minus (N + 1) f(x, v_bar): it raises the probability of one view, the
    nearest, and (for a symmetric part, whose equivalent views are all nearest) an
    arbitrary one of them;
  - "hinge": the same hinge on the raw scores s (what this benchmark trained before);
  - "soft-ce": the cross-entropy of softmax_j(s_j / T), T a learned temperature (from 0.1),
    against the target softmax_j(-d(v, v_j) / w), w = `target_width_rad`: every view as
    near as the nearest (each symmetric equivalent) is as right, nearer views more right.
- the distance d, `margin` in `train`: "symmetry-aware", d_rot minimised over the model's
  symmetry group (`CropSet.sym_dist`), or "naive", d_rot of the pose alone
  (`CropSet.naive_dist`), what training without symmetry labels amounts to;
- `mask`: the crop's visible mask as a fourth input channel, `mask_source` which: "detector"
  (the default: the exact mask degraded as a detector's, data.detector_mask, what a deployed
  pipeline has) or "exact" (the renderer's, an oracle); `input` names it in every row;
  `size` / `view_size`: the inputs' pixels, `steps`, `lr` (Adam),
  `batch` crops of `models_per_step` models a step, `augment` (brightness, contrast, tint,
  noise and shifts of up to 2 px, drawn from the seed); `prior`: a view bias per training
  part, learned with the network and added to its scores (zero for a part it was not
  trained on): the part's resting poses as the cameras see them, what the per-part floor
  knows.

`LEARNERS` names the ones the recipe benchmark compares (benchmarks/learn/teach.py --learners);
`DEFAULT` is the best of them here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

MARGINS = ("symmetry-aware", "naive")
LOSSES = ("hinge-softmax", "hinge", "soft-ce")
HEADS = ("views", "rotation", "rotation-per-part")


def side(size: int) -> int:
    s = size
    for k, st in ((8, 2), (2, 1), (4, 1), (2, 1), (3, 1), (2, 1)):
        s = (s - k) // st + 1
    if s < 1:
        raise ValueError(f"inputs of {size} px: under 22 pixels are too small for the paper's "
                         f"network")
    return s


@dataclass(frozen=True)
class Learner:
    """How a network is trained (module docstring); `name` labels its row in a table."""

    name: str = "scenegen"
    loss: str = "soft-ce"
    mask: bool = True
    mask_source: str = "detector"  # with `mask`: "exact" (the renderer's), "detector"
    head: str = "views"  # "views": ranks the depth views (the paper's); "rotation",
    # "rotation-per-part": one rotation regressed (regress.py)
    size: int = 32
    view_size: int = 32
    steps: int = 1000
    lr: float = 3e-4
    batch: int = 128
    models_per_step: int = 4
    augment: bool = False
    target_width_rad: float = 0.1  # soft-ce: 5.7 degrees of d_rot
    prior: bool = False  # a learned per-training-part view bias added to the scores

    def __post_init__(self):
        if self.loss not in LOSSES:
            raise ValueError(f"loss {self.loss!r}: one of {', '.join(LOSSES)}")
        if self.head not in HEADS:
            raise ValueError(f"head {self.head!r}: one of {', '.join(HEADS)}")
        if self.prior and self.head != "views":
            raise ValueError(f"prior: a view bias, for the views head only (not {self.head})")
        if self.mask_source not in ("exact", "detector"):
            raise ValueError(f"mask_source {self.mask_source!r}: exact or detector")
        for f in ("size", "view_size"):
            side(getattr(self, f))
        if self.steps < 1 or self.batch < 1 or self.models_per_step < 1:
            raise ValueError("steps, batch and models_per_step: at least 1")
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ValueError(f"lr {self.lr}: a finite rate above 0")

    def key(self) -> dict:
        d = dataclasses.asdict(self)
        if not self.prior:  # the keys of networks trained before it stay as they were
            d.pop("prior")
        return d

    @property
    def regresses(self) -> bool:
        """Whether it answers one rotation (regress.py) rather than ranking views."""
        return self.head != "views"

    @property
    def input(self) -> str:
        """What the network sees, as every row names it: "rgb", "rgb+exact-mask" (the
        renderer's: an oracle no deployed pipeline has) or "rgb+detector-mask"."""
        return f"rgb+{self.mask_source}-mask" if self.mask else "rgb"


# the paper's network and loss at the batch this benchmark trained with, and the choices
# tried against them; DEFAULT is the learner measured best (README "What the data teaches")
PAPER = Learner("paper", loss="hinge-softmax", mask=False, batch=32)
DEFAULT = Learner()
LEARNERS = {
    "paper": PAPER,
    "paper-raw-hinge": dataclasses.replace(PAPER, name="paper-raw-hinge", loss="hinge"),
    "paper-raw-hinge-mask": dataclasses.replace(PAPER, name="paper-raw-hinge-mask",
                                                loss="hinge", mask=True),
    "soft-ce-rgb": dataclasses.replace(DEFAULT, name="soft-ce-rgb", mask=False),
    "soft-ce-exact-mask": dataclasses.replace(DEFAULT, name="soft-ce-exact-mask",
                                              mask_source="exact"),
    "scenegen": DEFAULT,
    "scenegen-64px": dataclasses.replace(DEFAULT, name="scenegen-64px", size=64),
    "scenegen-batch-32": dataclasses.replace(DEFAULT, name="scenegen-batch-32", batch=32),
    "scenegen-lr-1e-3": dataclasses.replace(DEFAULT, name="scenegen-lr-1e-3", lr=1e-3),
    "scenegen-augment": dataclasses.replace(DEFAULT, name="scenegen-augment", augment=True),
    "scenegen-3000-steps": dataclasses.replace(DEFAULT, name="scenegen-3000-steps", steps=3000),
    # the default and a learned view bias per training part (its resting poses as the
    # camera sees them): what the per-part floor knows, added to what the image says
    "scenegen-part-prior": dataclasses.replace(DEFAULT, name="scenegen-part-prior", prior=True),
    # one rotation regressed (a 6D head on the crop tower: regress.py), as most trainers do
    "rotation-6d": dataclasses.replace(DEFAULT, name="rotation-6d", head="rotation",
                                       lr=1e-3),
    # the same, one output per training part (PoseCNN's class-specific branch); no views
    # are embedded, so a step's crops are drawn from many parts
    "rotation-6d-per-part": dataclasses.replace(DEFAULT, name="rotation-6d-per-part",
                                                head="rotation-per-part", lr=1e-3,
                                                models_per_step=32),
}
