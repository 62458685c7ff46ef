"""`scenegen qa OUT`: OUT/qa/report.html (one self-contained page) and OUT/qa/qa.json.

The page: a summary (what was planned, built, failed and why), coverage (viewpoints, viewing
directions, in-plane rotation, models, symmetry classes, camera heights and distances against
the recipe's normal distributions), quality (visibility, crop sizes, physics, materials,
light), the data itself (a contact sheet of crops with mask outlines and the depth view of
their labelled viewpoint, whole frames with boxes, the worst samples by reprojection) and the
integrity checks. Works on a partial dataset and says what is missing.
"""

from __future__ import annotations

import base64
import collections
import json
import logging
import math
import time
from pathlib import Path

import cv2
import numpy as np

from ..appearance import rig
from ..errors import DamagedFileError
from ..store import complete
from . import checks as qa_checks

log = logging.getLogger(__name__)

PAGE = """<!doctype html>
<html><head><meta charset="utf-8"><title>scenegen QA: {{ title }}</title>
<style>
body { font-family: system-ui, sans-serif; margin: 24px; color: #222; max-width: 1400px; }
h1 { font-size: 22px; } h2 { font-size: 18px; border-bottom: 1px solid #ccc; margin-top: 28px; }
table { border-collapse: collapse; font-size: 13px; } td, th { padding: 3px 8px; text-align: left;
border-bottom: 1px solid #eee; vertical-align: top; }
.pass { color: #1a7f37; font-weight: 600; } .fail { color: #c4231c; font-weight: 600; }
.grid img { margin: 4px; vertical-align: top; border: 1px solid #ddd; }
.small { font-size: 12px; color: #555; } code { font-size: 12px; }
</style></head><body>
<h1>scenegen dataset QA: {{ title }}</h1>
<p class="{{ 'pass' if ok else 'fail' }}">{{ 'All integrity checks pass.' if ok else
  'Some integrity checks FAIL: see below.' }}</p>
{% if missing %}<p class="fail">Partial dataset: {{ missing }}</p>{% endif %}
<h2>Summary</h2><table>
{% for k, v in summary %}<tr><th>{{ k }}</th><td>{{ v }}</td></tr>{% endfor %}</table>
{% if failures %}<h3>Failed scenes and shards</h3><table>
{% for f in failures %}<tr><td>{{ f }}</td></tr>{% endfor %}</table>{% endif %}
{% if rejected %}<h3>Rejected models</h3><table>
{% for r in rejected %}<tr><td>{{ r[0] }}</td><td>{{ r[1] }}</td></tr>{% endfor %}</table>{% endif %}
<h2>Integrity checks</h2><p class="small">{{ sample_note }}</p><table>
<tr><th>check</th><th>result</th><th>detail</th><th>offending sample ids</th></tr>
{% for c in checks %}<tr><td>{{ c.name }}</td>
<td class="{{ 'pass' if c.passed else 'fail' }}">{{ 'pass' if c.passed else 'FAIL' }}</td>
<td>{{ c.detail }}</td><td><code>{{ c.failed_ids | join(', ') }}</code></td></tr>{% endfor %}
</table>
{% for section, figs in figures %}<h2>{{ section }}</h2><div class="grid">
{% for cap, png in figs %}<figure style="display:inline-block;margin:0 8px 8px 0">
<img src="data:image/png;base64,{{ png }}" alt="{{ cap }}"><figcaption class="small">{{ cap }}
</figcaption></figure>{% endfor %}</div>{% endfor %}
<p class="small">Made by scenegen {{ version }} in {{ seconds }} s. Every figure and check is
also in qa.json beside this page.</p>
</body></html>
"""


def _b64(png: bytes) -> str:
    return base64.b64encode(png).decode()


def run_qa(out: str | Path, sample_size: int = 300, seed: int = 0, sheet: int = 24,
           frames: int = 4, report_dir: str | Path | None = None) -> tuple[Path, dict, bool]:
    """Write report.html and qa.json into `report_dir` (default OUT/qa); returns (report
    path, figures dict, all passed). One builder per section of the page."""
    from .. import dataset
    from ..config import Config
    from ..errors import ConfigError

    t0 = time.perf_counter()
    out = Path(out)
    ds = dataset.open(out, on_error="skip")
    try:
        cfg = Config.from_dict(ds.manifest["config"], source="manifest.json")
    except ConfigError as exc:  # built by another scenegen version: the recipe's defaults
        log.warning("%s; the camera figures compare against the default recipe", exc)
        cfg = Config()
    checks, info = qa_checks.run_checks(ds, sample_size=sample_size, seed=seed)
    verdicts = complete.judge(out)  # the one rule; a copy without plan.json: its manifest
    checks.insert(0, _current_check(verdicts, ds))
    if ds.unreadable:
        checks.insert(0, qa_checks.Check("every shard file reads", False,
                                         f"{len(ds.unreadable)} unreadable", len(ds.unreadable),
                                         [str(p) for p in ds.unreadable]))
    cols = info["columns"]  # read once, by the checks
    built = _built(out, ds.manifest, verdicts)
    figures_json: dict = {}
    figs = {"Coverage": _coverage(cols, built, cfg, figures_json),
            "Quality": _quality(cols, built)}
    looks = _look(built, figures_json)
    if looks:  # a varied look: what it drew, and what it looks like
        figs["The look"] = looks + _look_examples(built, info.get("decoded", {}))
    figs["Looking at the data"] = _looking(out, ds, info, built, sheet, frames, seed)
    doc = {"ok": all(c.passed for c in checks), "summary": dict(_summary(ds.manifest, cols, built)),
           "missing": built["missing"], "failures": built["failures"],
           "rejected_models": built["rejected"], "checks": [c.to_dict() for c in checks],
           "sample": {k: v for k, v in info.items() if k not in ("ious", "decoded", "columns")},
           "figures": figures_json, "seconds": round(time.perf_counter() - t0, 1)}
    path = _write(out, report_dir, doc, checks, figs, info)
    return path, doc, doc["ok"]


def _current_check(verdicts: list, ds) -> qa_checks.Check:
    """Fails on every shard built from another config or catalog than the dataset's now
    (stale), or whose bytes differ from its record (corrupt), naming each: such a shard is
    served by nothing and the checks below did not see it."""
    bad = [v for v in verdicts if v.state in ("stale", "corrupt")]
    served = {str(p) for p in ds.stale}
    names = [v.line() for v in bad] + [f"{p}: stale (the reader refuses it)" for p in sorted(served)
                                       if not any(f"shard-{v.index:05d}" in p for v in bad)]
    n = len(verdicts)
    if not names:
        return qa_checks.Check("every built shard is current and intact", True,
                               f"{n - len(bad)} of {n} shards: none stale or corrupt", n)
    fix = "re-run the build command (it rebuilds them), or scenegen status for the list"
    return qa_checks.Check("every built shard is current and intact", False,
                           f"{len(names)} of {n} shards stale or corrupt, left out of every "
                           f"figure: {'; '.join(names[:5])}{' ...' if len(names) > 5 else ''}; "
                           f"{fix}", n, names[:qa_checks.MAX_IDS])


def _built(out: Path, man: dict, verdicts: list | None = None) -> dict:
    """What was planned, built and failed: the scenes tables, failures, missing shards,
    the catalog's records and its rejected files."""
    from ..store import parquet, paths

    scenes = []
    for e in man["shards"]:
        f = paths.shard_path(out, paths.SCENES, e["index"])
        if f.exists():
            try:
                scenes += [dict(r, _shard=e["index"]) for r in parquet.read(f)]
            except (OSError, DamagedFileError):  # reported by the integrity checks
                pass
    failures = [f"{s['scene_id']}: {s['reason']}" for s in scenes if s["status"] != "ok"]
    failures += [f"shard {e['index']}: {e.get('reason', e.get('status'))}" for e in man["shards"]
                 if e.get("status") == "failed"]
    verdicts = complete.judge(out) if verdicts is None else verdicts
    missing_shards = [v for v in verdicts if v.state != "complete"]
    n_missing = sum(v.scenes[1] - v.scenes[0] for v in missing_shards)
    missing = (f"{len(missing_shards)} of {len(verdicts)} shards not complete "
               f"({', '.join(f'shard {v.index} {v.state}' for v in missing_shards[:30])}); "
               f"{n_missing} of {man.get('scenes_planned')} scenes missing"
               ) if missing_shards else ""
    models = parquet.read(out / paths.MODELS)
    ok_scenes = [s for s in scenes if s["status"] == "ok"]
    specs = [json.loads(s["spec"]) if s.get("spec") else {} for s in ok_scenes]
    return {"scenes": scenes, "ok_scenes": ok_scenes,
            # what a varied look drew in each ok scene ({} for the paper look), parsed once
            "looks": [spec.get("look", {}) for spec in specs],
            # the lights and world each ok scene was rendered with (appearance/rig.py)
            "rigs": [rig.rig_of(spec) if spec else None for spec in specs],
            "failures": failures, "missing": missing, "models": models,
            "rejected": [(m["source_path"], m["reason"]) for m in models if m["status"] != "ok"]}


def _summary(man: dict, cols: dict, built: dict) -> list[tuple[str, str]]:
    scenes, models = built["scenes"], built["models"]
    kinds = collections.Counter(cols["camera_kind"])
    render_s = sum(s["render_s"] for s in scenes)
    return [
        ("scenes planned / rendered / failed",
         f"{man.get('scenes_planned')} / {len(built['ok_scenes'])} / "
         f"{len(scenes) - len(built['ok_scenes'])}"),
        ("samples", f"{len(cols['sample_id'])} (oblique {kinds.get('oblique', 0)}, overhead "
                    f"{kinds.get('overhead', 0)})"),
        ("models used / in the catalog / rejected",
         f"{len(set(cols['model_id']))} / {sum(m['status'] == 'ok' for m in models)} / "
         f"{len(built['rejected'])}"),
        ("config hash, dataset seed", f"{man.get('config_hash')}, {man.get('dataset_seed')}"),
        ("render preset", f"{man.get('config', {}).get('render', {}).get('preset')}"),
        ("versions", ", ".join(f"{k} {v}" for k, v in man.get("versions", {}).items())),
        ("render time (sum over scenes)", f"{render_s / 3600:.2f} h ({render_s:.0f} s)"),
        ("samples skipped (low visibility)", f"{sum(s['skipped'] for s in scenes)}"),
    ]


def _coverage(cols: dict, built: dict, cfg, figures_json: dict) -> list:
    """Viewpoints, viewing directions, in-plane rotation, models, symmetry classes, and the
    cameras against the recipe's distributions (the build's own config, not defaults)."""
    return [*_view_figures(cols, figures_json), *_label_figures(cols, built, figures_json),
            *_camera_figures(built, cfg)]


def _view_figures(cols: dict, figures_json: dict) -> list:
    """Samples per view of each view set, the allocentric viewing directions and the
    in-plane rotation about the optical axis."""
    from ..posemath import views as pviews
    from ..posemath.rotations import quat_to_matrix
    from . import plots

    figs = []
    for nv in (80, 168):
        v = np.bincount(np.asarray(cols[f"view_{nv}"], dtype=int), minlength=nv)
        figures_json[f"view_{nv}_counts"] = v.tolist()
        figs.append((f"view_{nv}: {int((v == 0).sum())} of {nv} viewpoints unused",
                     plots.bars(v, None, f"samples per view ({nv} views)", "view index", width=7)))
    qa = np.asarray(cols["quat_allo"], dtype=np.float64).reshape(-1, 4)
    if len(qa):
        Ra = quat_to_matrix(qa[:5000])
        dirs = -Ra[:, 2, :]  # camera position direction in the model frame
        figs.append(("viewing directions (allocentric, model frame)",
                     plots.sphere_directions(dirs, "viewing directions")))
        ref = np.stack([pviews.look_at_origin(d) for d in dirs])
        roll = np.degrees(np.arctan2(np.einsum("ni,ni->n", Ra[:, 0], ref[:, 1]),
                                     np.einsum("ni,ni->n", Ra[:, 0], ref[:, 0])))
        figs.append(("in-plane rotation about the optical axis",
                     plots.histogram(roll, "in-plane rotation", "degrees", bins=36)))
    return figs


def _label_figures(cols: dict, built: dict, figures_json: dict) -> list:
    """Samples per model and per symmetry class."""
    from . import plots

    per_model = collections.Counter(cols["model_id"])
    names = {m["model_id"]: Path(m["source_path"]).stem for m in built["models"]}
    mids = sorted(per_model, key=lambda m: -per_model[m])
    figures_json["samples_per_model"] = {m: per_model[m] for m in mids}
    per_sym = collections.Counter(str(tuple(o)) for o in cols["sym_orders"])
    figures_json["samples_per_symmetry"] = dict(per_sym)
    return [("samples per model", plots.bars(
                [per_model[m] for m in mids], [names.get(m, m)[:18] for m in mids],
                "samples per model", rotate=True, width=7)),
            ("samples per symmetry class (orders X, Y, Z; 0 = infinite)",
             plots.bars(list(per_sym.values()), list(per_sym), "per symmetry class",
                        rotate=True))]


def _camera_figures(built: dict, cfg) -> list:
    """The oblique cameras' heights and horizontal distances against the recipe's."""
    from ..posemath.projection import camera_centre
    from . import plots

    heights, dists = [], []
    for s in built["ok_scenes"]:
        for kind, R, t in zip(s["camera_kind"], s["cam_R_w2c"], s["cam_t_w2c"]):
            if kind == "oblique":
                c = camera_centre(np.reshape(R, (3, 3)), np.asarray(t))
                heights.append(c[2])
                dists.append(float(np.hypot(c[0], c[1])))
    cc = cfg.cameras
    mu, hm = cc.radius_mean_m, cc.height_mean_m
    return [("camera height (oblique) against the recipe", plots.histogram(
                heights, "camera height", "m", normal=(hm, cc.height_std_m))),
            ("horizontal distance (oblique) against the recipe", plots.histogram(
                dists, "camera distance", "m", normal=(math.sqrt(max(mu * mu - hm * hm, 0.0)),
                                                       cc.distance_std_m)))]


def _quality(cols: dict, built: dict) -> list:
    """Visibility, crop sizes, physics, materials and light."""
    from . import plots

    scenes = built["scenes"]
    figs = [("visib_fract", plots.histogram(cols["visib_fract"], "visib_fract", "fraction visible")),
            ("crop window side in frame pixels", plots.histogram(
                [b[2] - b[0] for b in cols["crop_box"]], "crop size", "frame pixels"))]
    phys = [json.loads(s["physics"]) for s in scenes if s.get("physics")]
    if phys:
        figs.append((
            f"physics: {sum(p.get('restarts', 0) for p in phys)} restarts, "
            f"{sum(p.get('time_limit_hits', 0) for p in phys)} time-limit hits, "
            f"{sum(p.get('dropped', 0) for p in phys)} objects dropped",
            plots.histogram([p.get("sim_time_s", 0) for p in phys], "simulated time to rest",
                            "s", bins=20)))
    mats = collections.Counter(cols["material_id"])
    figs.append(("object materials used", plots.bars(
        list(mats.values()), list(mats), "object materials", rotate=True, width=6)))
    tables = collections.Counter(s["table_material_id"] for s in built["ok_scenes"])
    woods_only = all(t.startswith("wood_") for t in tables)
    figs.append(("table woods used" if woods_only else "table surfaces used", plots.bars(
        list(tables.values()), [t.removeprefix("wood_") for t in tables],
        "table woods" if woods_only else "table surfaces", "", "scenes", rotate=True)))
    rigs = [r for r in built["rigs"] if r is not None]
    if rigs and all(r.is_paper for r in rigs):  # the paper's light (another rig: "The look")
        figs.append(("point light power", plots.histogram(
            [r.lights[0].power_w for r in rigs], "light power", "W", bins=15)))
    return figs


def _look(built: dict, figures_json: dict) -> list:
    """What a varied look drew (spec["look"], appearance/look.py): lights, their kinds and
    colour temperatures, the world, the surfaces, the distractors, the camera. Nothing for
    the paper look."""
    looks = [lk for lk in built["looks"] if lk]
    if not looks:
        return []
    figs, summary = [], {"scenes": len(looks)}
    _look_lights([r for r in built["rigs"] if r is not None and not r.is_paper], figs, summary)
    _look_surfaces(looks, figs, summary)
    _look_scene_and_camera(looks, figs, summary)
    figures_json["look"] = summary
    return figs


def _look_surfaces(looks: list, figs: list, summary: dict) -> None:
    """The surfaces under the parts, their wear, and the parts' grime."""
    from . import plots

    surfaces = collections.Counter(lk["surface"] for lk in looks if "surface" in lk)
    if surfaces:
        figs.append(("surfaces under the parts", plots.bars(
            list(surfaces.values()), [s.removeprefix("surface_") for s in surfaces], "surfaces",
            "", "scenes", rotate=True)))
        summary["surfaces"] = dict(surfaces)
        wear = [lk.get("surface_wear", 0.0) for lk in looks if "surface" in lk]
        figs.append(("surface wear (dirt and scuffs)", plots.histogram(wear, "wear", "",
                                                                       bins=10)))
        summary["surface_wear_mean"] = round(float(np.mean(wear)), 4)
    grime = [g for lk in looks for g in lk.get("grime", [])]
    if grime:
        dirty = [g for g in grime if g > 0]
        figs.append((f"grime on {len(dirty)} of {len(grime)} parts", plots.histogram(
            dirty or [0.0], "grime", "", bins=10)))
        summary["grime_parts"] = len(dirty)


def _look_scene_and_camera(looks: list, figs: list, summary: dict) -> None:
    """The distractors drawn and the camera's f-numbers and JPEG qualities."""
    from . import plots

    clutter = [lk["clutter"] for lk in looks if "clutter" in lk]
    if clutter:
        kinds = collections.Counter(k for c in clutter for k in c)
        figs.append((f"distractors drawn: {sum(map(len, clutter))} in {len(clutter)} scenes",
                     plots.bars(list(kinds.values()), list(kinds), "distractor shapes", "",
                                "distractors")))
        summary["clutter"] = dict(kinds)
    cams = [lk["sensor"] for lk in looks if "sensor" in lk]
    if cams:
        figs.append(("camera: f-number", plots.histogram([c["fstop"] for c in cams],
                                                         "f-number", "N", bins=15)))
        jpeg = [c["jpeg_quality"] for c in cams if c["jpeg_quality"]]
        figs.append((f"camera: JPEG in {len(jpeg)} of {len(cams)} scenes", plots.histogram(
            jpeg or [0], "JPEG quality", "quality", bins=10)))
        summary["sensor"] = {"jpeg_scenes": len(jpeg), "fstop_min": min(c["fstop"] for c in cams),
                             "fstop_max": max(c["fstop"] for c in cams)}


def _look_lights(rigs: list, figs: list, summary: dict) -> None:
    """The varied rigs' lights: how many a scene, their kinds, colour temperatures and the
    world's strength (figures and the summary's "lights")."""
    from . import plots

    lights = [lt for r in rigs for lt in r.lights]
    if not lights:
        return
    count = collections.Counter(len(r.lights) for r in rigs)
    kinds = collections.Counter(lt.kind for lt in lights)
    figs.append(("lights per scene", plots.bars(
        [count[k] for k in sorted(count)], [str(k) for k in sorted(count)], "lights",
        "lights in the scene", "scenes")))
    figs.append(("light kinds", plots.bars(list(kinds.values()), list(kinds), "kinds", "",
                                           "lights")))
    figs.append(("colour temperature", plots.histogram(
        [lt.temperature_k for lt in lights if lt.temperature_k], "colour temperature", "K",
        bins=15)))
    summary["lights"] = {"per_scene": dict(sorted(count.items())), "kinds": dict(kinds)}
    worlds = [r.world.strength for r in rigs]
    figs.append(("world (gradient) strength", plots.histogram(
        worlds, "world strength", "", bins=15)))


def _spread(items: list, key, per: int) -> list:
    """`per` of the items, from the lowest to the highest key, evenly spread."""
    items = sorted(items, key=key)
    return [items[int(i)] for i in np.unique(np.linspace(0, len(items) - 1,
                                                         min(per, len(items))).round())]


def _strip(tiles: list, caption: str) -> tuple[str, bytes]:
    """Tiles scaled to one height, side by side: (caption, PNG)."""
    h = max(t.shape[0] for t in tiles)
    tiles = [cv2.resize(t, (round(t.shape[1] * h / t.shape[0]), h),
                        interpolation=cv2.INTER_NEAREST) for t in tiles]
    return caption, plots_png(np.hstack(tiles))


def _look_examples(built: dict, decoded: dict, per: int = 6) -> list:
    """Examples of each drawn factor, labelled with what was drawn: the scenes' thumbnails
    (camera 0, the camera model applied) at values spread over the factor's range, one per
    surface kind, and sampled crops, one per finish."""
    scenes = [(s, lk) for s, lk in zip(built["ok_scenes"], built["looks"])
              if lk and s.get("thumbnail")]
    lit = [(s, r) for s, r in zip(built["ok_scenes"], built["rigs"])  # (a rig of the look)
           if r is not None and not r.is_paper and s.get("thumbnail")]
    figs = [_lighting_strip(lit, per), _surfaces_strip(scenes),
            _finishes_strip(scenes, decoded), _camera_strip(scenes, per),
            _clutter_strip(scenes, per)]
    return [f for f in figs if f is not None]


def _thumb(s: dict, label: str) -> np.ndarray:
    return labelled(_shown_thumbnail(s["thumbnail"]), label)


def _lighting_strip(lit: list, per: int):
    if not lit:
        return None

    def kelvin(item):
        return float(np.mean([lt.temperature_k or 6500.0 for lt in item[1].lights]))
    return _strip([_thumb(s, f"{_count(len(r.lights), 'light')}, {kelvin((s, r)):.0f} K")
                   for s, r in _spread(lit, kelvin, per)],
                  "lighting: scenes from the warmest to the coolest mean light")


def _surfaces_strip(scenes: list):
    kinds: dict = {}
    for s, lk in scenes:
        if "surface" in lk:
            kinds.setdefault(lk["surface"], (s, lk))
    if not kinds:
        return None
    return _strip([_thumb(s, f"{k.removeprefix('surface_')} wear "
                             f"{lk.get('surface_wear', 0):.2f}")
                   for k, (s, lk) in sorted(kinds.items())[:8]],
                  "surfaces: one scene of each kind drawn (up to 8)")


def _finishes_strip(scenes: list, decoded: dict):
    finishes: dict = {}
    if any("finishes" in lk for _, lk in scenes):
        for s in decoded.values():
            finishes.setdefault(s.get("material_id"), s)
    finishes.pop(None, None)
    if not finishes:
        return None
    tiles = [labelled(cv2.resize(cv2.cvtColor(s["rgb"], cv2.COLOR_RGB2BGR), (192, 192),
                                 interpolation=cv2.INTER_AREA), m.split("_", 1)[-1][:22])
             for m, s in sorted(finishes.items())[:10]]
    return _strip(tiles, "finishes: a sampled crop of each finish (up to 10)")


def _camera_strip(scenes: list, per: int):
    cams = [(s, lk) for s, lk in scenes if "sensor" in lk]
    if not cams:
        return None

    def label(lk):
        c = lk["sensor"]
        jpeg = f", JPEG {c['jpeg_quality']}" if c["jpeg_quality"] else ""
        return f"f/{c['fstop']:.1f}, {c['exposure_ev']:+.1f} EV{jpeg}"
    return _strip([_thumb(s, label(lk)) for s, lk in
                   _spread(cams, lambda it: it[1]["sensor"]["fstop"], per)],
                  "camera: from the widest to the narrowest aperture")


def _clutter_strip(scenes: list, per: int):
    clut = [(s, lk) for s, lk in scenes if "clutter" in lk]
    if not clut:
        return None
    return _strip([_thumb(s, _count(len(lk["clutter"]), "distractor")) for s, lk in
                   _spread(clut, lambda it: len(it[1]["clutter"]), per)],
                  "clutter: from the fewest to the most distractors")


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" + ("" if n == 1 else "s")


def labelled(img: np.ndarray, label: str) -> np.ndarray:
    """A BGR picture with a label in its top-left corner, dark-outlined to read on any
    background."""
    img = img.copy()
    for colour, width in (((0, 0, 0), 3), ((255, 255, 255), 1)):
        cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_PLAIN, 0.9, colour, width,
                    cv2.LINE_AA)
    return img


def _outlined(s: dict, label: str | None = None) -> np.ndarray:
    """A decoded sample's crop (BGR) with its visible mask outlined (and a label)."""
    rgb = cv2.cvtColor(s["rgb"], cv2.COLOR_RGB2BGR)
    cnt, _ = cv2.findContours(s["mask"].astype(np.uint8), cv2.RETR_EXTERNAL,
                              cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(rgb, cnt, -1, (60, 255, 60), 1)
    if label:
        cv2.putText(rgb, label, (3, 12), cv2.FONT_HERSHEY_PLAIN, 0.9, (0, 0, 255), 1)
    return rgb


def _looking(out: Path, ds, info: dict, built: dict, sheet: int, frames: int, seed: int) -> list:
    """The data itself: a contact sheet, whole frames with boxes, the worst reprojections."""
    figs = []
    decoded = info.get("decoded", {})
    rng = np.random.default_rng(seed)
    keys = sorted(decoded)
    tiles = []
    for i in rng.choice(len(keys), size=min(sheet, len(keys)), replace=False) if keys else []:
        s = decoded[keys[int(i)]]
        try:
            dv = ds.depth_views(s["model_id"], 80)[s["view_80"]]
        except DamagedFileError:  # the catalog check names the file; shown black here
            dv = np.zeros((8, 8), np.float32)
        dv = cv2.resize((dv * 255).astype(np.uint8), s["rgb"].shape[:2][::-1],
                        interpolation=cv2.INTER_NEAREST)
        tiles.append(np.hstack([cv2.cvtColor(s["rgb"], cv2.COLOR_RGB2BGR), _outlined(s),
                                cv2.cvtColor(dv, cv2.COLOR_GRAY2BGR)]))
    if tiles:
        while len(tiles) % 3:
            tiles.append(np.zeros_like(tiles[0]))
        sheet_img = np.vstack([np.hstack(tiles[k:k + 3]) for k in range(0, len(tiles), 3)])
        figs.append(("random samples: crop, visible-mask outline, depth view of the labelled "
                     "nearest viewpoint (view_80)", plots_png(sheet_img)))
    figs += _frames_with_boxes(out, built["ok_scenes"], frames)
    worst = sorted(info.get("ious", []))[:6]
    if worst:
        figs.append((
            "lowest mask / reprojected-silhouette IoU among the sampled rows (occlusion lowers "
            "it; the checks use unoccluded samples only)",
            plots_png(np.hstack([_outlined(decoded[int(i)], f"{iou:.2f}") for iou, i in worst]))))
    return figs


def _shown_thumbnail(png: bytes) -> np.ndarray:
    """A scene's thumbnail (BGR) as the report shows it: a preview frame's half-size
    thumbnail at 2x."""
    from ..store.images import decode_png

    img = decode_png(png)
    if img.shape[1] < 400:
        img = cv2.resize(img, (img.shape[1] * 2, img.shape[0] * 2),
                         interpolation=cv2.INTER_NEAREST)
    return img


def _frames_with_boxes(out: Path, ok_scenes: list[dict], frames: int) -> list:
    """Whole frames (the thumbnails the build keeps) with every visible box and instance id."""
    from ..store import parquet, paths

    figs = []
    for s in ok_scenes:
        if len(figs) >= frames or not s.get("thumbnail"):
            continue
        img = _shown_thumbnail(s["thumbnail"])
        k = img.shape[1] / (s["cam_K"][0][2] * 2 + 1)  # principal point is the image centre
        try:
            boxes = parquet.rows_where(paths.shard_path(out, paths.CROPS, int(s["_shard"])),
                                       {"scene_id": s["scene_id"], "camera_index": 0},
                                       ["bbox_visib", "instance_index"])
        except (OSError, DamagedFileError):  # unreadable: reported by the integrity checks
            continue
        for r in boxes:
            x, y, w, h = r["bbox_visib"]
            cv2.rectangle(img, (int(x * k), int(y * k)), (int((x + w) * k), int((y + h) * k)),
                          (60, 255, 60), 1)
            cv2.putText(img, str(r["instance_index"]), (int(x * k) + 2, int(y * k) + 10),
                        cv2.FONT_HERSHEY_PLAIN, 0.8, (60, 255, 60), 1)
        figs.append((f"{s['scene_id']}, camera 0, visible boxes and instance ids", plots_png(img)))
    return figs


def _write(out: Path, report_dir, doc: dict, checks: list, figs: dict, info: dict) -> Path:
    """qa.json and report.html into report_dir (default OUT/qa)."""
    from jinja2 import Template

    from .. import __version__

    qa_dir = Path(report_dir) if report_dir is not None else out / "qa"
    qa_dir.mkdir(parents=True, exist_ok=True)
    (qa_dir / "qa.json").write_text(json.dumps(doc, indent=1, sort_keys=True, default=str) + "\n")
    html = Template(PAGE, autoescape=True).render(
        title=str(out.resolve()), ok=doc["ok"], missing=doc["missing"],
        summary=list(doc["summary"].items()), failures=doc["failures"][:50],
        rejected=doc["rejected_models"][:50], checks=checks,
        sample_note=(f"Label checks over all {info['rows']} samples; decoding and geometry over "
                     f"a seeded sample of {info['sample_size']} (seed {info['sample_seed']})."),
        figures=[(k, [(c, _b64(p)) for c, p in v]) for k, v in figs.items() if v],
        version=__version__, seconds=doc["seconds"])
    path = qa_dir / "report.html"
    path.write_text(html)
    return path


def plots_png(img_bgr: np.ndarray) -> bytes:
    """A picture (BGR) as PNG bytes, like the plots."""
    return cv2.imencode(".png", img_bgr)[1].tobytes()
