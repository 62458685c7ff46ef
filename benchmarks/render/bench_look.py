"""The render and crop cost of each appearance factor against the paper look, side by side.

    python benchmarks/render/bench_look.py [--scenes 4] [--preset preview] [--width 320] [--json F]

Scenes of the bundled demo parts are sampled and settled once per look (settling does not
depend on the look); then, scene by scene, every look is rendered and cropped in turn by one
renderer (render.region = frame), so the machine's drift hits every look alike. Reported:
seconds of render calls and of cropping (the sensor model runs there) per look, and each
as a ratio to the paper look's. `--table` writes the ratios to render_jobs/measured_cost.json
("look"), which `build --dry-run` and `plan` scale their estimate by.

`--sheets DIR` writes one contact sheet per factor, DIR/look_<factor>.jpg: a row per scene,
the paper look beside that factor alone on the same settled scene (camera 0's frame, then
the three largest crops both share, or for clutter those its distractors cover most), each
labelled with what the factor drew.

Last result: benchmarks/results/bench_look-2026-12-17.json,
benchmarks/results/bench_look-clutter-2026-12-17.json,
benchmarks/results/bench_look_640-2026-12-17.json.
"""

from __future__ import annotations

import datetime
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import demo_parts, parser, report  # noqa: E402
from build_cost import TABLE

LOOKS = {"paper": {}, "lighting": {"lighting.mode": "varied"},
         "surfaces": {"surfaces.mode": "varied"}, "finishes": {"finishes.mode": "varied"},
         "sensor": {"sensor.mode": "varied"}, "clutter": {"clutter.mode": "varied"},
         "varied": {"scene.look": "varied"}}


def main() -> None:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=4)
    ap.add_argument("--preset", default="preview")
    ap.add_argument("--width", type=int, default=320)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--looks", nargs="+", default=list(LOOKS), choices=list(LOOKS),
                    help="the looks to measure (paper is always measured: the ratios' base)")
    ap.add_argument("--sheets", type=Path, help="write a contact sheet per factor here")
    ap.add_argument("--table", action="store_true",
                    help=f"write the ratios to {TABLE.relative_to(TABLE.parents[1])}")
    args = ap.parse_args()

    from scenegen.appearance.look import varied
    from scenegen.config import Config
    from scenegen.render.blender import BlenderRenderer
    from scenegen.render.strategy import SceneInputs, strategy_for

    cfgs = {}
    for name, sets in LOOKS.items():
        if name != "paper" and name not in args.looks:
            continue
        cfg = Config()
        cfg.set("render.preset", args.preset)
        cfg.set("render.width", args.width)
        cfg.set("render.height", args.width * 3 // 4)
        cfg.set("render.region", "frame")
        cfg.set("cameras.n_oblique", 3)
        cfg.set("cameras.n_overhead", 1)
        for k, v in sets.items():
            cfg.set(k, v)
        cfgs[name] = cfg.validate()
    parts = demo_parts(cfgs["paper"])
    specs = {name: [parts.settled(cfg, i) for i in range(args.scenes)] for name, cfg in cfgs.items()}
    inputs = SceneInputs(parts.models, parts.paths, root=parts.out)
    renderer = BlenderRenderer(cfgs["paper"].render.resolved())
    seconds = {name: {"render_s": 0.0, "crop_s": 0.0, "crops": 0} for name in cfgs}
    shown: dict = {}  # (look, scene) -> (spec, thumbnail, crop rows), from the first repeat
    for rep in range(args.repeats):
        for i in range(args.scenes):
            for name, cfg in cfgs.items():
                spec = specs[name][i]
                if spec["status"] != "ok":
                    continue
                done = strategy_for(cfg).render(renderer, spec, inputs)
                seconds[name]["render_s"] += done.render_s
                seconds[name]["crop_s"] += done.crop_s
                seconds[name]["crops"] += len(done.rows)
                if args.sheets and rep == 0:
                    shown[name, i] = (spec, done.thumbnail, done.rows)
    renderer.close()
    if args.sheets:
        for path in contact_sheets(shown, args.sheets):
            print(f"contact sheet: {path}")
    base = seconds["paper"]
    print(f"{args.scenes} scenes x {args.repeats}, preset {args.preset} at {args.width} px, "
          f"4 cameras, render.region = frame")
    print(f"{'look':<10}{'render s':>10}{'x paper':>9}{'crop s':>9}{'x paper':>9}{'crops':>7}")
    for name, s in seconds.items():
        s["render_ratio"] = round(s["render_s"] / base["render_s"], 3)
        s["crop_ratio"] = round(s["crop_s"] / base["crop_s"], 3)
        print(f"{name:<10}{s['render_s']:>10.1f}{s['render_ratio']:>9.2f}{s['crop_s']:>9.2f}"
              f"{s['crop_ratio']:>9.2f}{s['crops']:>7}")
    report({"scenes": args.scenes, "repeats": args.repeats, "preset": args.preset,
            "width": args.width, "looks": seconds}, args.json)
    if args.table:  # looks not measured this run keep their ratios (each to its run's paper)
        table = json.loads(TABLE.read_text())
        old = table.get("look", {})
        table["look"] = {"preset": args.preset, "width": args.width, "scenes": args.scenes,
                         "date": datetime.date.today().isoformat(),
                         "command": "python benchmarks/render/bench_look.py " + " ".join(sys.argv[1:]),
                         "render_ratio": {**old.get("render_ratio", {}),
                                          **{k: s["render_ratio"] for k, s in seconds.items()}},
                         "varied_factors": (varied(cfgs["varied"]) if "varied" in cfgs
                                            else old.get("varied_factors", []))}
        TABLE.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
        print(f"ratios: {TABLE}")


def _drew(name: str, spec: dict) -> str:
    """What a factor drew in a scene, in a few words."""
    lk = spec.get("look", {})
    words = []
    if "lights" in lk:
        kelvin = sum(lt["temperature_k"] for lt in lk["lights"]) / len(lk["lights"])
        words.append(f"{len(lk['lights'])}x " + "/".join(sorted({lt["kind"] for lt in lk["lights"]}))
                     + f" {kelvin:.0f}K")
    if "surface" in lk:
        words.append(f"{lk['surface'].removeprefix('surface_')} w{lk['surface_wear']:.2f}")
    if "sensor" in lk:
        c = lk["sensor"]
        words.append(f"f/{c['fstop']:.1f} {c['exposure_ev']:+.1f}EV"
                     + (f" q{c['jpeg_quality']}" if c["jpeg_quality"] else ""))
    if "clutter" in lk:
        n = len(lk["clutter"])
        words.append(f"{n} distractor" + ("" if n == 1 else "s"))
    if "finishes" in lk and name == "finishes":
        words.append("finishes")
    return ", ".join(words) or name


def contact_sheets(shown: dict, folder: Path, tile: int = 160) -> list[Path]:
    """One JPEG per factor (module doc); returns the paths written."""
    import cv2
    import numpy as np

    from scenegen.qa.report import labelled
    from scenegen.store.images import decode_png, decode_rgb

    folder.mkdir(parents=True, exist_ok=True)
    scenes = sorted({i for _, i in shown})

    def frame(png: bytes, label: str):
        img = decode_png(png)
        return labelled(cv2.resize(img, (tile * img.shape[1] // img.shape[0], tile),
                                   interpolation=cv2.INTER_AREA), label)

    def crop(row: dict, label: str = ""):
        img = cv2.resize(cv2.cvtColor(decode_rgb(row["rgb"]), cv2.COLOR_RGB2BGR), (tile, tile),
                         interpolation=cv2.INTER_AREA)
        return labelled(img, label) if label else img

    paths = []
    for name in sorted({n for n, _ in shown} - {"paper"}):
        rows = []
        for i in scenes:
            if ("paper", i) not in shown or (name, i) not in shown:
                continue
            (_, p_thumb, p_rows), (spec, f_thumb, f_rows) = shown["paper", i], shown[name, i]
            key = lambda r: (r["camera_index"], r["instance_index"])  # noqa: E731
            f_by = {key(r): r for r in f_rows}
            # the largest crops both share; for clutter, those distractors cover most first
            common = sorted((r for r in p_rows if key(r) in f_by), key=lambda r: (
                (f_by[key(r)]["px_count_visib"] - r["px_count_visib"]) if name == "clutter"
                else 0, -r["px_count_visib"]))[:3]
            tiles = [frame(p_thumb, f"paper, scene {i}"), frame(f_thumb, _drew(name, spec))]
            for r in common:
                f = f_by[key(r)]
                tiles += [crop(r), crop(f, f["material_id"].split("_", 1)[-1][:18]
                                    if name in ("finishes", "varied") else "")]
            tiles += [np.zeros((tile, tile, 3), np.uint8)] * (8 - len(tiles))
            rows.append(np.hstack(tiles))
        if rows:
            width = max(r.shape[1] for r in rows)
            rows = [np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0))) for r in rows]
            path = folder / f"look_{name}.jpg"
            cv2.imwrite(str(path), np.vstack(rows), [cv2.IMWRITE_JPEG_QUALITY, 88])
            paths.append(path)
    return paths


if __name__ == "__main__":
    main()
