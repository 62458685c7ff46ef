"""Appearance as data, below the scene sampler and the renderer (no Blender here).

    library.py  the material library (`materials/*.json`) and its seeded per-instance jitter
    look.py     the look's factors: the seeded draws of lighting, surfaces, finishes,
                sensor and clutter (typed: Look, Sensor, Distractor, Draws)
    rig.py      a scene's lighting as one typed value (Light, World, Rig) and the light
                kinds' registry
    sensor.py   the camera a scene is seen through: exposure, white balance, noise, JPEG

scene/sample.py draws from it; render/materials.py realises its entries as node graphs.
"""
