"""Rendering backends. `bpy` is imported only inside this subpackage, and only when a renderer
is created: `from scenegen.render import convert` works without Blender."""
