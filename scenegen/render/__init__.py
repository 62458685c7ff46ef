"""Rendering: Cycles through `bpy` (Blender 5.0 as a module).

    blender.py    the renderer: render calls, ids-only renders, read-back, stats (imports bpy)
    cycles_setup.py  the device, sampling and fixed scene settings
    objects.py    a scene's table, parts, distractors and their materials, lights and world
    lights.py     a rig's lights and world as Blender objects and nodes
    camera.py     the camera and render windows
    materials.py  procedural node graphs for the library (imports bpy)
    convert.py    OpenCV <-> Blender camera conventions (no bpy)
    exr.py        reading the pass EXR back (no bpy)
    preview.py    `scenegen materials preview`
    strategy.py   one strategy per render.region (frame, crops, crop_cameras, whole frames)
    devices.py    the GPUs a render process renders on (CUDA_VISIBLE_DEVICES, --gpus)
    cpus.py       the cores a CPU render process runs on (one worker's apart from another's)

`bpy` is imported only in this package, and only when a renderer is created:
`from scenegen.render import convert` works without Blender.
"""
