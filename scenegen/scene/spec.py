"""The scene spec: the plain, typed value handed from stage to stage.

`sample.py` draws a `SceneSpec` from (dataset seed, scene index) alone; `settle.py` fills in
each object's `pose` and the `physics` statistics; the renderer and the cropper read it. It is
JSON all the way (lists, not arrays), so it can be written, read back and compared.
"""

from __future__ import annotations

import json
from typing import TypedDict

import numpy as np

from ..appearance.look import Distractor, Look
from ..appearance.rig import PaperLight
from ..posemath.rotations import quat_to_matrix
from . import cameras
from .cameras import Camera


class Pose(TypedDict):
    t: list[float]  # model origin in the world, metres
    q: list[float]  # model-to-world rotation, quaternion (w, x, y, z)


class ObjectSpec(TypedDict, total=False):
    instance_index: int  # instance id in the frame = this + 1
    model_id: str
    material_id: str
    material_jitter: dict
    pose: Pose  # present once settled


class SceneSpec(TypedDict, total=False):
    """A scene; every key is present except `look` and `distractors`, which only a varied
    look draws (the factors' draws, appearance/look.py: lights, world, surface, finishes,
    sensor, clutter)."""

    scene_id: str
    dataset_seed: int
    scene_index: int
    config_hash: str
    objects: list[ObjectSpec]
    table_material_id: str
    table_jitter: dict
    light: PaperLight  # the paper's, drawn by every look (a varied rig: look["lights"])
    cameras: list[Camera]
    status: str  # planned | ok | failed
    reason: str
    physics: dict
    look: Look
    distractors: list[Distractor]  # [clutter] varied


def scene_id(seed: int, index: int) -> str:
    return f"s{seed}-{index:06d}"


def spec_json(spec: SceneSpec) -> str:
    return json.dumps(spec, sort_keys=True, separators=(",", ":"))


def world_pose(obj: ObjectSpec) -> tuple[np.ndarray, np.ndarray]:
    """(R_m2w, t_m2w) of a settled object."""
    return quat_to_matrix(np.asarray(obj["pose"]["q"])), np.asarray(obj["pose"]["t"])


def model_to_camera(obj: ObjectSpec, cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """(cam_R_m2c, cam_t_m2c) of a settled object seen by a camera."""
    R_mw, t_mw = world_pose(obj)
    _, R_wc, t_wc = cameras.camera_arrays(cam)
    return R_wc @ R_mw, R_wc @ t_mw + t_wc
