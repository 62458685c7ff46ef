"""A fixed reference workload: how fast this machine renders today, apart from scenegen's code.

    .venv/bin/python benchmarks/render/reference_workload.py [--repeats 3] [--json FILE]

One Cycles CPU render in a fresh Blender (bpy) process, every core: a glossy sphere and a
rough metal cube on a diffuse plane under a point light, 320 x 240, 64 samples, 4 bounces, no
adaptive sampling, no denoiser, seed 0. Nothing in it comes from scenegen, so its seconds
change only with the machine (its cores, their clock, what else runs on them) and with
Blender's version: the benchmarks that report costs (build_cost.py, throughput.py) run it in
the same run and state their figures against it, so that a slow day reads as a slow day.
To compare another machine with a figure in docs/PERFORMANCE.md, run this there: costs scale
with its seconds over the seconds stated beside the figure.

Last result: none committed (run it with --json FILE to keep one).
"""

from __future__ import annotations

import json
import statistics
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402

NAME = "Cycles CPU, sphere + cube + plane, 320x240, 64 spp, 4 bounces, no denoiser"

_SCRIPT = r"""
import json, time
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.engine = "CYCLES"
cy = scene.cycles
cy.device, cy.samples, cy.use_adaptive_sampling, cy.use_denoising = "CPU", 64, False, False
cy.max_bounces, cy.seed = 4, 0
scene.render.resolution_x, scene.render.resolution_y = 320, 240
scene.render.resolution_percentage = 100

def material(name, color, metallic, roughness):
    m = bpy.data.materials.new(name)
    m.use_nodes = True
    bsdf = m.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*color, 1.0)
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Roughness"].default_value = roughness
    return m

def add(obj, mat):
    obj.data.materials.append(mat)
    return obj

bpy.ops.mesh.primitive_plane_add(size=4.0)
add(bpy.context.object, material("floor", (0.5, 0.4, 0.3), 0.0, 0.8))
bpy.ops.mesh.primitive_uv_sphere_add(radius=0.5, location=(-0.6, 0.0, 0.5), segments=64,
                                     ring_count=32)
add(bpy.context.object, material("sphere", (0.8, 0.1, 0.1), 0.0, 0.2))
bpy.ops.mesh.primitive_cube_add(size=0.8, location=(0.6, 0.2, 0.4), rotation=(0.0, 0.0, 0.6))
add(bpy.context.object, material("cube", (0.9, 0.9, 0.9), 1.0, 0.35))
light = bpy.data.lights.new("light", "POINT")
light.energy = 800.0
lo = bpy.data.objects.new("light", light)
lo.location = (1.5, -1.5, 2.5)
scene.collection.objects.link(lo)
cam = bpy.data.objects.new("camera", bpy.data.cameras.new("camera"))
cam.location, cam.rotation_euler = (0.0, -3.2, 1.6), (1.2, 0.0, 0.0)
scene.collection.objects.link(cam)
scene.camera = cam
cy.samples = 1
bpy.ops.render.render(write_still=False)  # warm: kernels loaded, scene synced once
cy.samples = 64
t0 = time.perf_counter()
bpy.ops.render.render(write_still=False)
print(json.dumps({"seconds": time.perf_counter() - t0}))
"""


def once() -> float:
    """One render of the reference scene in a fresh process: its seconds (after a 1-sample
    warm-up render of the same scene)."""
    res = subprocess.run([sys.executable, "-c", _SCRIPT], capture_output=True, text=True,
                         check=True)
    return float(json.loads(res.stdout.strip().splitlines()[-1])["seconds"])


def measure(repeats: int = 3) -> dict:
    """The reference workload `repeats` times: median and range of its seconds."""
    runs = [once() for _ in range(repeats)]
    return {"workload": NAME, "seconds": round(statistics.median(runs), 3),
            "min_s": round(min(runs), 3), "max_s": round(max(runs), 3),
            "runs": [round(r, 3) for r in runs]}


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args(argv)
    r = measure(args.repeats)
    print(f"reference workload ({NAME}): {r['seconds']:.2f} s "
          f"[{r['min_s']:.2f}-{r['max_s']:.2f}] over {args.repeats} runs")
    return report(r, args.json)


if __name__ == "__main__":
    main()
