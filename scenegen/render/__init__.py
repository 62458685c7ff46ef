"""Rendering: Cycles through `bpy` (Blender 5.0 as a module).

    blender.py    the renderer: scene building, cameras, passes (imports bpy)
    materials.py  procedural node graphs for the library (imports bpy)
    convert.py    OpenCV <-> Blender camera conventions (no bpy)
    exr.py        reading the pass EXR back (no bpy)
    preview.py    `scenegen materials preview`

`bpy` is imported only in this package, and only when a renderer is created:
`from scenegen.render import convert` works without Blender.
"""
