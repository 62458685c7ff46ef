"""What baking the shaders could buy at most: a render with every material against one plain one.

    .venv/bin/python benchmarks/render/bench_shading_share.py [--scenes 1] [--cameras 4] [--json FILE]

The demo scenes (seed 0) at `default`'s settings, whole frames, rendered twice in one process
with persistent data: with their materials (the procedural woods and metals, the finishes),
and with every object and the table under one Principled BSDF with no texture nodes
(`ViewLayer.material_override`), which is what a baked material costs at most to evaluate
(a baked one still reads an image texture). Same geometry, lights, samples, bounces and
denoiser; the cameras alternate plain and textured, each camera once each after a warm-up
render. `shading_share`: (textured - plain) / textured: the share of a frame's render time
spent evaluating shader nodes, the most that baking them to textures could save.

Last result: benchmarks/results/bench_shading_share-2026-12-18.json.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import demo_parts, parser, report  # noqa: E402


def plain_material(bpy):
    """One Principled BSDF, constant inputs, no texture nodes."""
    plain = bpy.data.materials.new("bench-plain")
    plain.use_nodes = True
    bsdf = plain.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.5, 0.45, 0.4, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.5
    return plain


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=1)
    ap.add_argument("--cameras", type=int, default=4)
    args = ap.parse_args(argv)

    from scenegen.config import Config
    from scenegen.render.blender import BlenderRenderer

    cfg = Config()
    cfg.cameras.n_oblique, cfg.cameras.n_overhead = args.cameras, 0
    preset = cfg.render.resolved()
    demo = demo_parts(cfg)
    r = BlenderRenderer(preset)
    layer = r.scene.view_layers[0]
    times = {"textured": 0.0, "plain": 0.0}
    frames = 0
    for i in range(args.scenes):
        spec = demo.settled(cfg, i)
        if spec["status"] != "ok":
            continue
        with r.scene_built(spec, demo.paths):  # (building a scene clears its materials)
            plain = plain_material(r.bpy)
            r.render_camera(spec["cameras"][0], tag="warm")
            for k, cam in enumerate(spec["cameras"]):
                order = ("plain", "textured") if k % 2 else ("textured", "plain")
                for kind in order:
                    layer.material_override = plain if kind == "plain" else None
                    t0 = time.perf_counter()
                    r.render_camera(cam, tag=f"{kind}{k}")
                    times[kind] += time.perf_counter() - t0
                frames += 1
            layer.material_override = None
    share = (times["textured"] - times["plain"]) / times["textured"]
    res = {"scenes": args.scenes, "frames": frames, "preset": "default (whole frames)",
           "textured_s": round(times["textured"], 2), "plain_s": round(times["plain"], 2),
           "shading_share": round(share, 3)}
    print(f"{frames} frames: with materials {times['textured']:.1f} s, one plain material "
          f"{times['plain']:.1f} s: shading is {share:.1%} of the render time")
    return report(res, args.json)


if __name__ == "__main__":
    main()
