"""Render throughput: presets side by side on one fixed workload, with crop PSNR against a reference.

    .venv/bin/python benchmarks/throughput.py --scenes 2 --json tp.json
    .venv/bin/python benchmarks/throughput.py --scenes 2 --cameras 4 --variants \
        "baseline" "default" "default_frame:default,render.region=frame" --ref-spp 512

The workload is the bundled demo parts, seed 0, scenes 0..N-1 with their cameras (all 17 by
default; `--cameras K` keeps the first K obliques and drops the overheads). Every variant is
a preset plus `--set` overrides, planned into its own folder and built by the real command a
cluster task runs (`scenegen run-shard`, one shard holding every scene) in a fresh process, so
the figures are what users get. Variants run one after another (never side by side: they
would share the two cores); `--procs P --threads T` runs P shards at once instead (threads
against processes).

Reported per variant: wall seconds, crops per core-hour (samples / (wall x cores of this
machine) x 3600: the cores a cluster bills), the shard's seconds per stage (from its status
record: setup, physics, scene build, Cycles render calls, pass read-back, crop and label, shard
write), `overhead_fraction` (everything but Cycles' render calls, over the shard's wall),
peak RSS, render calls and the pixels they traced (`render_calls`), and `psnr_db`: the PSNR
of all its crops pooled against the same crops rendered at `--ref-spp` samples, denoised, 8
bounces, sampled the same way: a variant whose crops are resampled from frames (render.region
frame or crops) against a reference of frame windows, a crop-camera variant
(render.region=crop_cameras) against a reference rendered by crop cameras, so PSNR measures
noise, not the difference between resampling and rendering at crop size. Only the references
the variants need are rendered. `ratio_default_vs_baseline` compares crops per core-hour.
`rss_growth_fraction`: RSS after 20 preview scenes in one worker over RSS after the second
(its own run, `--rss-scenes`). `call_cost`: the fixed seconds of one render call (scene sync,
EXR write and read-back) and of the denoiser's start, against its cost per pixel, from renders
of one crop camera at two sizes (its own run).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from _common import parser, report

CORES = os.cpu_count() or 1
SCENEGEN = [sys.executable, "-m", "scenegen"]
_REFERENCE = ["render.preset=default", "render.adaptive_threshold=0", "render.denoise=true",
              "render.max_bounces=8"]
# per sampling: the reference build's name and --set list
REFERENCES = {"frame": ("reference", [*_REFERENCE, "render.region=crops",
                                      "render.region_margin_px=32"]),
              "crop_cameras": ("reference_crop_cameras", [*_REFERENCE,
                                                          "render.region=crop_cameras"])}


def sampling(sets: list[str]) -> str:
    """"crop_cameras" when a variant's crops are rendered at crop size, else "frame"."""
    from scenegen.config import PRESETS

    values = dict(s.split("=", 1) for s in sets)
    region = values.get("render.region", PRESETS[values.get("render.preset", "default")].region)
    return "crop_cameras" if region == "crop_cameras" else "frame"


def variant(spec: str) -> tuple[str, list[str]]:
    """"name" (a preset) or "name:preset,key=value,...": (name, --set list)."""
    name, _, rest = spec.partition(":")
    parts = [p.strip() for p in rest.split(",") if p.strip()] if rest else [name]
    sets = [p if "=" in p else f"render.preset={p}" for p in parts]
    return name, sets


def plan(out: Path, scenes: int, cameras: int | None, sets: list[str]) -> float:
    argv = [*SCENEGEN, "plan", "--scenes", str(scenes), "--shard-size", str(scenes), "--out",
            str(out)]
    if cameras is not None:
        sets = [f"cameras.n_oblique={cameras}", "cameras.n_overhead=0", *sets]
    for s in sets:
        argv += ["--set", s]
    t0 = time.perf_counter()
    subprocess.run(argv, check=True, capture_output=True, text=True)
    return time.perf_counter() - t0


def run_shards(outs: list[Path], threads: int | None) -> dict:
    """`scenegen run-shard OUT --index 0` for each OUT at once; wall, CPU and peak RSS."""
    t0 = time.perf_counter()
    procs = []
    for out in outs:
        argv = [*SCENEGEN, "run-shard", str(out), "--index", "0"]
        if threads is not None:
            argv += ["--threads", str(threads)]
        procs.append(subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE))
    cpu, rss = 0.0, 0
    for p in procs:
        _, status, ru = os.wait4(p.pid, 0)
        p.returncode = os.waitstatus_to_exitcode(status)
        err = p.stderr.read().decode()
        if p.returncode != 0:
            raise RuntimeError(f"run-shard failed: {err[-2000:]}")
        cpu += ru.ru_utime + ru.ru_stime
        rss = max(rss, ru.ru_maxrss)
    return {"wall_s": time.perf_counter() - t0, "cpu_s": cpu, "peak_rss_mib": rss / 1024}


def crops_of(out: Path) -> dict:
    import numpy as np
    import pyarrow.parquet as pq

    from scenegen.store.images import decode_rgb

    t = pq.read_table(out / "crops" / "shard-00000.parquet", columns=["sample_id", "rgb"])
    return {s: decode_rgb(b).astype(np.float64) for s, b in
            zip(t.column("sample_id").to_pylist(), t.column("rgb").to_pylist())}


def psnr(crops: dict, ref: dict) -> float | None:
    import numpy as np

    common = sorted(set(crops) & set(ref))
    if not common:
        return None
    mse = np.mean([np.mean((crops[k] - ref[k]) ** 2) for k in common])
    return float(10 * np.log10(255.0 ** 2 / max(mse, 1e-12)))


def measure(name: str, sets: list[str], args, root: Path) -> dict:
    outs = [root / f"{name}-{k}" for k in range(args.procs)]
    plan_s = [plan(o, args.scenes, args.cameras, sets) for o in outs][0]
    run = run_shards(outs, args.threads)
    recs = [json.loads((o / "status" / "shard-00000.json").read_text()) for o in outs]
    samples = sum(r["rows"] for r in recs)
    stages: dict[str, float] = {}
    for r in recs:
        for k, v in r["stage_seconds"].items():
            stages[k] = stages.get(k, 0.0) + v / len(recs)
    shard_s = sum(r["seconds"] for r in recs) / len(recs)
    res = {
        "sets": sets, "samples": samples, "wall_s": round(run["wall_s"], 2),
        "cpu_s": round(run["cpu_s"], 2), "shard_s": round(shard_s, 2), "plan_s": round(plan_s, 2),
        "process_start_s": round(run["wall_s"] - max(r["seconds"] for r in recs), 2),
        "peak_rss_mib": round(run["peak_rss_mib"], 1),
        "samples_per_core_hour": round(samples * 3600 / (run["wall_s"] * CORES), 1),
        "stage_seconds": {k: round(v, 2) for k, v in stages.items()},
        "render_calls": {k: sum(r.get("render_calls", {}).get(k, 0) for r in recs) / len(recs)
                         for k in ("calls", "pixels", "id_calls", "id_pixels", "id_s")},
        "sampling": sampling(sets),
        "overhead_fraction": round(1 - stages.get("render", 0.0) / shard_s, 3) if shard_s else None,
        "out": [str(o) for o in outs]}
    return res


def rss_growth(root: Path, scenes: int) -> dict:
    """20 preview scenes in one worker: RSS after the 2nd against after the last."""
    code = f"""
import json, sys
sys.path.insert(0, {str(Path(__file__).parent)!r})
from _common import demo_parts, rss_mib
from scenegen.config import Config
from scenegen.render.blender import BlenderRenderer
cfg = Config(); cfg.render.preset = "preview"
cfg.cameras.n_oblique, cfg.cameras.n_overhead = 3, 1
demo = demo_parts(cfg, {str(root / 'rss-catalog')!r})
r = BlenderRenderer(cfg.render.resolved())
rss = []
for i in range({scenes}):
    spec = demo.settled(cfg, i)
    if spec["status"] == "ok":
        r.render_scene(spec, demo.paths)
    rss.append(rss_mib())
print(json.dumps(rss))
"""
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    rss = json.loads(res.stdout.strip().splitlines()[-1])
    return {"scenes": scenes, "rss_mib": [round(x, 1) for x in rss],
            "rss_growth_fraction": round((rss[-1] - rss[1]) / rss[1], 4)}


def call_cost(root: Path, spp: int) -> dict:
    """benchmarks/bench_call_cost.py in a fresh process: the fixed cost of a render call."""
    out = root / "call_cost.json"
    subprocess.run([sys.executable, str(Path(__file__).parent / "bench_call_cost.py"),
                    "--spp", str(spp), "--catalog", str(root / "call-catalog"), "--json",
                    str(out)], capture_output=True, text=True, check=True)
    return json.loads(out.read_text())


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--cameras", type=int, help="oblique cameras per scene (default: all 17 views)")
    ap.add_argument("--variants", nargs="+", default=["baseline", "default"],
                    help='presets, or "name:preset,key=value,..." (render.* overrides)')
    ap.add_argument("--ref-spp", type=int, default=1024, help="reference samples per pixel")
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--reference", type=Path,
                    help="reuse the frame-sampled reference build of an earlier run (same "
                         "--scenes/--cameras)")
    ap.add_argument("--crop-reference", type=Path,
                    help="reuse the crop-camera reference build of an earlier run")
    ap.add_argument("--no-call-cost", action="store_true", help="skip the render-call timing")
    ap.add_argument("--procs", type=int, default=1, help="shards built at once per variant")
    ap.add_argument("--threads", type=int, help="Cycles threads per process (default: the preset's)")
    ap.add_argument("--rss-scenes", type=int, default=20, help="0 skips the RSS run")
    ap.add_argument("--keep", type=Path, help="keep the built folders here")
    args = ap.parse_args(argv)
    root = args.keep or Path(tempfile.mkdtemp(prefix="scenegen-throughput-"))
    root.mkdir(parents=True, exist_ok=True)
    results: dict = {"machine_cores": CORES, "scenes": args.scenes, "cameras": args.cameras,
                     "procs": args.procs, "threads": args.threads, "variants": {}}
    for spec in args.variants:
        name, sets = variant(spec)
        r = measure(name, sets, args, root)
        results["variants"][name] = r
        print(f"{name:<20} {r['samples']:>5} crops  {r['wall_s']:>8.1f} s  "
              f"{r['samples_per_core_hour']:>9.0f} crops/core-h  overhead {r['overhead_fraction']:.3f}  "
              f"RSS {r['peak_rss_mib']:.0f} MiB  stages {r['stage_seconds']}", flush=True)
    if not args.no_reference:
        reuse = {"frame": args.reference, "crop_cameras": args.crop_reference}
        refs = {}
        for kind in sorted({r["sampling"] for r in results["variants"].values()}):
            name, sets = REFERENCES[kind]
            if reuse[kind] is not None:
                results[name] = {"out": [str(reuse[kind])], "reused": True}
            else:
                sets = [*sets, f"render.spp={args.ref_spp}"]
                results[name] = measure(name, sets, argparse_copy(args, procs=1), root)
                print(f"{name:<20} {results[name]['wall_s']:.1f} s", flush=True)
            refs[kind] = crops_of(Path(results[name]["out"][0]))
        for name, r in results["variants"].items():
            r["psnr_db"] = round(psnr(crops_of(Path(r["out"][0])), refs[r["sampling"]]), 2)
            print(f"{name:<20} PSNR {r['psnr_db']:.2f} dB against the {r['sampling']} "
                  "reference", flush=True)
    v = results["variants"]
    results["samples_per_core_hour"] = {k: r["samples_per_core_hour"] for k, r in v.items()}
    results["psnr_db"] = {k: r.get("psnr_db") for k, r in v.items()}
    results["stage_seconds"] = {k: r["stage_seconds"] for k, r in v.items()}
    results["overhead_fraction"] = {k: r["overhead_fraction"] for k, r in v.items()}
    if "baseline" in v and "default" in v:
        results["ratio_default_vs_baseline"] = round(
            v["default"]["samples_per_core_hour"] / v["baseline"]["samples_per_core_hour"], 2)
        print(f"default / baseline crops per core-hour: {results['ratio_default_vs_baseline']}")
    results["render_calls"] = {k: r["render_calls"] for k, r in v.items()}
    if not args.no_call_cost:
        results["call_cost"] = call_cost(root, 32)
        print(f"one render call: {results['call_cost']['fixed_per_call_s']:.3f} s fixed, "
              f"denoiser start {results['call_cost']['denoiser_start_s']:.3f} s, "
              f"{results['call_cost']['trace_per_megapixel_s']:.1f} s per megapixel at 32 spp",
              flush=True)
    if args.rss_scenes:
        results["rss"] = rss_growth(root, args.rss_scenes)
        results["rss_growth_fraction"] = results["rss"]["rss_growth_fraction"]
        print(f"RSS over {args.rss_scenes} scenes in one worker: {results['rss']['rss_mib'][1]} -> "
              f"{results['rss']['rss_mib'][-1]} MiB ({results['rss_growth_fraction']:+.1%})")
    return report(results, args.json)


def argparse_copy(args, **changes):
    import argparse

    return argparse.Namespace(**{**vars(args), **changes})


if __name__ == "__main__":
    main()
