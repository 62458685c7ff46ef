"""Integrity checks of a built dataset: each a pass / fail with the offending sample ids.

The geometry checks (the pose reprojected onto the visible mask, depth against the pose, the
allocentric rotation and the view labels recomputed) are the same functions the end-to-end
test uses. They are QA's own code, not the writer's: the silhouette is QA's raster
(pixel-centre triangles on top of posemath's projection), and quat_allo and the view labels
are recomputed from the stored pose with qa/label_math.py (rotation matrices and its own
group closure, where the writer uses quaternions), so a bug in the cropper or the labeller
cannot pass its own check. Cheap checks
run over every row from the label columns alone; the expensive ones (image decoding,
reprojection) over a seeded sample whose size is recorded.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import DamagedFileError
from ..posemath.projection import project
from ..posemath.rotations import quat_to_matrix
from ..store.images import DECODE_ERRORS
from . import label_math

MAX_IDS = 20  # offending sample ids listed per check


@dataclass
class Check:
    name: str
    passed: bool
    detail: str
    checked: int = 0  # rows looked at
    failed_ids: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return asdict(self)


def _check(name: str, bad_ids: list[str], checked: int, what: str, allowed: int = 0) -> Check:
    ok = len(bad_ids) <= allowed
    detail = f"{checked - len(bad_ids)} of {checked} {what}" if checked else f"nothing to check ({what})"
    return Check(name, ok, detail, checked, bad_ids[:MAX_IDS])


# ---- one sample's geometry (shared with tests/test_build_e2e.py) ---------------------------

def silhouette(vertices: np.ndarray, faces: np.ndarray, K: np.ndarray, R: np.ndarray,
               t: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: the pixels at least half covered by the mesh's triangles in front of the
    camera, every triangle filled at 4x (QA's own raster: cv2 fills each pixel a triangle's
    edge touches, half a pixel too many at 1x)."""
    ss = 4
    uvz = project(K, R, t, np.asarray(vertices, dtype=np.float64))
    tri = uvz[np.asarray(faces)]
    tri = tri[(tri[:, :, 2] > 1e-3).all(axis=1)]
    hi = np.zeros((height * ss, width * ss), np.uint8)
    pts = np.round(((tri[:, :, :2] + 0.5) * ss - 0.5) * 16.0)
    for p in pts[(np.abs(pts) < 2 ** 27).all(axis=(1, 2))].astype(np.int32):
        cv2.fillConvexPoly(hi, p, 1, lineType=cv2.LINE_8, shift=4)
    return hi.reshape(height, ss, width, ss).mean(axis=(1, 3)) >= 0.5


def reprojection(sample: dict, vertices: np.ndarray, faces: np.ndarray) -> dict:
    """The model's silhouette at the stored pose, projected with crop_K, against the mask.

    Returns `outside` (visible pixels outside the silhouette grown by one frame pixel),
    `iou` (mask vs silhouette inside the frame's part of the crop), `depth_ok` (depth on the
    mask within the model's z-range at this pose, 2 mm slack)."""
    S = sample["mask"].shape[0]
    R, t = np.asarray(sample["cam_R_m2c"]).reshape(3, 3), np.asarray(sample["cam_t_m2c"])
    K = np.asarray(sample["crop_K"]).reshape(3, 3)
    amodal = silhouette(vertices, faces, K, R, t, S, S)
    m = sample["mask"]
    side = sample["crop_box"][2] - sample["crop_box"][0]
    k = int(np.ceil(S / side)) + 1  # one frame pixel is S / side crop pixels
    kernel = np.ones((2 * k + 1, 2 * k + 1), np.uint8)
    grown = cv2.dilate(amodal.astype(np.uint8), kernel).astype(bool)
    W, H = sample["image_size"]
    A = K @ np.linalg.inv(np.asarray(sample["cam_K"]).reshape(3, 3))  # frame -> crop pixels
    inside = cv2.warpAffine(np.ones((H, W), np.uint8), A[:2], (S, S),
                            flags=cv2.INTER_NEAREST).astype(bool)
    sil = amodal & inside
    union = (sil | m).sum()
    z = (np.asarray(vertices) @ R.T + t)[:, 2]
    d = sample["depth"][m]
    depth_ok = bool(len(d) == 0 or (d.min() >= z.min() - 2e-3 and d.max() <= z.max() + 2e-3))
    return {"outside": int((m & ~grown).sum()), "iou": float((sil & m).sum() / union) if union
            else 0.0, "depth_ok": depth_ok, "core_missing": int((cv2.erode(
                sil.astype(np.uint8), kernel).astype(bool) & ~m).sum())}


def recompute_view_labels(R_allo: np.ndarray, orders, spheres: dict[int, np.ndarray]
                          ) -> dict[int, np.ndarray]:
    """Symmetry-aware distances (degrees) of allocentric rotations (B, 3, 3) to every view of
    each sphere {n: (n, 3, 3) view rotations}, with QA's own group code (qa/label_math.py):
    {n: (B, n)}; a stored label is right when it is a minimum."""
    return {n: label_math.view_distances_deg(R_allo, views, orders)
            for n, views in spheres.items()}


def view_spheres(root: Path) -> dict[int, np.ndarray]:
    """The dataset's view spheres (views.parquet, what the trainer reads) as rotations:
    {n: (n, 3, 3)}."""
    from ..store import parquet, paths

    out: dict[int, list] = {}
    for r in sorted(parquet.read(Path(root) / paths.VIEWS),
                    key=lambda r: (r["n_views"], r["view_index"])):
        out.setdefault(int(r["n_views"]), []).append(r["quat_m2c"])
    return {n: label_math.quat_matrix(np.asarray(q, dtype=np.float64)) for n, q in out.items()}


# ---- the dataset -----------------------------------------------------------------------------

def run_checks(ds, sample_size: int = 300, seed: int = 0) -> tuple[list[Check], dict]:
    """All integrity checks on a `scenegen.dataset.Dataset`; returns (checks, info): info has
    the sample's size and seed, its decoded rows and IoUs, and the label columns read."""
    cols = _label_columns(ds)
    checks = [_catalog_check(ds), _shard_check(ds), _environment_check(ds),
              *_label_checks(ds, cols)]
    sampled, info = _sampled_checks(ds, cols, sample_size, seed)
    return checks + sampled, {**info, "columns": cols}


def _catalog_check(ds) -> Check:
    """Every catalog file the data depends on (models.parquet, models_info.json,
    views.parquet, the depth views, meshes and collision shapes) hashes to what its writer
    recorded (store/assets.py, the check status and every export make)."""
    from ..store import assets

    found = assets.problems(ds.root, ds.manifest.get("assets"))
    n = len(assets.shared_files(ds.root)) + 2 * len(ds.models)
    return Check("catalog files are the bytes their writers recorded", not found,
                 f"{n - len(found)} of {n} files" + (f"; {found[0].line()}" if found else ""),
                 n, [p.line() for p in found[:MAX_IDS]])


def _environment_check(ds) -> Check:
    """The complete shards built in the plan's environment; those built in another (mixed in
    by --accept-environment, so their pixels may differ) listed, the check failed only where
    neither the plan nor the shard's own task accepted one (a record of an older scenegen, or
    one edited by hand)."""
    from .. import environment

    man = ds.manifest
    done = [e for e in man["shards"] if e.get("status") == "complete"]
    elsewhere = [(e, d) for e in done
                 if (d := environment.differences(man.get("environment"), e.get("environment")))]
    other = [f"shard {e['index']}: " + "; ".join(d[:3]) for e, d in elsewhere]
    accepted = bool(man.get("accept_other_environments")) or all(
        e.get("accepted_environment") for e, _ in elsewhere)
    detail = f"{len(done) - len(other)} of {len(done)} shards in the plan's environment"
    if other:
        detail += (f"; {len(other)} built in another"
                   + (" (accepted: --accept-environment; their pixels may differ)" if accepted
                      else "") + f": {other[0]}")
    return Check("shards built in the plan's environment", not other or accepted, detail,
                 len(done), other[:MAX_IDS])


def _shard_check(ds) -> Check:
    """Every complete shard's files hash to their recorded checksums and its row count is
    the manifest's (what `scenegen status` checks, from the same function)."""
    from ..store import parquet, paths
    from ..store.manifest import shard_files_problem

    bad = []
    done = [e for e in ds.manifest["shards"] if e.get("status") == "complete"]
    for e in done:
        problem = shard_files_problem(ds.root, e)
        if problem is not None:
            bad.append(f"shard {e['index']}: {problem}")
            continue
        try:
            rows = parquet.read_table(paths.shard_path(ds.root, paths.CROPS, e["index"]),
                                      columns=["sample_id"]).num_rows
        except (DamagedFileError, OSError) as exc:  # a damaged page
            bad.append(f"shard {e['index']}: unreadable ({exc})")
            continue
        if rows != e.get("rows"):
            bad.append(f"shard {e['index']}: {rows} rows, manifest says {e.get('rows')}")
    return Check("row counts match the manifest", not bad,
                 f"{len(done) - len(bad)} of {len(done)} complete shards"
                 + (f"; {bad[0]}" if bad else ""), len(done), bad[:MAX_IDS])


def _label_checks(ds, cols: dict) -> list[Check]:
    """Over every row, from the label columns alone: unique ids, valid rotations, view labels
    recomputed, depth views present."""
    from ..store import paths

    ids = cols["sample_id"]
    n = len(ids)
    checks = []
    seen, dup = set(), []
    for s in ids:
        if s in seen:
            dup.append(s)
        seen.add(s)
    checks.append(_check("no duplicate sample_id", dup, n, "sample ids unique"))
    # rotations: orthonormal, det +1, quaternions match
    R = np.asarray(cols["cam_R_m2c"], dtype=np.float64).reshape(-1, 3, 3)
    q = np.asarray(cols["quat_m2c"], dtype=np.float64).reshape(-1, 4)
    bad_rot = []
    if n:
        ortho = np.abs(np.einsum("nij,nkj->nik", R, R) - np.eye(3)).max(axis=(1, 2)) < 1e-6
        det = np.abs(np.linalg.det(R) - 1) < 1e-6
        qm = np.abs(quat_to_matrix(q) - R).max(axis=(1, 2)) < 1e-6
        bad_rot = [ids[i] for i in np.nonzero(~(ortho & det & qm))[0]]
    checks.append(_check("rotations orthonormal, quaternions match", bad_rot, n,
                         "rotations valid"))
    checks += _allocentric_and_view_checks(ds, cols)
    used = sorted(set(cols["model_id"]))
    missing = [m for m in used if not paths.depth_view_path(ds.root, m).exists()]
    checks.append(Check("every model used has depth views", not missing,
                        f"{len(used) - len(missing)} of {len(used)} models", len(used), missing))
    return checks


def _allocentric_and_view_checks(ds, cols: dict, chunk: int = 4096) -> list[Check]:
    """quat_allo recomputed from the stored pose (cam_R_m2c, cam_t_m2c), and view_80 /
    view_168 recomputed from it: nearest views of the dataset's spheres under the model's
    symmetry. Both with QA's own code (qa/label_math.py), not the writer's."""
    ids = cols["sample_id"]
    n = len(ids)
    R = np.asarray(cols["cam_R_m2c"], dtype=np.float64).reshape(-1, 3, 3)
    t = np.asarray(cols["cam_t_m2c"], dtype=np.float64).reshape(-1, 3)
    stored = label_math.quat_matrix(
        np.asarray(cols["quat_allo"], dtype=np.float64).reshape(-1, 4))  # (n, 3, 3)
    bad_allo = []
    if n:
        err = np.abs(label_math.allocentric_matrix(R, t) - stored).max(axis=(1, 2))
        bad_allo = [ids[i] for i in np.nonzero(~(err < 1e-5))[0]]
    spheres = view_spheres(ds.root)
    by_group: dict[tuple, list[int]] = {}
    for i, o in enumerate(np.asarray(cols["sym_orders"]).reshape(-1, 3).tolist()):
        by_group.setdefault(tuple(int(x) for x in o), []).append(i)
    bad_view = []
    for o, rows in by_group.items():
        for c in range(0, len(rows), chunk):
            idx = rows[c:c + chunk]
            dist = recompute_view_labels(stored[idx], o, spheres)
            for nv, d in dist.items():
                label = np.asarray(cols[f"view_{nv}"])[idx]
                wrong = d[np.arange(len(idx)), label] > d.min(axis=1) + 1e-3  # a nearest one
                bad_view += [ids[idx[k]] for k in np.nonzero(wrong)[0]]
    return [_check("quat_allo is the stored pose's allocentric rotation (recomputed)", bad_allo,
                   n, "rotations recomputed equal"),
            _check("view labels are the nearest views (recomputed)", sorted(set(bad_view)), n,
                   "labels recomputed equal")]


# the IoU check's smallest object: a crop resampled from fewer frame pixels (about 32 x 32)
# has edges a frame pixel wide, and a right pose can score below 0.9 (a 15 px part: 0.70-0.85)
IOU_MIN_PX = 1000


def _checked_mesh(ds, mid: str) -> tuple | None:
    """(vertices, faces) of a model's mesh, its bytes checked against models.parquet's
    record of them; None where they differ."""
    import io

    import trimesh

    from ..errors import DamagedFileError
    from ..store import assets

    rec = ds.models[mid]
    try:
        data = assets.read(ds.root, rec["mesh_path"], rec.get("mesh_sha256") or None)
    except DamagedFileError:
        return None
    m = trimesh.load(io.BytesIO(data), file_type="ply", process=False)
    return np.asarray(m.vertices), np.asarray(m.faces)


def _sample_verdicts(k: int, undecodable: list, outside: list, low_iou: list, n_unocc: int,
                     bad_depth: list) -> list[Check]:
    """The sampled checks' verdicts over `k` rows (`n_unocc` of them unoccluded)."""
    return [
        _check("every sampled row decodes", undecodable, k, "rows decode"),
        _check("visible mask inside the reprojected silhouette (>= 99%)", outside, k,
               "samples inside", allowed=int(0.01 * k)),
        _check(f"unoccluded samples of {IOU_MIN_PX} frame px or more: mask IoU with the "
               f"silhouette >= 0.9", low_iou, n_unocc, "unoccluded samples"),
        _check("depth agrees with the pose", bad_depth, k, "samples agree")]


def _sampled_checks(ds, cols: dict, sample_size: int, seed: int) -> tuple[list[Check], dict]:
    """Over a seeded sample of rows: decoding, the pose reprojected onto the mask, depth."""
    ids = cols["sample_id"]
    n = len(ids)
    rng = np.random.default_rng(seed)
    pick = np.sort(rng.choice(n, size=min(sample_size, n), replace=False)) if n else []
    meshes: dict[str, tuple | None] = {}
    undecodable, outside, low_iou, bad_depth, ious = [], [], [], [], []
    decoded: dict[int, dict] = {}  # the sampled rows, for the report's pictures
    n_unocc = 0
    rows = ds.rows_sampled(list(pick)) if len(pick) else []
    for i, row in zip(pick, rows):
        try:
            s = ds.decode(row)
        except DECODE_ERRORS:
            undecodable.append(ids[i])
            continue
        mid = s["model_id"]
        if mid not in meshes:
            meshes[mid] = _checked_mesh(ds, mid)
        if meshes[mid] is None:  # the catalog check names it; its samples unjudged
            continue
        r = reprojection(s, *meshes[mid])
        ious.append((r["iou"], int(i)))
        decoded[int(i)] = s
        if r["outside"] > 0:
            outside.append(s["sample_id"])
        if s["visib_fract"] > 0.95 and s["px_count_visib"] >= IOU_MIN_PX:
            n_unocc += 1
            if r["iou"] < 0.9:
                low_iou.append(s["sample_id"])
        if not r["depth_ok"]:
            bad_depth.append(s["sample_id"])
    k = len(pick)
    checks = _sample_verdicts(k, undecodable, outside, low_iou, n_unocc, bad_depth)
    return checks, {"rows": n, "sample_size": int(k), "sample_seed": seed, "ious": ious,
                    "decoded": decoded}


def _label_columns(ds) -> dict:
    """The label columns of every complete shard, concatenated (no image decoded)."""
    from ..store import parquet

    want = ["sample_id", "model_id", "cam_R_m2c", "cam_t_m2c", "quat_m2c", "quat_allo",
            "sym_orders",
            "view_80", "view_168", "visib_fract", "crop_box", "camera_kind", "px_count_visib",
            "material_id", "table_material_id"]
    out: dict[str, list] = {k: [] for k in want}
    for path in ds.shard_paths:
        try:
            t = parquet.read_table(path, columns=want)
        except (DamagedFileError, OSError):
            continue  # reported by the row-count check
        for k in want:
            out[k] += t.column(k).to_pylist()
    return out
