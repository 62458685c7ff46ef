"""Where a shard's core-seconds go: a real `scenegen build` per preset, on one core, from the
process start to its last byte, stage by stage, beside each stage's floor.

    .venv/bin/python benchmarks/render/stage_account.py --json benchmarks/results/stage-account-DATE.json

Each run plans the bundled demo parts into a fresh folder (not timed), then builds S scenes as
one shard in one worker process with one Cycles thread (`--workers 1`, `render.threads=1`), in a
fresh process exactly as a user's build runs: every stage is then on one core, so its wall
seconds are its core-seconds, and the process tree's CPU seconds (rusage) check the sum.
Stages: the interpreter and the CLI's imports, the worker's imports (bpy, PyBullet), the rest
of the build outside the shard (the plan check, which hashes every file; the worker pool;
the manifest), and the shard's own (its record's `stage_seconds`): setup (catalog read,
Blender's start), physics, scene build and sync, render, read-back, crop and labels, write.

Floors: the render's, the pixels it traced at the preset's samples (the record's
`render_calls`) at this machine's per-pixel rate, measured here at the preset's settings
(benchmarks/render/bench_call_cost.py's method: a 128 px against a 16 px crop camera, at 1 sample
and the preset's); the write's, the bytes written at this disk's rate (a 64 MB file written
and fsynced). What is over the floors is what is not pixels.

Runs: `learn`, `preview` and `default` at the demo rig (15 + 2 cameras) and 3..8 objects;
and `learn` again with 3 and with 8 objects a scene, and with 3 + 1 cameras: how each stage
grows with objects and cameras. `--scenes` sets S (default 2). The folders are under a temp
directory, removed at the end (about 50 MB).

Last result: benchmarks/results/stage-account-2026-12-25.json.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: _common
from _common import parser, report  # noqa: E402
from build_cost import run as timed  # wall seconds and the process tree's CPU seconds

SCENEGEN = [sys.executable, "-m", "scenegen"]
ONE_CORE = ["render.threads=1"]
RUNS = {  # name -> (preset, extra --set values)
    "learn": ("learn", []),
    "preview": ("preview", []),
    "default": ("default", []),
    "learn-3-objects": ("learn", ["scene.objects_min=3", "scene.objects_max=3"]),
    "learn-8-objects": ("learn", ["scene.objects_min=8", "scene.objects_max=8"]),
    "learn-4-cameras": ("learn", ["cameras.n_oblique=3", "cameras.n_overhead=1"]),
}
SHARD_STAGES = ("setup", "physics", "scene_build", "render", "readback", "crop", "write")


def import_seconds() -> dict:
    """The interpreter with scenegen's CLI imported, and bpy + PyBullet (a worker's), each
    the best of 3 fresh processes."""
    def best(code: str) -> float:
        return min(timed([sys.executable, "-c", code])["wall_s"] for _ in range(3))

    return {"interpreter_cli_s": round(best("import scenegen.cli"), 3),
            "worker_bpy_pybullet_s": round(best("import bpy, pybullet"), 3)}


def pixel_rates(preset: str, root: Path) -> dict:
    """This machine's traced seconds per megapixel at `preset`'s settings, at its samples
    and at 1 (the ids pass), by bench_call_cost's method."""
    code = f"""
import json, sys
sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})  # render/: bench_call_cost
import bench_call_cost as b
from scenegen.config import Config
real = Config.__init__
def preset_config(self, *a, **k):
    real(self, *a, **k)
    self.render.preset = {preset!r}
    self.render.threads = 1
Config.__init__ = preset_config
spp = Config().render.resolved().spp
r = b.measure(spp, {str(root)!r})
s = r["seconds"]
px = 128 * 128 - 16 * 16
print(json.dumps({{"spp": spp, "fixed_per_call_s": r["fixed_per_call_s"],
    "per_megapixel_s": (s[f"128px_{{spp}}spp_raw"] - s[f"16px_{{spp}}spp_raw"]) / px * 1e6,
    "per_megapixel_1spp_s": (s["128px_1spp_raw"] - s["16px_1spp_raw"]) / px * 1e6}}))
"""
    res = timed([sys.executable, "-c", code])
    return json.loads(res["stdout"].strip().splitlines()[-1])


def disk_rate(root: Path) -> float:
    """Bytes a second this disk writes (64 MB, fsynced)."""
    data = os.urandom(64 << 20)
    p = root / "disk-rate.bin"
    t0 = time.perf_counter()
    with open(p, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    dt = time.perf_counter() - t0
    p.unlink()
    return len(data) / dt


def account(name: str, preset: str, sets: list[str], scenes: int, root: Path,
            imports: dict, rates: dict, write_rate: float) -> dict:
    from scenegen.pipeline import records

    out = root / name
    args = ["--scenes", str(scenes), "--shard-size", str(scenes), "--out", str(out),
            "--preset", preset]
    for s in [*ONE_CORE, *sets]:
        args += ["--set", s]
    timed([*SCENEGEN, "plan", *args])  # the catalog ingested: not timed
    res = timed([*SCENEGEN, "build", *args, "--workers", "1"])
    rec = records.read_record(out, 0)
    st = {k: rec["stage_seconds"].get(k, 0.0) for k in SHARD_STAGES}
    calls = rec.get("render_calls", {})
    crops = rec["rows"]
    outside = res["wall_s"] - rec["seconds"]
    stages = {"interpreter and CLI imports": imports["interpreter_cli_s"],
              "worker imports (bpy, PyBullet)": imports["worker_bpy_pybullet_s"],
              "plan check, pool, manifest": max(0.0, outside - imports["interpreter_cli_s"]
                                               - imports["worker_bpy_pybullet_s"]),
              "setup (catalog read, Blender start)": st["setup"],
              "physics": st["physics"], "scene build and sync": st["scene_build"],
              "render": st["render"], "read-back": st["readback"],
              "crop and labels": st["crop"], "write": st["write"]}
    shard_other = rec["seconds"] - sum(st.values())
    stages["shard, untimed"] = max(0.0, shard_other)
    mp = calls.get("pixels", 0) / 1e6
    id_mp = calls.get("id_pixels", 0) / 1e6
    bytes_written = sum(f.get("bytes", 0) for f in rec.get("files", {}).values())
    floors = {"render": round(mp * rates["per_megapixel_s"]
                              + id_mp * rates["per_megapixel_1spp_s"], 3),
              "write": round(bytes_written / write_rate, 4)}
    total = sum(stages.values())
    per_scene = {k: round(v / scenes, 3) for k, v in stages.items()}
    return {"name": name, "preset": preset, "sets": sets, "scenes": scenes, "crops": crops,
            "wall_s": round(res["wall_s"], 2), "cpu_s": round(res["cpu_s"], 2),
            "accounted_s": round(total, 2),
            "core_s_per_crop": round(res["cpu_s"] / crops, 4) if crops else None,
            "core_s_per_scene": per_scene,
            "share": {k: round(v / total, 3) for k, v in stages.items()},
            "floors_per_scene": {k: round(v / scenes, 4) for k, v in floors.items()},
            "render_calls": calls, "bytes_written": bytes_written,
            "objects": [s for s in sets if s.startswith("scene.objects")] or "3..8",
            "cameras": [s for s in sets if s.startswith("cameras.")] or "15 + 2"}


def table(runs: list[dict]) -> str:
    keys = list(runs[0]["core_s_per_scene"])
    head = "| core-s a scene | " + " | ".join(r["name"] for r in runs) + " |"
    lines = [head, "|---" * (len(runs) + 1) + "|"]
    for k in keys:
        lines.append(f"| {k} | " + " | ".join(f"{r['core_s_per_scene'][k]:.2f}" for r in runs)
                     + " |")
    lines.append("| **sum (process CPU)** | " + " | ".join(
        f"**{sum(r['core_s_per_scene'].values()):.2f}** ({r['cpu_s'] / r['scenes']:.2f})"
        for r in runs) + " |")
    lines.append("| render floor (pixels) | " + " | ".join(
        f"{r['floors_per_scene']['render']:.3f}" for r in runs) + " |")
    lines.append("| write floor (bytes) | " + " | ".join(
        f"{r['floors_per_scene']['write']:.4f}" for r in runs) + " |")
    lines.append("| crops a scene | " + " | ".join(f"{r['crops'] / r['scenes']:.1f}"
                                                   for r in runs) + " |")
    lines.append("| core-s a crop | " + " | ".join(
        f"{r['core_s_per_crop']:.3f}" if r["core_s_per_crop"] else "-" for r in runs) + " |")
    return "\n".join(lines)


def main(argv=None) -> dict:
    ap = parser(__doc__)
    ap.add_argument("--scenes", type=int, default=2)
    ap.add_argument("--runs", nargs="+", choices=list(RUNS), default=list(RUNS))
    args = ap.parse_args(argv)
    root = Path(tempfile.mkdtemp(prefix="scenegen-stage-account-"))
    t0 = time.perf_counter()
    try:
        imports = import_seconds()
        write_rate = disk_rate(root)
        rates = {p: pixel_rates(p, root / f"rates-{p}") for p in
                 dict.fromkeys(RUNS[n][0] for n in args.runs)}
        runs = []
        for name in args.runs:
            preset, sets = RUNS[name]
            runs.append(account(name, preset, sets, args.scenes, root, imports, rates[preset],
                                write_rate))
            print(f"{name}: {runs[-1]['cpu_s']:.1f} core-s for {args.scenes} scenes, "
                  f"{runs[-1]['crops']} crops", file=sys.stderr, flush=True)
        size = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    finally:
        shutil.rmtree(root, ignore_errors=True)
    text = table(runs)
    print(text)
    res = {"command": "python benchmarks/render/stage_account.py " + " ".join(argv or sys.argv[1:]),
           "date": time.strftime("%Y-%m-%d"), "cores": os.cpu_count(), "imports": imports,
           "pixel_rates": rates, "disk_write_bytes_per_s": round(write_rate),
           "runs": runs, "table": text, "wall_s": round(time.perf_counter() - t0, 1),
           "temp_folder": f"{root} ({size / 1e6:.0f} MB, removed)"}
    print(f"temp folder {root}: {size / 1e6:.0f} MB, removed", file=sys.stderr)
    return report(res, args.json)


if __name__ == "__main__":
    main()
