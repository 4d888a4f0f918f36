"""Forward kinematics (Eq. 1-3) and analytic inverse kinematics (Eq. 5-8), vectorised.

Shapes: a body pose is ``(..., 6)`` = (x, y, z, roll, pitch, yaw) in m and rad, the world
pose of the body frame (the reference point of the paper's Eq. 3); joint angles are
``(..., 3 n)`` in joint-index order for the ``n`` legs asked for; foot positions are
``(..., n, 3)`` in the world frame. Leading dimensions (time steps, candidates) broadcast.

The leg chain follows Table 1's DH parameters: j1 turns about the body z axis, the link L1
then carries j2 and j3, whose parallel axes are horizontal, and Eq. 1 gives the foot at
``(c1 (L1 + L2 c2 + L3 c23), s1 (...), -L2 s2 - L3 s23)`` in the leg's base frame
``T(X_i, Y_i, Z_i) Rz(theta_Zi)`` (Eq. 2). So a positive j2 or j3 lowers its link.

The inverse solves the same chain for a general body pose: the foot is taken into the
leg's base frame, where Eq. 6-8 apply as printed for a level body. We use the knee-up
branch (the knee above the hip-foot line, as a sprawling leg stands) with the signs that
Eq. 1 implies, and atan2 where the paper has arcsin (docs/decisions.md, "Inverse kinematics").
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from paperrepro.robot.model import JOINTS_PER_LEG, N_LEGS, RobotModel

ALL_LEGS = tuple(range(N_LEGS))

# A target this close beyond the workspace boundary (m) is rounding, not a request to reach
# further: it is clamped onto the boundary.
_REACH_ROUNDING = 1e-9


class UnreachableError(ValueError):
    """A foot target outside the leg's workspace (one-line message names leg and time step)."""


class JointLimitError(ValueError):
    """An IK solution outside the configured joint limits."""


def rotation_matrix(rpy: np.ndarray) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` for ``rpy (..., 3)``; returns ``(..., 3, 3)``."""
    rpy = np.asarray(rpy, dtype=float)
    c, s = np.cos(rpy), np.sin(rpy)
    cr, cp, cy = c[..., 0], c[..., 1], c[..., 2]
    sr, sp, sy = s[..., 0], s[..., 1], s[..., 2]
    rot = np.empty((*rpy.shape[:-1], 3, 3))
    rot[..., 0, 0] = cy * cp
    rot[..., 0, 1] = cy * sp * sr - sy * cr
    rot[..., 0, 2] = cy * sp * cr + sy * sr
    rot[..., 1, 0] = sy * cp
    rot[..., 1, 1] = sy * sp * sr + cy * cr
    rot[..., 1, 2] = sy * sp * cr - cy * sr
    rot[..., 2, 0] = -sp
    rot[..., 2, 1] = cp * sr
    rot[..., 2, 2] = cp * cr
    return rot


def _legs(legs: Sequence[int] | None) -> np.ndarray:
    idx = np.asarray(ALL_LEGS if legs is None else legs, dtype=int)
    if idx.ndim != 1 or idx.size == 0 or idx.min() < 0 or idx.max() >= N_LEGS:
        raise ValueError(f"legs={legs!r}: expected distinct leg indices in 0..3")
    if len(set(idx.tolist())) != idx.size:
        raise ValueError(f"legs={legs!r}: expected distinct leg indices in 0..3")
    return idx


def _pose(pose: np.ndarray) -> np.ndarray:
    pose = np.asarray(pose, dtype=float)
    if pose.shape[-1:] != (6,):
        raise ValueError(f"pose has shape {pose.shape}: expected (..., 6) = x, y, z, r, p, y")
    return pose


def _check_angles(angles: np.ndarray, n: int) -> np.ndarray:
    angles = np.asarray(angles, dtype=float)
    if angles.shape[-1:] != (JOINTS_PER_LEG * n,):
        raise ValueError(
            f"angles has shape {angles.shape}: expected (..., {JOINTS_PER_LEG * n}) for {n} legs"
        )
    return angles.reshape(*angles.shape[:-1], n, JOINTS_PER_LEG)


def _leg_to_world(model: RobotModel, local: np.ndarray, pose: np.ndarray, idx: np.ndarray):
    """Points ``(..., n, 3)`` in each leg's base frame to the world (Eq. 2, then Eq. 3)."""
    cm, sm = np.cos(model.mount_angles[idx]), np.sin(model.mount_angles[idx])
    hips = model.hips[idx]
    x, y = local[..., 0], local[..., 1]
    body = np.stack(
        [cm * x - sm * y + hips[:, 0], sm * x + cm * y + hips[:, 1], local[..., 2] + hips[:, 2]],
        axis=-1,
    )
    rot = rotation_matrix(pose[..., 3:])
    return body @ np.swapaxes(rot, -1, -2) + pose[..., None, :3]


def _world_to_leg(model: RobotModel, points: np.ndarray, pose: np.ndarray, idx: np.ndarray):
    """World points ``(..., n, 3)`` into each leg's base frame (inverse of Eq. 3, then Eq. 2)."""
    rot = rotation_matrix(pose[..., 3:])
    body = (points - pose[..., None, :3]) @ rot - model.hips[idx]
    cm, sm = np.cos(model.mount_angles[idx]), np.sin(model.mount_angles[idx])
    x, y = body[..., 0], body[..., 1]
    return np.stack([cm * x + sm * y, cm * y - sm * x, body[..., 2]], axis=-1)


def leg_points(
    model: RobotModel,
    angles: np.ndarray,
    pose: np.ndarray,
    legs: Sequence[int] | None = None,
) -> np.ndarray:
    """World positions of each leg's joints and foot: ``(..., n, 4, 3)``.

    Along axis -2: O_i (j1), the end of L1 (j2), the end of L2 (j3), the foot (end of L3).
    """
    idx = _legs(legs)
    q = _check_angles(angles, idx.size)
    pose = _pose(pose)
    l1, l2, l3 = model.link_lengths
    c1, s1 = np.cos(q[..., 0]), np.sin(q[..., 0])
    t2, t23 = q[..., 1], q[..., 1] + q[..., 2]
    zero = np.zeros_like(t2)
    knee_r, knee_z = l1 + l2 * np.cos(t2), -l2 * np.sin(t2)
    radial = np.stack([zero, zero + l1, knee_r, knee_r + l3 * np.cos(t23)], axis=-1)
    height = np.stack([zero, zero, knee_z, knee_z - l3 * np.sin(t23)], axis=-1)
    local = np.stack([radial * c1[..., None], radial * s1[..., None], height], axis=-1)
    local = np.moveaxis(local, -2, 0)  # (4, ..., n, 3): the four points share the pose
    return np.moveaxis(_leg_to_world(model, local, pose, idx), 0, -2)


def forward(
    model: RobotModel,
    angles: np.ndarray,
    pose: np.ndarray,
    legs: Sequence[int] | None = None,
) -> np.ndarray:
    """World foot positions ``(..., n, 3)`` of joint angles ``(..., 3 n)`` at body ``pose``."""
    idx = _legs(legs)
    q = _check_angles(angles, idx.size)
    pose = _pose(pose)
    l1, l2, l3 = model.link_lengths
    t2, t23 = q[..., 1], q[..., 1] + q[..., 2]
    radial = l1 + l2 * np.cos(t2) + l3 * np.cos(t23)  # Eq. 1
    height = -l2 * np.sin(t2) - l3 * np.sin(t23)
    local = np.stack([radial * np.cos(q[..., 0]), radial * np.sin(q[..., 0]), height], axis=-1)
    return _leg_to_world(model, local, pose, idx)


def centre_of_mass(model: RobotModel, angles: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """The whole robot's centre of mass ``(..., 3)`` (m) for joint angles ``(..., 12)``.

    The body's mass sits at the body-frame origin, each link's at its middle (as in the
    URDF), each foot's at the foot point.
    """
    points = leg_points(model, angles, pose)  # (..., 4, 4, 3)
    links = 0.5 * (points[..., :-1, :] + points[..., 1:, :])  # (..., 4, 3, 3) link middles
    legs = np.einsum("k,...lkj->...j", model.link_masses, links)
    legs = legs + model.foot_mass * points[..., 3, :].sum(axis=-2)
    body = model.body_mass * np.asarray(pose, dtype=float)[..., :3]
    return (body + legs) / model.total_mass


def hip_positions(model: RobotModel, pose: np.ndarray, legs: Sequence[int] | None = None):
    """World positions of the hips O_i (Eq. 4): ``(..., n, 3)``."""
    idx = _legs(legs)
    pose = _pose(pose)
    return _leg_to_world(model, np.zeros((idx.size, 3)), pose, idx)


def _where(flat_index: int, lead_shape: tuple[int, ...]) -> str:
    if len(lead_shape) == 0:
        return ""
    if len(lead_shape) == 1:
        return f", time step {flat_index}"
    return f", sample {np.unravel_index(flat_index, lead_shape)}"


def inverse(
    model: RobotModel,
    feet: np.ndarray,
    pose: np.ndarray,
    legs: Sequence[int] | None = None,
    *,
    check_limits: bool = False,
) -> np.ndarray:
    """Joint angles ``(..., 3 n)`` that put the feet ``(..., n, 3)`` (world, m) where asked.

    Raises :class:`UnreachableError` naming the leg (1-based, as in the paper), the time
    step and the distance out of reach when a target lies outside the workspace; with
    ``check_limits`` also :class:`JointLimitError` for a solution beyond the joint limits.
    """
    idx = _legs(legs)
    feet = np.asarray(feet, dtype=float)
    if feet.shape[-2:] != (idx.size, 3):
        raise ValueError(
            f"feet has shape {feet.shape}: expected (..., {idx.size}, 3) for legs {idx.tolist()}"
        )
    pose = _pose(pose)
    lead = np.broadcast_shapes(feet.shape[:-2], pose.shape[:-1])
    local = np.broadcast_to(_world_to_leg(model, feet, pose, idx), (*lead, idx.size, 3))

    l1, l2, l3 = model.link_lengths
    horizontal = np.hypot(local[..., 0], local[..., 1])  # L_D
    theta1 = np.arctan2(local[..., 1], local[..., 0])  # Eq. 6 in the leg's own frame
    radial = horizontal - l1
    drop = -local[..., 2]  # Z_offset: how far the foot is below the hip
    dist = np.hypot(radial, drop)  # L
    lo, hi = model.reach
    excess = np.maximum(dist - hi, lo - dist)
    bad = (excess > _REACH_ROUNDING) | (horizontal < 1e-9)
    if bad.any():
        flat = int(np.flatnonzero(bad.reshape(-1))[0])
        k_step, k_leg = divmod(flat, idx.size)
        leg = int(idx[k_leg]) + 1
        count = int(bad.sum())
        more = f" ({count - 1} more such targets)" if count > 1 else ""
        d = float(dist.reshape(-1)[flat])
        if float(horizontal.reshape(-1)[flat]) < 1e-9:
            reason = "foot target on the coxa axis, where j1 is undefined"
        elif d > hi:
            reason = f"foot {d - hi:.4f} m out of reach (femur joint to foot {d:.4f} > {hi:.4f} m)"
        else:
            reason = f"foot {lo - d:.4f} m too close (femur joint to foot {d:.4f} < {lo:.4f} m)"
        raise UnreachableError(f"leg {leg}{_where(k_step, lead)}: {reason}{more}")

    cos_knee = np.clip((l2**2 + l3**2 - dist**2) / (2 * l2 * l3), -1.0, 1.0)
    knee = np.arccos(cos_knee)  # interior angle at the knee
    theta3 = np.pi - knee  # Eq. 7
    hip_inner = np.arctan2(l3 * np.sin(knee), l2 - l3 * cos_knee)  # Eq. 8's arcsin term
    theta2 = np.arctan2(drop, radial) - hip_inner  # knee up: femur raised from the hip-foot line
    q = np.stack([theta1, theta2, theta3], axis=-1).reshape(*lead, idx.size * JOINTS_PER_LEG)
    if check_limits:
        check_joint_limits(model, q, idx)
    return q


def check_joint_limits(model: RobotModel, q: np.ndarray, legs: np.ndarray | None = None):
    """Raise :class:`JointLimitError` for the first angle of ``q (..., 3 n)`` out of limits."""
    idx = _legs(None if legs is None else list(legs))
    joints = (idx[:, None] * JOINTS_PER_LEG + np.arange(JOINTS_PER_LEG)).reshape(-1)
    lower, upper = model.lower[joints], model.upper[joints]
    out = (q < lower - 1e-12) | (q > upper + 1e-12)
    if out.any():
        flat = int(np.flatnonzero(out.reshape(-1))[0])
        k_step, k_joint = divmod(flat, joints.size)
        leg, k = divmod(int(joints[k_joint]), JOINTS_PER_LEG)
        value = float(q.reshape(-1)[flat])
        raise JointLimitError(
            f"leg {leg + 1}, joint j{k + 1}{_where(k_step, q.shape[:-1])}: angle {value:.4f} rad "
            f"outside the limits [{lower[k_joint]:.4f}, {upper[k_joint]:.4f}] rad"
        )
