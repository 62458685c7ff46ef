"""What the main job costs per preset: a real `scenegen build` on the demo parts, every camera.

    .venv/bin/python benchmarks/render/build_cost.py --presets preview:4 default:2 baseline:2 final:1 \
        --json benchmarks/results/build_cost.json --table

For each preset (`name:scenes`), `scenegen plan` ingests the bundled demo parts into a fresh
folder (not timed), then `scenegen build --scenes N --shard-size 1` builds them in a fresh
process exactly as a user's build does (one worker per core while there are shards for them,
every Cycles thread on every core; all 17 cameras of every scene at the preset's settings).
Measured: wall seconds and the CPU seconds of the whole process tree, crops, views. Derived:
crops per core-hour = crops x 3600 / (wall x cores of this machine: the cores a cluster
bills), core-seconds per view and per crop, crops per view, and the crops and core-hours of
`--scenes 5000` at the recipe's 17 cameras and 3..8 objects a scene (crops per view scaled from the mean
objects of the scenes measured to the config's mean; scenegen.pipeline.cost.estimate, the
same arithmetic `build --dry-run` prints).

`--table` writes the rates to render_jobs/measured_cost.json, which `scenegen build
--dry-run` and `scenegen plan` read to print a planned build's estimate (scenegen.pipeline.cost).
Presets run one after another (never side by side on the same cores), in rounds (`--runs R`,
default 3: A B C A B C A B C); each round starts with the fixed reference workload
(benchmarks/render/reference_workload.py), so the run states how fast the machine was while it ran.
Every figure is the median of the rounds, with its range; the table keeps the medians, the
ranges and the reference seconds.

On a GPU node the same command measures the GPU (`--set render.device=OPTIX`, or CUDA, HIP,
...): the build runs one worker per GPU as a user's does (`--gpus 0,1` picks them), the rate
is per GPU-hour (crops x 3600 / (wall x GPUs)), and `--table` writes it as its own entry
("default@OPTIX"), which the estimate of a GPU build reads; the CPU entries are left alone.

Last result: benchmarks/results/learn-crops-2026-12-22.json,
benchmarks/results/build_cost-2026-12-16.json.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import gpus_of, parser, report, spread  # noqa: E402

CORES = os.cpu_count() or 1
SCENEGEN = [sys.executable, "-m", "scenegen"]
TABLE = Path(__file__).resolve().parents[2] / "render_jobs" / "measured_cost.json"
SCENES_5000 = 5000


def machine(device: str = "CPU", gpus: list[str] | None = None) -> str:
    if device != "CPU":
        names = sorted(set(gpus or []))
        return f"{len(gpus or [])} x {' / '.join(names)} (Cycles {device}), {CORES} CPU cores"
    name = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"a {CORES}-core {name}"


def run(argv: list[str]) -> dict:
    """Run a command; its wall seconds and the CPU seconds of its whole process tree."""
    t0 = time.perf_counter()
    p = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _, status, ru = os.wait4(p.pid, 0)
    wall = time.perf_counter() - t0
    out, err = p.stdout.read(), p.stderr.read()
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(f"{' '.join(argv[2:])} failed:\n{err[-3000:]}")
    return {"wall_s": wall, "cpu_s": ru.ru_utime + ru.ru_stime, "stdout": out}


def measure(preset: str, scenes: int, root: Path, sets: list[str], gpus: str | None = None,
            tag: str = "") -> dict:
    import pyarrow.parquet as pq

    from scenegen.config import Config
    from scenegen.pipeline.cost import estimate, table_key
    from scenegen.store.manifest import read_manifest

    out = root / f"{preset}{tag}"
    args = ["--scenes", str(scenes), "--shard-size", "1", "--out", str(out),
            "--set", f"render.preset={preset}"]
    for s in sets:
        args += ["--set", s]
    run([*SCENEGEN, "plan", *args])
    res = run([*SCENEGEN, "build", *args, *(["--gpus", gpus] if gpus else [])])
    man = read_manifest(out)
    crops = sum(e["rows"] for e in man["shards"])
    views_per_scene = man["config"]["cameras"]["n_oblique"] + man["config"]["cameras"]["n_overhead"]
    views = scenes * views_per_scene
    render = man["config"]["render"]
    resolved = dataclasses.asdict(_resolved(render))
    device = resolved["device"]
    units = CORES if device == "CPU" else len(gpus_of(device, gpus))  # what is billed
    core_s = res["wall_s"] * units  # GPU-seconds on a GPU
    n_objects = [n for p in sorted((out / "scenes").glob("shard-*.parquet"))
                 for n in pq.read_table(p, columns=["n_objects"]).column(0).to_pylist()]
    entry = {
        "preset": preset, "scenes": scenes, "views": views, "crops": crops,
        "wall_s": round(res["wall_s"], 1), "cpu_s": round(res["cpu_s"], 1),
        "cpu_utilisation": round(res["cpu_s"] / core_s, 3),
        "crops_per_core_hour": round(crops * 3600 / core_s, 1),
        "core_s_per_view": round(core_s / views, 2),
        "core_s_per_crop": round(core_s / crops, 3) if crops else None,
        "crops_per_view": round(crops / views, 3),
        "objects_mean": sum(n_objects) / len(n_objects), "cameras": views_per_scene, "cores": CORES,
        "device": device, "unit": "core" if device == "CPU" else "GPU", "units": units,
        "key": table_key(preset, device),
        "workers": min(scenes, units),
        "render": resolved, "scene": {k: man["config"]["scene"][k]
                                      for k in ("objects_min", "objects_max")},
        "crop_size": man["config"]["crops"]["size"],
        "frames": bool(man["config"].get("output", {}).get("frames")),
        "scenes_failed": sum(e.get("scenes_failed", 0) for e in man["shards"]),
        "out": str(out)}
    cfg = Config()  # the 5,000 scenes with the recipe's cameras (cost is per view)
    cfg.render.preset = preset
    for s in sets:
        if not s.startswith("cameras."):
            cfg.set(*s.split("=", 1))
    est = estimate(cfg, SCENES_5000, {"presets": {entry["key"]: entry}, "machine": ""})
    entry["crops_5000_scenes"] = round(est.crops)
    entry["core_hours_5000_scenes"] = round(est.core_hours, 1)
    return entry


def _resolved(render: dict):
    """The render settings a build's stored config resolves to."""
    from scenegen.config import RenderConfig

    fields = {f.name for f in dataclasses.fields(RenderConfig)}
    return RenderConfig(**{k: v for k, v in render.items() if k in fields}).resolved()


SPREAD = ("wall_s", "cpu_s", "crops_per_core_hour", "core_s_per_view", "core_s_per_crop",
          "core_hours_5000_scenes")


def combine(runs: list[dict], references: list[float]) -> dict:
    """One preset's rounds: the first round's entry with every timed figure replaced by the
    median of the rounds, and each figure's range under "spread"."""
    entry = dict(runs[0])
    entry["spread"] = {}
    for k in SPREAD:
        values = [r[k] for r in runs if r.get(k) is not None]
        if values:
            entry["spread"][k] = spread(values)
            entry[k] = entry["spread"][k]["median"]
    entry["runs"] = len(runs)
    entry["reference_s"] = round(statistics.median(references), 3)
    entry["out"] = [r["out"] for r in runs]
    return entry


def main(argv=None) -> dict:
    import reference_workload

    ap = parser(__doc__)
    ap.add_argument("--presets", nargs="+", default=["preview:4", "default:2", "baseline:2",
                                                     "final:1"],
                    help="preset:scenes[:key=value,...], built one after another (the "
                         "overrides apply to that preset's build alone)")
    ap.add_argument("--set", action="append", default=[], dest="sets",
                    help="a config override for every preset's build (key=value)")
    ap.add_argument("--runs", type=int, default=3,
                    help="rounds of every preset, each after the reference workload")
    ap.add_argument("--gpus", help="with a GPU render.device: the GPUs to build on (build --gpus)")
    ap.add_argument("--table", action="store_true",
                    help=f"write the rates to {TABLE.relative_to(TABLE.parents[1])}")
    ap.add_argument("--keep", type=Path, help="keep the builds here")
    args = ap.parse_args(argv)
    root = args.keep or Path(tempfile.mkdtemp(prefix="scenegen-build-cost-"))
    root.mkdir(parents=True, exist_ok=True)
    today = datetime.date.today().isoformat()
    device = dict(s.split("=", 1) for s in args.sets).get("render.device", "CPU")
    results = {"machine": machine(device, gpus_of(device, args.gpus) if device != "CPU" else None),
               "machine_cores": CORES, "date": today, "runs": args.runs,
               "command": "python benchmarks/render/build_cost.py " + " ".join(argv or sys.argv[1:]),
               "presets": {}, "reference": {"workload": reference_workload.NAME, "runs": []}}
    specs = []
    for spec in args.presets:
        preset, _, rest = spec.partition(":")
        n, _, own = rest.partition(":")
        specs.append((preset, int(n or 1), [*args.sets, *filter(None, own.split(","))]))
    runs: dict[str, list[dict]] = {p: [] for p, _, _ in specs}
    for k in range(args.runs):
        ref = reference_workload.once()
        results["reference"]["runs"].append(round(ref, 3))
        print(f"round {k + 1}/{args.runs}: reference workload {ref:.2f} s", flush=True)
        for preset, n, sets in specs:
            try:
                r = measure(preset, n, root, sets, args.gpus, tag=f"-r{k}")
            except RuntimeError as exc:  # one failed build (a full disk...) costs only itself
                results.setdefault("failed", []).append(f"{preset} round {k + 1}: {exc}"[:2000])
                print(f"  {preset:<9} failed: {str(exc).splitlines()[0]}", flush=True)
                continue
            runs[preset].append(r)
            if args.json is not None:  # what is measured so far, kept whatever happens next
                report({**results, "builds_so_far": runs}, args.json)
            u = r["unit"]
            print(f"  {preset:<9} {r['scenes']} scenes, {r['views']} views, {r['crops']} crops in "
                  f"{r['wall_s']:.0f} s: {r['crops_per_core_hour']:,.0f} crops/{u}-h; "
                  f"--scenes 5000: ~{r['crops_5000_scenes']:,} crops, "
                  f"~{r['core_hours_5000_scenes']:,.0f} {u}-hours", flush=True)
    refs = results["reference"]["runs"]
    results["reference"].update(seconds=round(statistics.median(refs), 3), min_s=min(refs),
                                max_s=max(refs))
    for preset, _, _ in specs:
        if not runs[preset]:
            continue
        r = combine(runs[preset], refs)
        r["date"], r["machine"] = today, results["machine"]
        r["command"] = results["command"]
        results["presets"][preset] = r
        h = r["spread"]["core_hours_5000_scenes"]
        print(f"{preset:<9} median of {args.runs}: {r['crops_per_core_hour']:,.0f} crops/"
              f"{r['unit']}-h; --scenes 5000: ~{r['core_hours_5000_scenes']:,.0f} "
              f"[{h['min']:,.0f}-{h['max']:,.0f}] {r['unit']}-hours")
    print(f"reference workload: {results['reference']['seconds']:.2f} s "
          f"[{results['reference']['min_s']:.2f}-{results['reference']['max_s']:.2f}]")
    if args.table:
        keep = ("scenes", "views", "crops", "wall_s", "crops_per_core_hour", "core_s_per_view",
                "core_s_per_crop", "crops_per_view", "objects_mean", "cameras", "cores",
                "crops_5000_scenes", "core_hours_5000_scenes", "render", "scene", "crop_size",
                "frames", "date", "machine", "command", "device", "unit", "units", "spread",
                "runs", "reference_s")
        table = {"about": "measured by benchmarks/render/build_cost.py on the bundled demo parts; read "
                          "by scenegen.pipeline.cost (build --dry-run, plan)",
                 "machine": results["machine"], "command": results["command"],
                 "reference": results["reference"],
                 "presets": {r["key"]: {k: r[k] for k in keep if k in r}
                             for r in results["presets"].values()}}
        if TABLE.exists():  # presets not re-measured this run stay as they were
            old = json.loads(TABLE.read_text())
            table["presets"] = {**old.get("presets", {}), **table["presets"]}
            if "look" in old:  # bench_look.py's ratios
                table["look"] = old["look"]
            if device != "CPU":  # a GPU run leaves the CPU's machine and reference as they were
                for k in ("machine", "command", "reference"):
                    if k in old:
                        table[k] = old[k]
        TABLE.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")
        print(f"rates: {TABLE}")
    return report(results, args.json)


if __name__ == "__main__":
    main()
