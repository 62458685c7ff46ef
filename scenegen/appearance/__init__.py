"""Appearance as data, below the scene sampler and the renderer (no Blender here).

    library.py  the material library (`materials/*.json`) and its seeded per-instance jitter

scene/sample.py draws from it; render/materials.py realises its entries as node graphs.
"""
