"""The fixed cost of one Cycles render call against its cost per pixel, at crop-camera sizes.

    .venv/bin/python benchmarks/render/bench_call_cost.py [--spp 32] [--json FILE]

One crop camera (demo scene 0, seed 0: camera 1 looking at object 0) rendered at 16 x 16 and
128 x 128 pixels, 1 sample and `--spp`, without and with the denoiser, at `default`'s other
settings, in one scene with persistent data (as a shard renders). Each time is the mean of 3
calls after one warm-up call. `fixed_per_call_s`: the 16 px, 1-sample call (scene sync, EXR
write and read-back); `denoiser_start_s`: what the denoiser adds to it; per megapixel: the
128 px call's extra time over the 16 px one, traced and denoised.

Last result: none committed (run it with --json FILE to keep one).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import demo_parts, parser, report  # noqa: E402


def measure(spp: int, catalog: Path | None = None) -> dict:
    import numpy as np
    import trimesh

    from scenegen.config import Config, CropConfig
    from scenegen.crops import crop
    from scenegen.render.blender import BlenderRenderer
    from scenegen.scene.spec import model_to_camera

    cfg = Config()
    cfg.cameras.n_oblique, cfg.cameras.n_overhead = 2, 0
    demo = demo_parts(cfg, catalog)
    paths = demo.paths
    spec = demo.settled(cfg, 0)
    cam, obj = spec["cameras"][1], spec["objects"][0]
    K = np.asarray(cam["cam_K"]).reshape(3, 3)
    R, t = model_to_camera(obj, cam)
    verts = trimesh.load(paths[obj["model_id"]], process=False).vertices
    box = crop.bbox_of_points(crop.project(K, R, t, verts)[:, :2])
    r = BlenderRenderer(cfg.render.resolved())
    cy = r.scene.cycles
    times = {}
    with r.scene_built(spec, paths):
        for size in (16, 128):
            c = crop.crop_camera(cam, K, box, CropConfig(size=size))[2]
            for n in (1, spp):
                for denoise in (False, True):
                    cy.samples, cy.use_denoising = n, denoise
                    r.render_camera(c)  # warm
                    t0 = time.perf_counter()
                    for _ in range(3):
                        r.render_camera(c)
                    kind = "denoised" if denoise else "raw"
                    times[f"{size}px_{n}spp_{kind}"] = (time.perf_counter() - t0) / 3
    r.close()
    fixed = times["16px_1spp_raw"]
    den = times["16px_1spp_denoised"] - fixed
    px = 128 * 128 - 16 * 16
    trace = times[f"128px_{spp}spp_raw"] - times[f"16px_{spp}spp_raw"]
    denoise = times[f"128px_{spp}spp_denoised"] - times[f"128px_{spp}spp_raw"] - den
    return {"seconds": {k: round(v, 4) for k, v in times.items()}, "spp": spp,
            "fixed_per_call_s": round(fixed, 4), "denoiser_start_s": round(den, 4),
            "trace_per_megapixel_s": round(trace / px * 1e6, 2),
            "denoise_per_megapixel_s": round(denoise / px * 1e6, 2)}


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--spp", type=int, default=32)
    ap.add_argument("--catalog", type=Path, help="ingest the demo parts here (default: a temp dir)")
    args = ap.parse_args(argv)
    res = measure(args.spp, args.catalog)
    print(f"one render call: {res['fixed_per_call_s']:.3f} s fixed, denoiser start "
          f"{res['denoiser_start_s']:.3f} s; per megapixel at {args.spp} spp: traced "
          f"{res['trace_per_megapixel_s']:.1f} s, denoised {res['denoise_per_megapixel_s']:.1f} s")
    return report(res, args.json)


if __name__ == "__main__":
    main()
