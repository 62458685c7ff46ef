"""The QA report's figures: the only module that imports matplotlib. Each returns PNG bytes."""

from __future__ import annotations

import io
import math

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90, bbox_inches="tight")
    _plt().close(fig)
    return buf.getvalue()


def bars(values, labels, title: str, xlabel: str = "", ylabel: str = "samples",
         rotate: bool = False, width: float = 6.0) -> bytes:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(width, 2.6))
    ax.bar(range(len(values)), values, color="#4a78b5")
    if labels is not None:
        ax.set_xticks(range(len(values)))
        ax.set_xticklabels(labels, rotation=75 if rotate else 0, fontsize=7,
                           ha="right" if rotate else "center")
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    return _png(fig)


def histogram(x, title: str, xlabel: str, bins: int = 30, normal: tuple | None = None,
              width: float = 4.0) -> bytes:
    """A histogram; `normal` = (mean, std) overlays that density scaled to the counts."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(width, 2.6))
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    counts, edges, _ = ax.hist(x, bins=bins, color="#4a78b5", alpha=0.85)
    if normal is not None and len(x):
        mu, sd = normal
        g = np.linspace(edges[0], edges[-1], 200)
        pdf = np.exp(-0.5 * ((g - mu) / sd) ** 2) / (sd * math.sqrt(2 * math.pi))
        ax.plot(g, pdf * len(x) * (edges[1] - edges[0]), color="#d0542c",
                label=f"spec N({mu:.2f}, {sd:.2f})")
        ax.legend(fontsize=7)
    ax.set_title(title, fontsize=10)
    ax.set_xlabel(xlabel, fontsize=8)
    return _png(fig)


def sphere_directions(dirs: np.ndarray, title: str) -> bytes:
    """Viewing directions (unit vectors, model frame) as azimuth / elevation."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(4.0, 2.6))
    d = np.asarray(dirs).reshape(-1, 3)
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
    el = np.degrees(np.arcsin(np.clip(d[:, 2], -1, 1)))
    ax.scatter(az, el, s=3, alpha=0.5, color="#4a78b5")
    ax.set_xlim(-180, 180)
    ax.set_ylim(-90, 90)
    ax.set_xlabel("azimuth (deg)", fontsize=8)
    ax.set_ylabel("elevation (deg)", fontsize=8)
    ax.set_title(title, fontsize=10)
    return _png(fig)
