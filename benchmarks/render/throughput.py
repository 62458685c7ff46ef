"""Render throughput: presets side by side on one fixed workload, with crop PSNR against a reference.

    .venv/bin/python benchmarks/render/throughput.py --scenes 2 --json tp.json
    .venv/bin/python benchmarks/render/throughput.py --scenes 1 --cameras 4 --ref-spp 256 --variants \
        baseline default "cc:default,render.region=crop_cameras" --reuse frame=DIR

The workload is the bundled demo parts, seed 0, scenes 0..N-1 with their cameras (all 17 by
default; `--cameras K` keeps the first K obliques and drops the overheads). Every variant is
a preset plus `--set` overrides, planned into its own folder and built by the real command a
cluster task runs (`scenegen run-shard`, one shard holding every scene) in a fresh process, so
the figures are what users get. Variants run one after another (never side by side: they
would share the two cores), in rounds (`--repeats R`, default 3: A B C A B C A B C), so a
machine that slows down during the run slows every variant alike; every figure is reported as
the median and range of the rounds, and each ratio against `baseline` (and `default`) is
taken round by round. `--procs P --threads T` runs P shards at once instead (threads against
processes).

Reported per variant: wall seconds, crops per core-hour (samples / (wall x cores of this
machine) x 3600: the cores a cluster bills; with a GPU render.device, per GPU-hour over the
GPUs Cycles lists, `unit`), the shard's seconds per stage (from its status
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

Last result: benchmarks/results/throughput-2026-12-18.json.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import gpus_of, parser, report, spread  # noqa: E402

CORES = os.cpu_count() or 1
SCENEGEN = [sys.executable, "-m", "scenegen"]
_REFERENCE = ["render.preset=default", "render.adaptive_threshold=0", "render.denoise=true",
              "render.max_bounces=8"]


def sampling(sets: list[str]) -> str:
    """How a variant's crops are sampled, which picks its reference: "frame" (resampled from
    frames or windows), "crop_cameras", or "crop_cameras_ss<f>" (crop cameras supersampled
    by f, render.crop_supersample)."""
    from scenegen.config import PRESETS

    values = dict(s.split("=", 1) for s in sets)
    preset = PRESETS[values.get("render.preset", "default")]
    region = values.get("render.region", preset.region)
    if region != "crop_cameras":
        return "frame"
    factor = float(values.get("render.crop_supersample", preset.crop_supersample))
    return "crop_cameras" if factor == 1.0 else f"crop_cameras_ss{factor:g}"


def reference(kind: str) -> tuple[str, list[str]]:
    """The reference build of a sampling kind: its name and --set list."""
    if kind == "frame":
        return "reference", [*_REFERENCE, "render.region=crops", "render.region_margin_px=32"]
    sets = [*_REFERENCE, "render.region=crop_cameras"]
    if kind != "crop_cameras":
        sets.append(f"render.crop_supersample={kind.removeprefix('crop_cameras_ss')}")
    return f"reference_{kind}", sets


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


def gpus(sets: list[str]) -> int | None:
    """How many GPUs a variant's run-shard renders on (every one Cycles lists for its
    render.device); None on the CPU."""
    device = dict(x.split("=", 1) for x in sets).get("render.device", "CPU")
    return None if device == "CPU" else len(gpus_of(device))


def measure(name: str, sets: list[str], args, root: Path) -> dict:
    """One build of a variant in fresh processes (folders ROOT/NAME-K, K < --procs)."""
    outs = [root / f"{name}-{k}" for k in range(args.procs)]
    units = gpus(sets)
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
        # per billed unit: the machine's cores, or on a GPU device the GPUs the shard used
        "unit": "core" if units is None else "GPU",
        "samples_per_core_hour": round(samples * 3600 / (run["wall_s"] * (units or CORES)), 1),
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
sys.path.insert(0, {str(Path(__file__).resolve().parents[1])!r})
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
    """benchmarks/render/bench_call_cost.py in a fresh process: the fixed cost of a render call."""
    out = root / "call_cost.json"
    subprocess.run([sys.executable, str(Path(__file__).parent / "bench_call_cost.py"),
                    "--spp", str(spp), "--catalog", str(root / "call-catalog"), "--json",
                    str(out)], capture_output=True, text=True, check=True)
    return json.loads(out.read_text())


def ratios(variants: dict, against: str) -> dict:
    """Each variant's crops per core-hour over `against`'s, repeat by repeat (repeat k of
    both ran in the same round): median and range."""
    base = variants[against]["repeats"]
    return {name: spread([r["samples_per_core_hour"] / b["samples_per_core_hour"]
                          for r, b in zip(v["repeats"], base)])
            for name, v in variants.items()}


def same_pixels(outs: list[str]) -> bool:
    """Whether the builds of one variant made byte-identical crop shards."""
    import pyarrow.parquet as pq

    tables = [pq.read_table(Path(o) / "crops" / "shard-00000.parquet",
                            columns=["sample_id", "rgb"]) for o in outs]
    return all(t.equals(tables[0]) for t in tables[1:])


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--cameras", type=int, help="oblique cameras per scene (default: all 17 views)")
    ap.add_argument("--variants", nargs="+", default=["baseline", "default"],
                    help='presets, or "name:preset,key=value,..." (render.* overrides)')
    ap.add_argument("--repeats", type=int, default=3,
                    help="rounds: every variant once a round, in turn (A B A B A B)")
    ap.add_argument("--ref-spp", type=int, default=1024, help="reference samples per pixel")
    ap.add_argument("--no-reference", action="store_true")
    ap.add_argument("--reuse", nargs="*", default=[], metavar="KIND=DIR",
                    help="reuse a reference build of an earlier run with the same --scenes/"
                         "--cameras (KIND: frame, crop_cameras, crop_cameras_ss1.5, ...)")
    ap.add_argument("--no-call-cost", action="store_true", help="skip the render-call timing")
    ap.add_argument("--procs", type=int, default=1, help="shards built at once per variant")
    ap.add_argument("--threads", type=int, help="Cycles threads per process (default: the preset's)")
    ap.add_argument("--rss-scenes", type=int, default=20, help="0 skips the RSS run")
    ap.add_argument("--keep", type=Path, help="keep the built folders here")
    args = ap.parse_args(argv)
    root = args.keep or Path(tempfile.mkdtemp(prefix="scenegen-throughput-"))
    root.mkdir(parents=True, exist_ok=True)
    results: dict = {"machine_cores": CORES, "scenes": args.scenes, "cameras": args.cameras,
                     "procs": args.procs, "threads": args.threads, "repeats": args.repeats,
                     "order": "rounds: every variant once a round, in the order given",
                     "variants": {}}
    specs = [variant(v) for v in args.variants]
    runs: dict[str, list[dict]] = {name: [] for name, _ in specs}
    for k in range(args.repeats):
        for name, sets in specs:
            r = measure(f"{name}-r{k}", sets, args, root)
            runs[name].append(r)
            print(f"round {k + 1}/{args.repeats}  {name:<20} {r['samples']:>5} crops  "
                  f"{r['wall_s']:>8.1f} s  {r['samples_per_core_hour']:>9.0f} crops/{r['unit']}-h  "
                  f"overhead {r['overhead_fraction']:.3f}  RSS {r['peak_rss_mib']:.0f} MiB  "
                  f"stages {r['stage_seconds']}", flush=True)
    v = results["variants"]
    for name, sets in specs:
        reps = runs[name]
        v[name] = {"sets": sets, "sampling": reps[0]["sampling"], "samples": reps[0]["samples"],
                   "repeats": reps, "out": reps[0]["out"],
                   "same_pixels_every_repeat": same_pixels([r["out"][0] for r in reps]),
                   **{key: spread([r[key] for r in reps])
                      for key in ("wall_s", "samples_per_core_hour", "overhead_fraction")}}
    if not args.no_reference:
        reuse = dict(x.split("=", 1) for x in args.reuse)
        refs = {}
        for kind in sorted({r["sampling"] for r in v.values()}):
            name, sets = reference(kind)
            if kind in reuse:
                results[name] = {"out": [reuse[kind]], "reused": True}
            else:
                sets = [*sets, f"render.spp={args.ref_spp}"]
                results[name] = measure(name, sets, argparse_copy(args, procs=1), root)
                print(f"{name:<20} {results[name]['wall_s']:.1f} s", flush=True)
            refs[kind] = crops_of(Path(results[name]["out"][0]))
        for name, r in v.items():
            r["psnr_db"] = round(psnr(crops_of(Path(r["out"][0])), refs[r["sampling"]]), 2)
            print(f"{name:<20} PSNR {r['psnr_db']:.2f} dB against the {r['sampling']} "
                  "reference", flush=True)
    results["samples_per_core_hour"] = {k: r["samples_per_core_hour"] for k, r in v.items()}
    results["psnr_db"] = {k: r.get("psnr_db") for k, r in v.items()}
    results["stage_seconds"] = {k: r["repeats"][0]["stage_seconds"] for k, r in v.items()}
    results["render_calls"] = {k: r["repeats"][0]["render_calls"] for k, r in v.items()}
    for against in ("baseline", "default"):
        if against in v:
            results[f"ratio_vs_{against}"] = ratios(v, against)
    if "baseline" in v:
        print(f"crops per core-hour against baseline (median [range] of {args.repeats} rounds); "
              "PSNR against baseline's:")
        base_db = v["baseline"].get("psnr_db")
        for name, q in results["ratio_vs_baseline"].items():
            db = v[name].get("psnr_db")
            delta = f"{db - base_db:+.2f} dB" if db is not None and base_db is not None else ""
            print(f"  {name:<20} {q['median']:.2f}x [{q['min']:.2f}-{q['max']:.2f}]  {delta}")
        if "default" in v:
            results["ratio_default_vs_baseline"] = results["ratio_vs_baseline"]["default"]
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
