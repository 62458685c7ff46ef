"""Frames to training rows: crops, BOP visibility, labels, and the models' depth views.

    crop.py         amodal silhouettes, visibility, the square crop and its intrinsics
    rows.py         settled spec + rendered frames -> crop rows with view labels
    depth_views.py  depth maps of each model from the 80 / 168 view spheres (Embree)
coords.py       object-coordinate and normal maps of each crop (output.object_coords)
"""
