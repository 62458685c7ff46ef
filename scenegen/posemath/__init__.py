"""Pose math: rotations, the discretised view spheres, symmetry groups and view labels.

    rotations.py   quaternions (w, x, y, z), matrices, d_rot, random rotations
    views.py       the 80- and 168-view spheres
    symmetry.py    rotation groups from symmetry orders, symmetry-aware distances
    labels.py      a pose's view labels (the nearest views, symmetry-aware)
    projection.py  pinhole projection and camera centres

numpy and scipy only; no Blender, PyBullet or pyarrow here.
"""
