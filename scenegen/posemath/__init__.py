"""Pose math: rotations, the discretised view spheres, symmetry groups and view labels.

numpy and scipy only; no Blender, PyBullet or pyarrow here.
"""
