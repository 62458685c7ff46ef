"""PyBullet settling: objects dropped on the table until they rest (the client is scenegen.bullet).

The table is a static 1 m x 1 m slab whose top face is z = 0. Each body's collision shape is
the catalog's OBJ (one convex part per object in the file). The simulation runs in DIRECT mode
with an explicit fixed time step and substeps, until every body has stayed below the rest
speeds for a continuous window, or until the time limit (the paper's rule).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import bullet
from ..config import TABLE_HALF_M as TABLE_HALF
from ..config import TABLE_THICKNESS_M as TABLE_THICKNESS
from ..config import PhysicsConfig
from ..logs import quiet_c_output
from ..posemath.rotations import quat_to_matrix


@dataclass
class Body:
    collision_path: str
    mass_kg: float
    com: list[float]  # centre of mass in the model frame (metres)


@dataclass
class SimResult:
    positions: np.ndarray  # (N, 3) model-frame origins in the world
    quats: np.ndarray  # (N, 4) w, x, y, z
    sim_time_s: float
    steps: int
    hit_time_limit: bool
    max_penetration_m: float  # deepest object-object contact (positive = overlap)
    pairs_penetrating: list[tuple[int, int]] = field(default_factory=list)
    initial_penetrating: list[tuple[int, int]] = field(default_factory=list)


def simulate(bodies: list[Body], positions: np.ndarray, quats: np.ndarray,
             cfg: PhysicsConfig) -> SimResult:
    """Drop bodies from their initial poses and step until rest or the time limit."""
    b = bullet.connect()
    try:
        ids = _build_world(b, bodies, positions, quats, cfg)
        initial = _penetrating_pairs(b, ids, cfg.penetration_tolerance_m)[1]
        if initial:  # the paper's rule: intersecting objects restart the scene
            return SimResult(positions=np.asarray(positions, dtype=np.float64),
                             quats=np.asarray(quats, dtype=np.float64), sim_time_s=0.0, steps=0,
                             hit_time_limit=False,
                             max_penetration_m=0.0, initial_penetrating=initial)
        steps, hit_limit = _step_to_rest(b, ids, cfg)
        positions_arr, quats_arr = _model_poses(b, ids, bodies)
        deepest, pairs = _penetrating_pairs(b, ids, cfg.penetration_tolerance_m)
        return SimResult(positions=positions_arr, quats=quats_arr,
                         sim_time_s=steps * cfg.time_step_s, steps=steps,
                         hit_time_limit=hit_limit, max_penetration_m=float(deepest),
                         pairs_penetrating=pairs)
    finally:
        b.disconnect()


def _build_world(b: bullet.Client, bodies: list[Body], positions, quats, cfg: PhysicsConfig
                 ) -> list[int]:
    """Gravity, the table slab and every body at its initial pose; returns the body ids."""
    b.setGravity(0, 0, -9.81)
    b.setPhysicsEngineParameter(fixedTimeStep=cfg.time_step_s, numSubSteps=cfg.substeps)
    table_shape = b.createCollisionShape(
        b.GEOM_BOX, halfExtents=[TABLE_HALF, TABLE_HALF, TABLE_THICKNESS / 2])
    table = b.createMultiBody(0, table_shape, basePosition=[0, 0, -TABLE_THICKNESS / 2])
    b.changeDynamics(table, -1, lateralFriction=cfg.lateral_friction, restitution=cfg.restitution)
    shapes: dict[str, int] = {}
    ids = []
    for body, pos, q in zip(bodies, positions, quats):
        if body.collision_path not in shapes:
            with quiet_c_output(stderr=True):
                shapes[body.collision_path] = b.createCollisionShape(
                    b.GEOM_MESH, fileName=str(body.collision_path))
        bid = b.createMultiBody(
            body.mass_kg, shapes[body.collision_path], basePosition=list(map(float, pos)),
            baseOrientation=[float(q[1]), float(q[2]), float(q[3]), float(q[0])],
            baseInertialFramePosition=list(map(float, body.com)))
        b.changeDynamics(bid, -1, lateralFriction=cfg.lateral_friction,
                         rollingFriction=cfg.rolling_friction,
                         spinningFriction=cfg.spinning_friction, restitution=cfg.restitution,
                         linearDamping=cfg.linear_damping, angularDamping=cfg.angular_damping)
        ids.append(bid)
    return ids


def _step_to_rest(b: bullet.Client, ids: list[int], cfg: PhysicsConfig) -> tuple[int, bool]:
    """Step until every body stayed at rest for the window, or the time limit: (steps, hit)."""
    dt = cfg.time_step_s
    max_steps = int(round(cfg.time_limit_s / dt))
    window = max(1, int(round(cfg.rest_window_s / dt)))
    calm, steps = 0, 0
    while steps < max_steps:
        b.stepSimulation()
        steps += 1
        if _all_at_rest(b, ids, cfg):
            calm += 1
            if calm >= window:
                break
        else:
            calm = 0
    return steps, calm < window


def _model_poses(b: bullet.Client, ids: list[int], bodies: list[Body]) -> tuple[np.ndarray, np.ndarray]:
    """(positions (N, 3), quats (N, 4) w, x, y, z) of the model origins: pybullet reports the
    base frame at the inertial frame, so each is moved back by its centre of mass."""
    pos_out, q_out = [], []
    for bid in ids:
        pos, orn = b.getBasePositionAndOrientation(bid)
        pos_out.append(pos)
        q_out.append([orn[3], orn[0], orn[1], orn[2]])
    quats_arr = np.asarray(q_out, dtype=np.float64)
    positions_arr = np.asarray(pos_out, dtype=np.float64)
    if len(ids):
        R = quat_to_matrix(quats_arr)
        com = np.asarray([body.com for body in bodies])
        positions_arr = positions_arr - np.einsum("nij,nj->ni", R, com)
    return positions_arr, quats_arr


def _penetrating_pairs(b: bullet.Client, ids: list[int], tol: float
                       ) -> tuple[float, list[tuple[int, int]]]:
    """(deepest overlap in metres, pairs overlapping by more than tol) between bodies."""
    deepest, pairs = 0.0, []
    for i in range(len(ids)):
        for j in range(i + 1, len(ids)):
            pts = b.getClosestPoints(ids[i], ids[j], distance=0.0)
            if pts:
                depth = -min(c[8] for c in pts)
                deepest = max(deepest, depth)
                if depth > tol:
                    pairs.append((i, j))
    return deepest, pairs


def _all_at_rest(b: bullet.Client, ids: list[int], cfg: PhysicsConfig) -> bool:
    for bid in ids:
        lin, ang = b.getBaseVelocity(bid)
        if (lin[0] ** 2 + lin[1] ** 2 + lin[2] ** 2 > cfg.rest_linear_speed_m_s ** 2
                or ang[0] ** 2 + ang[1] ** 2 + ang[2] ** 2 > cfg.rest_angular_speed_rad_s ** 2):
            return False
    return True

