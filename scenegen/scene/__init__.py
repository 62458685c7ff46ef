"""Scenes: the typed spec, its seeded sampling, the camera rig, and physics settling.

    spec.py     SceneSpec and friends (TypedDicts), pose helpers
    cameras.py  the camera rig and pinhole geometry (OpenCV convention)
    sample.py   (dataset seed, scene index) -> SceneSpec without poses
    settle.py   PyBullet settling and the restart rule
    physics.py  stepping the bodies to rest (the client is scenegen.bullet)
distractors.py  the clutter's shapes (boxes, cylinders, spheres, capsules)
"""

from .sample import place, sample_scene
from .settle import settle_scene
from .spec import SceneSpec, model_to_camera, scene_id, spec_json, world_pose

__all__ = ["SceneSpec", "model_to_camera", "place", "sample_scene", "scene_id",
           "settle_scene", "spec_json", "world_pose"]
