"""Render presets: named sets of [render] values (`preview`, `default`, `final`, `baseline`,
`learn`), and [render] itself, a preset's name plus an optional override of each of its
values."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from ..errors import ConfigError
from .rules import rule

DEVICES = ("CPU", "CUDA", "OPTIX", "HIP", "METAL", "ONEAPI")


@dataclass
class RenderPreset:
    """Every render setting, declared once here with what it accepts. A preset (PRESETS) is a
    set of values for them; [render] in a config overrides any of them by name (RenderConfig,
    made from this class: a new setting is one line here)."""

    width: int = rule(640, ge=8, le=16384)
    height: int = rule(480, ge=8, le=16384)
    spp: int = rule(32, ge=1, le=65536)  # Cycles samples per pixel
    adaptive_threshold: float = rule(0.05, ge=0.0, lt=1.0)  # 0 disables adaptive sampling
    denoise: bool = rule(True, choices=(True, False))
    max_bounces: int = rule(3, ge=0, le=1024)
    threads: int = rule(0, ge=0, le=4096)  # 0: Blender's automatic choice
    # shading normals split where faces meet at more than this (hard CAD edges stay sharp,
    # curved surfaces stay smooth)
    crease_angle_deg: float = rule(30.0, ge=0.0, le=180.0)
    # "crops": Cycles renders only the pixels crops use (a border around the union of the
    # frame's crop windows, plus region_margin_px for the denoiser); camera 0 of each scene
    # stays whole (the scene thumbnail). "frame": every pixel. "crop_cameras": every crop
    # rendered by its own camera at crops.size x crops.size through crop_K (ids and depth of
    # each frame first, 1 sample, to choose the crops; the thumbnail at half size, 8 spp).
    # With output.frames every mode renders whole frames and cuts crops from them.
    region: str = rule("crops", choices=("frame", "crops", "crop_cameras"))
    region_margin_px: int = rule(16, ge=0, le=1024)
    # windows are joined when that saves more than this many pixels
    region_merge_px: int = rule(4096, ge=0, le=16384 * 16384)
    persistent_data: bool = rule(True, choices=(True, False))  # keep BVH, shaders per scene
    # OIDN prefilter of the albedo and normal guides
    denoise_prefilter: str = rule("ACCURATE", choices=("NONE", "FAST", "ACCURATE"))
    denoise_passes: str = rule("RGB_ALBEDO_NORMAL", choices=("RGB", "RGB_ALBEDO",
                                                             "RGB_ALBEDO_NORMAL"))
    denoise_quality: str = rule("HIGH", choices=("HIGH", "BALANCED", "FAST"))
    device: str = rule("CPU", choices=DEVICES)  # a device Cycles does not find is an error
    light_tree: bool = rule(False, choices=(True, False))  # helps many lights; the paper has one
    # crop_cameras only: each crop's RGB rendered at round(f x S) and reduced by area to S x S
    # (its mask and depth from a 1-sample ids render at S: exact as at f = 1); 1: off
    crop_supersample: float = rule(1.0, ge=1.0, le=4.0, added=True)


PRESETS: dict[str, RenderPreset] = {
    "preview": RenderPreset(width=320, height=240, spp=8, adaptive_threshold=0.0,
                            denoise=False, max_bounces=2, threads=1, region="frame",
                            light_tree=True),
    # RenderPreset's own defaults, tuned against baseline with benchmarks/render/throughput.py
    # (docs/PERFORMANCE.md): render only the crop windows, no light tree (one light), 3
    # bounces; 32 spp, adaptive sampling kept (at 32 spp it stops no pixel early here:
    # measured byte-identical at 0.01 and 0.05)
    "default": RenderPreset(),
    "final": RenderPreset(width=640, height=480, spp=128, adaptive_threshold=0.01,
                          denoise=True, max_bounces=8, region="frame", light_tree=True),
    # the recipe other tools use (BlenderProc-style): what `default` is measured against
    "baseline": RenderPreset(width=640, height=480, spp=50, adaptive_threshold=0.01,
                             denoise=True, max_bounces=3, persistent_data=False,
                             region="frame", light_tree=True),
    # cheap crops for learning (the recipe benchmark's train and test sets): every crop by
    # its own camera at crops.size, 2 samples, one bounce, no denoiser; the frames that
    # choose the crops at 160 x 120. Measured on 2 cores, 128 px crops, 17 cameras: 0.179 core-s
    # a crop against preview's 0.267 (benchmarks/render/build_cost.py,
    # benchmarks/results/learn-crops-2026-12-22.json)
    "learn": RenderPreset(width=160, height=120, spp=2, adaptive_threshold=0.0, denoise=False,
                          max_bounces=1, threads=1, region="crop_cameras", light_tree=False),
}


def _resolved(self) -> RenderPreset:
    """The preset's values with every override that is not None applied."""
    if self.preset not in PRESETS:
        raise ConfigError(f"render.preset: unknown preset {self.preset!r}; "
                          f"choose one of {', '.join(PRESETS)}")
    base = dataclasses.asdict(PRESETS[self.preset])
    for key in base:
        value = getattr(self, key)
        if value is not None:
            base[key] = value
    return RenderPreset(**base)


# [render]: the preset's name, then every RenderPreset field as an optional override (None
# keeps the preset's value), with the same rule.
RenderConfig = dataclasses.make_dataclass(
    "RenderConfig",
    [("preset", "str", rule("default", choices=tuple(PRESETS)))]
    + [(f.name, f"{f.type} | None", field(default=None, metadata=f.metadata))
       for f in dataclasses.fields(RenderPreset)],
    namespace={"RELATIONS": [
        ("crop_supersample = 1 unless region = crop_cameras (only crop cameras are supersampled)",
         lambda c: c.preset not in PRESETS or c.resolved().crop_supersample == 1.0
         or c.resolved().region == "crop_cameras")],
        "resolved": _resolved,
               "__doc__": "[render]: a preset and per-field overrides of it."})
