"""Held-out parts that are new shapes, not the training parts again (issue 60).

Every generated part is scaled into the same size range by the build, so a part that is a
rescaled copy of a training part (another ISO size of the same nut, the same template with
other dimensions in proportion) is the same crop to a network. The digest filter only
removes byte-identical copies. Here a part's shape is compared scale-free:

- its surface sampled (`SAMPLES` points, area-weighted, from a fixed seed), centred on their
  mean and divided by their RMS radius (scale gone);
- the descriptor: the histogram of the distances between every pair of those points
  (Osada et al.'s D2 shape distribution, rotation- and scale-invariant; `BINS` bins over
  0..`RANGE` RMS radii), and the square roots of the sorted eigenvalues of their second
  moments (the normalised extents, which tell a long pin from a flat washer);
- the distance of two parts: the L1 distance of their histograms (0 to 2) plus the L1
  distance of their extents.

A held-out set keeps, in the generator's order, the candidates whose nearest training part
is at least `MIN_DISTANCE` away. Measured on the generator's catalogs (1,000 training parts of
seed 1, 800 candidates of seed 902): a part and its copy rescaled and rotated are 0 apart (the
samples are the same surface points), 10 % of the candidates are within 0.007 of a training
part (byte-identical or another ISO size of one template), the median candidate 0.042, and
78 of the 800 are 0.1 or more away; pairs under 0.06 look like one part (a socket cap screw
and its other size), pairs at 0.08 to 0.1 like one template's variants (a U bracket with one
hole or two), from 0.1 other shapes of a family (a torsion spring's other legs) or other
families. The filter so keeps the less common shapes of the generator: novelty.json in the
test catalog says, for every kept part, its nearest training part and distance, and the
families kept.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

SAMPLES = 1024
BINS = 32
RANGE = 3.0
MIN_DISTANCE = 0.1


def descriptor(mesh) -> np.ndarray:
    """(BINS + 3,) the scale-free shape descriptor of a trimesh (module docstring)."""
    import trimesh

    pts, _ = trimesh.sample.sample_surface(mesh, SAMPLES, seed=0)
    pts = np.asarray(pts, dtype=np.float32)
    pts -= pts.mean(axis=0)
    rms = np.sqrt((pts ** 2).sum(axis=1).mean())
    pts /= rms if rms > 0 else 1.0
    d = np.sqrt(((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1))[np.triu_indices(len(pts), 1)]
    hist = np.histogram(d, bins=BINS, range=(0.0, RANGE))[0].astype(np.float64)
    hist /= max(1.0, hist.sum())
    ext = np.sqrt(np.clip(np.sort(np.linalg.eigvalsh(pts.T @ pts / len(pts))), 0, None))
    return np.concatenate([hist, ext])


def distances(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(A, B) the descriptor distance of every pair (module docstring)."""
    a, b = np.atleast_2d(a), np.atleast_2d(b)
    return np.abs(a[:, None, :] - b[None, :, :]).sum(-1)


def folder_descriptors(folder: Path) -> dict[str, np.ndarray]:
    """{file name: descriptor} of a generated catalog's parts, cached beside the folder
    (FOLDER.descriptors.npz, never inside a models folder a build reads; rewritten when a
    file is added)."""
    import trimesh

    folder = Path(folder)
    names = sorted(p.name for p in folder.iterdir()
                   if p.suffix.lower() in (".stl", ".ply", ".obj", ".off", ".glb"))
    cache = folder.with_name(f"{folder.name}.descriptors.npz")
    have: dict[str, np.ndarray] = {}
    if cache.exists():
        with np.load(cache) as z:
            have = {str(k): z["d"][i] for i, k in enumerate(z["names"])}
    missing = [n for n in names if n not in have]
    for n in missing:
        have[n] = descriptor(trimesh.load(folder / n, force="mesh"))
    if missing:
        tmp = folder.with_name(f"{folder.name}.descriptors.tmp.npz")
        np.savez(tmp, names=np.array(names), d=np.stack([have[n] for n in names]))
        tmp.replace(cache)
    return {n: have[n] for n in names}


def select_new(candidates: Path, references: list[Path], count: int, out: Path,
               min_distance: float = MIN_DISTANCE) -> dict:
    """OUT: the first `count` parts of the generated catalog `candidates` whose nearest part
    in every `references` catalog is at least `min_distance` away (their files and their
    labels, in the generator's labels format), with novelty.json saying for each kept
    part its nearest training part and distance, and how many candidates were left out;
    returns that report. ValueError when fewer than `count` candidates are new."""
    cand = folder_descriptors(candidates)
    ref = {}
    for r in references:
        ref.update({f"{r.name}/{k}": v for k, v in folder_descriptors(r).items()})
    ref_names = list(ref)
    d = distances(np.stack(list(cand.values())), np.stack(list(ref.values())))
    nearest = d.argmin(axis=1)
    kept, left_out = [], []
    for i, name in enumerate(cand):
        entry = {"part": name, "nearest": ref_names[nearest[i]],
                 "distance": round(float(d[i, nearest[i]]), 4)}
        (kept if entry["distance"] >= min_distance and len(kept) < count else left_out).append(
            entry)
    if len(kept) < count:
        raise ValueError(f"{candidates}: {len(kept)} of {len(cand)} candidates are new shapes "
                         f"(at least {min_distance} from every training part), {count} wanted")
    labels = _copy_kept(candidates, out, kept, len(cand), min_distance)
    too_near = [e for e in left_out if e["distance"] < min_distance]
    report = {"min_distance": min_distance, "candidates": len(cand), "kept": kept,
              "left_out_too_near": len(too_near),
              "kept_distance": _spread([e["distance"] for e in kept]),
              "families": _count(labels["models"][e["part"]].get("family", "?") for e in kept),
              "references": [str(r) for r in references]}
    (out / "novelty.json").write_text(json.dumps(report, indent=1))
    return report


def _copy_kept(candidates: Path, out: Path, kept: list, n: int, min_distance: float) -> dict:
    """The kept parts' files copied into OUT with their labels (the generator's format,
    saying how they were kept from `n` candidates); returns the labels."""
    import shutil

    out.mkdir(parents=True, exist_ok=True)
    labels = json.loads((candidates / "symmetry_labels.json").read_text())
    labels["models"] = {e["part"]: labels["models"][e["part"]] for e in kept}
    labels["about"] += (f" Kept: the {len(kept)} parts of {n} candidates at least "
                        f"{min_distance} (scale-free shape descriptor, scenegen.learn.novelty) "
                        f"from every training part.")
    for e in kept:
        shutil.copy2(candidates / e["part"], out / e["part"])
    (out / "symmetry_labels.json").write_text(json.dumps(labels, indent=1))
    return labels


def _count(names) -> dict:
    out: dict = {}
    for n in names:
        out[n] = out.get(n, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


def _spread(v: list[float]) -> dict:
    if not v:
        return {}
    return {"min": min(v), "median": float(np.median(v)), "max": max(v)}
