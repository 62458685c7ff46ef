"""What a planned build will cost: its expected crops and core-hours at the measured rate.

The rates come from one real `scenegen build` per preset on the bundled demo parts, every
camera of every scene (`benchmarks/render/build_cost.py --table`, which writes
render_jobs/measured_cost.json; docs/PERFORMANCE.md, "What a build costs"). An estimate is
the planned views (scenes x cameras) times the measured core-seconds per view, or per crop
when the render strategy renders each crop on its own (render/strategy.py, `per`), and the views times the
measured crops per view, scaled by the config's mean objects per scene against the mean of
the scenes measured. Settings that change the cost but that the measurement did not have (another
resolution, spp, crop size) are named, never silently extrapolated. A GPU device is never
estimated from a CPU rate: its rate is its own entry ("default@OPTIX", in GPU-seconds),
measured by build_cost.py on a GPU node, and without one there is no estimate (`no_estimate`
says why and what to run).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ..config import Config
from ..render.strategy import strategy_for
from ..resources import RENDER_JOBS, read_json
from .backends.common import slurm_seconds
from .records import TO_DO

COST_FILE = "measured_cost.json"


@dataclass
class Estimate:
    preset: str
    scenes: int
    views: int
    crops: float
    core_hours: float
    crops_per_core_hour: float
    measured: dict  # the measured preset's entry of measured_cost.json
    machine: str
    differences: list[str] = field(default_factory=list)  # "render.spp=64 (measured: 32)"
    unit: str = "core"  # what the hours are of: "core" (CPU cores) or "GPU"

    def lines(self, workers: int) -> list[str]:
        """What `build --dry-run` and `plan` print."""
        m, u = self.measured, self.unit
        out = [f"estimate for {self.scenes:,} scenes (render.preset={self.preset}), at the rate "
               f"measured for it on the demo parts:",
               f"  views        {self.views:,} ({self.views // max(self.scenes, 1)} cameras a scene)",
               f"  crops        ~{self.crops:,.0f} ({self.crops / max(self.views, 1):.1f} a view)",
               f"  {u}-hours{' ' * (4 - len(u))} ~{self.core_hours:,.1f} at "
               f"{self.crops_per_core_hour:,.0f} crops per {u}-hour",
               f"  wall         ~{self.core_hours / max(workers, 1):,.1f} h on {workers} such "
               f"{'GPUs' if u == 'GPU' else 'cores'}",
               f"  measured     {m['scenes']} scenes ({m['objects_mean']:.1f} objects a scene), "
               f"{m['crops']} crops in {m['wall_s']:.0f} s ({m['crops_per_core_hour']:,.0f} per "
               f"{u}-hour) on {self.machine} ({m['date']}; benchmarks/render/build_cost.py)"]
        if "reference_s" in m:
            out.append(f"  machine      that machine ran the fixed reference workload in "
                       f"{m['reference_s']:.1f} s (median of {m.get('runs', 1)} rounds); run "
                       f"benchmarks/render/reference_workload.py on yours and scale by its seconds "
                       f"over these")
        if self.differences:
            out.append("  not measured with: " + ", ".join(self.differences)
                       + "; the cost scales with them (benchmarks/render/build_cost.py measures yours)")
        return out


def measured_table() -> dict:
    """render_jobs/measured_cost.json; empty when it is not there (nothing measured)."""
    try:
        return read_json(RENDER_JOBS, COST_FILE)
    except FileNotFoundError:
        return {"presets": {}}


def _mean_objects(scene) -> float:
    """What a config's scenes hold on average (objects are drawn uniformly in the range)."""
    return (scene.objects_min + scene.objects_max) / 2.0


def table_key(preset: str, device: str) -> str:
    """measured_cost.json's entry for a preset on a device: "default", "default@OPTIX"."""
    return preset if device == "CPU" else f"{preset}@{device}"


def no_estimate(cfg: Config, table: dict | None = None) -> str | None:
    """Why `estimate` has none for `cfg` (what was not measured, and the command that
    measures it); None when it has one."""
    table = table or measured_table()
    device = cfg.render.resolved().device
    if table_key(cfg.render.preset, device) in table["presets"]:
        return None
    if device == "CPU":
        return (f"render.preset={cfg.render.preset} was not measured "
                f"(benchmarks/render/build_cost.py --presets {cfg.render.preset}:2 --table)")
    return (f"no rate was measured on a GPU (render.device={device}): every rate in "
            f"render_jobs/measured_cost.json is of CPU cores. On a GPU node, run "
            f"`python benchmarks/render/build_cost.py --presets {cfg.render.preset}:4 --set "
            f"render.device={device} --table` to measure one")


def estimate(cfg: Config, scenes: int, table: dict | None = None) -> Estimate | None:
    """The cost of building `scenes` scenes with `cfg`; None when its preset was not measured
    on its device (`no_estimate` says why)."""
    table = table or measured_table()
    device = cfg.render.resolved().device
    m = table["presets"].get(table_key(cfg.render.preset, device))
    if m is None:
        return None
    per_scene = cfg.cameras.n_oblique + cfg.cameras.n_overhead
    views = scenes * per_scene
    objects = _mean_objects(cfg.scene) / m["objects_mean"]
    crops = views * m["crops_per_view"] * objects
    resolved = dataclasses.asdict(cfg.render.resolved())
    # what the build's render strategy renders once per: a view, or a crop (crop_cameras)
    per = strategy_for(cfg).per
    core_s = crops * m["core_s_per_crop"] if per == "crop" else views * m["core_s_per_view"]
    diffs = [f"render.{k}={v} (measured: {m['render'][k]})" for k, v in resolved.items()
             if k != "threads" and k in m["render"] and m["render"][k] != v]
    if cfg.output.frames and not m.get("frames"):
        diffs.append("output.frames=true (measured without whole frames)")
    if cfg.crops.size != m["crop_size"]:
        diffs.append(f"crops.size={cfg.crops.size} (measured: {m['crop_size']})")
    ratio, note = look_ratio(cfg, table)
    core_s *= ratio
    if note:
        diffs.append(note)
    return Estimate(cfg.render.preset, scenes, views, crops, core_s / 3600.0,
                    crops * 3600.0 / core_s if core_s else 0.0, m,
                    m.get("machine", table.get("machine", "")), diffs,
                    "core" if device == "CPU" else "GPU")


def look_ratio(cfg: Config, table: dict) -> tuple[float, str]:
    """(render cost of cfg's look over the paper look's, what to say of it): the ratio
    benchmarks/render/bench_look.py measured for "varied" when cfg varies the factors that
    measurement varied, else the product of the varied factors' ratios; the presets' rates
    are the paper look's."""
    from ..appearance.look import varied

    on = varied(cfg)
    if not on:
        return 1.0, ""
    ratios = table.get("look", {}).get("render_ratio", {})
    if sorted(on) == sorted(table.get("look", {}).get("varied_factors", [])) and "varied" in ratios:
        r = ratios["varied"]
    elif all(f in ratios for f in on):
        r = 1.0
        for f in on:
            r *= ratios[f]
    else:
        return 1.0, (f"look varied ({', '.join(on)}): its cost is not measured "
                     f"(benchmarks/render/bench_look.py --table)")
    m = table["look"]
    return r, (f"look varied ({', '.join(on)}): x{r:.2f} the paper look's render cost, as "
               f"measured at {m['preset']} {m['width']} px ({m['date']}; "
               f"benchmarks/render/bench_look.py)")


def scenes_to_do(manifest: dict, indices: list[int] | None = None) -> int:
    """Scenes of the given shards, by default of every shard a build would run (its state
    in records.TO_DO)."""
    shards = manifest["shards"]
    if indices is None:
        indices = [i for i, e in enumerate(shards) if e["status"] in TO_DO]
    return sum(shards[i]["scenes"][1] - shards[i]["scenes"][0] for i in indices)


def shard_over_limit(cfg: Config, shard_scenes: int, cpus: int, limit: str) -> str | None:
    """A warning when one shard's estimate on `cpus` CPUs (or GPUs, for a GPU device)
    exceeds the task time limit."""
    est, seconds = estimate(cfg, shard_scenes), slurm_seconds(limit)
    if est is None or seconds is None:
        return None
    need = est.core_hours * 3600 / cpus
    if need <= seconds:
        return None
    what, more = (("GPUs", "--gpus-per-task") if est.unit == "GPU" else
                  ("CPUs", "--cpus-per-task"))
    return (f"one shard of {shard_scenes} scenes is estimated at ~{need / 3600:.1f} h on {cpus} "
            f"{what} at the rate measured for render.preset={cfg.render.preset} "
            f"(render_jobs/measured_cost.json), over --time {limit}: give --time more, more "
            f"{more}, or plan a smaller --shard-size (yours may be faster than the measured "
            f"ones)")
