"""The render and crop cost of each appearance factor against the paper look, side by side.

    python benchmarks/bench_look.py [--scenes 4] [--preset preview] [--width 320] [--json F]

Scenes of the bundled demo parts are sampled and settled once per look (settling does not
depend on the look); then, scene by scene, every look is rendered and cropped in turn by one
renderer (render.region = frame), so the machine's drift hits every look alike. Reported:
seconds of render calls and of cropping (the sensor model runs there) per look, and each
as a ratio to the paper look's. `--table` writes the ratios to render_jobs/measured_cost.json
("look"), which `build --dry-run` and `plan` scale their estimate by.
"""

from __future__ import annotations

import datetime
import json
import sys

from _common import demo_parts, parser, report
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
    for _ in range(args.repeats):
        for i in range(args.scenes):
            for name, cfg in cfgs.items():
                spec = specs[name][i]
                if spec["status"] != "ok":
                    continue
                done = strategy_for(cfg).render(renderer, spec, inputs)
                seconds[name]["render_s"] += done.render_s
                seconds[name]["crop_s"] += done.crop_s
                seconds[name]["crops"] += len(done.rows)
    renderer.close()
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
                         "command": "python benchmarks/bench_look.py " + " ".join(sys.argv[1:]),
                         "render_ratio": {**old.get("render_ratio", {}),
                                          **{k: s["render_ratio"] for k, s in seconds.items()}},
                         "varied_factors": (varied(cfgs["varied"]) if "varied" in cfgs
                                            else old.get("varied_factors", []))}
        TABLE.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
        print(f"ratios: {TABLE}")


if __name__ == "__main__":
    main()
