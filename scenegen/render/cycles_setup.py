"""The fixed settings of a BlenderRenderer's scene: engine, device, samples, denoiser,
bounces, threads, frame size, passes and the output file; and Cycles' compute devices."""

from __future__ import annotations

import logging

log = logging.getLogger(__name__)


def configure(bpy, preset, gpus, normals: bool):
    """A fresh factory scene set up for `preset` (config.RenderPreset) on `gpus`; returns
    it. One bpy call after another in the order Blender applies them."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    _sampling(scene.cycles, preset, setup_device(bpy, preset.device, gpus))
    scene.render.use_persistent_data = preset.persistent_data
    if preset.threads > 0:
        scene.render.threads_mode = "FIXED"
        scene.render.threads = preset.threads
    _frame_and_passes(scene, preset, normals)
    return scene


def _sampling(cy, preset, device: str) -> None:
    """Cycles' device, samples, denoiser, bounces and light tree (in configure's order)."""
    cy.device = device
    cy.samples = preset.spp
    cy.use_adaptive_sampling = preset.adaptive_threshold > 0
    if preset.adaptive_threshold > 0:
        cy.adaptive_threshold = preset.adaptive_threshold
    cy.use_denoising = preset.denoise
    if preset.denoise:
        cy.denoiser = "OPENIMAGEDENOISE"
        cy.denoising_prefilter = preset.denoise_prefilter
        cy.denoising_input_passes = preset.denoise_passes
        cy.denoising_quality = preset.denoise_quality
        # on the GPU when rendering on one (OIDN 2 runs on CUDA, HIP, oneAPI and Metal)
        cy.denoising_use_gpu = preset.device != "CPU"
    cy.max_bounces = preset.max_bounces
    cy.diffuse_bounces = min(preset.max_bounces, 2)
    cy.glossy_bounces = min(preset.max_bounces, 4)
    cy.transmission_bounces = min(preset.max_bounces, 4)
    cy.use_light_tree = preset.light_tree
    cy.caustics_reflective = False
    cy.caustics_refractive = False


def _frame_and_passes(scene, preset, normals: bool) -> None:
    """The frame's size and colour, the passes kept and the multilayer EXR they go to."""
    scene.render.resolution_x = preset.width
    scene.render.resolution_y = preset.height
    scene.render.resolution_percentage = 100
    scene.render.pixel_aspect_x = scene.render.pixel_aspect_y = 1.0
    scene.render.film_transparent = False
    scene.view_settings.view_transform = "Standard"
    layer = scene.view_layers[0]
    layer.use_pass_combined = True
    layer.use_pass_z = True
    layer.use_pass_object_index = True
    layer.use_pass_normal = normals
    img = scene.render.image_settings
    img.media_type = "MULTI_LAYER_IMAGE"
    img.file_format = "OPEN_EXR_MULTILAYER"
    img.color_depth = "32"
    img.exr_codec = "ZIP"


def available_devices(bpy) -> dict[str, list[str]]:
    """Cycles' compute devices here: {"CUDA": ["NVIDIA H100 ..."], ...} (CPU always), asked
    of the `bpy` module (blender.available_devices loads it)."""
    prefs = bpy.context.preferences.addons["cycles"].preferences
    found: dict[str, list[str]] = {"CPU": ["CPU"]}
    for kind in ("CUDA", "OPTIX", "HIP", "METAL", "ONEAPI"):
        try:
            prefs.compute_device_type = kind
        except TypeError:  # not built into this Blender
            continue
        prefs.get_devices()
        names = [d.name for d in prefs.devices if d.type == kind]
        if names:
            found[kind] = names
    return found


def setup_device(bpy, device: str, gpus: tuple[int, ...] | None = None) -> str:
    """"CPU", or "GPU" with exactly the devices `gpus` of the named backend enabled (None:
    every one Cycles lists; render/devices.py). A backend that is absent, or an index it does
    not list, is an error that says what is present (never a silent fallback to the CPU)."""
    if device == "CPU":
        return "CPU"
    from ..errors import device_missing
    from .devices import enable

    found = available_devices(bpy)
    if device not in found:
        raise device_missing(device, found)
    prefs = bpy.context.preferences.addons["cycles"].preferences
    prefs.compute_device_type = device
    prefs.get_devices()
    names = enable(prefs, device, gpus)
    log.info("rendering on %s: %s", device, ", ".join(names))
    return "GPU"
