"""FK (Eq. 1-3) and IK (Eq. 5-8): round trips, an independent DH chain, the paper's formulas."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from paperrepro.robot import kinematics as K
from paperrepro.robot.model import RobotModel

finite = {"allow_nan": False, "allow_infinity": False}


def dh(theta: float, alpha: float, a: float, d: float = 0.0) -> np.ndarray:
    """Standard DH transform Rz(theta) Tz(d) Tx(a) Rx(alpha)."""
    ct, st_, ca, sa = np.cos(theta), np.sin(theta), np.cos(alpha), np.sin(alpha)
    return np.array(
        [
            [ct, -st_ * ca, st_ * sa, a * ct],
            [st_, ct * ca, -ct * sa, a * st_],
            [0, sa, ca, d],
            [0, 0, 0, 1],
        ]
    )


def homogeneous(rot: np.ndarray, xyz) -> np.ndarray:
    out = np.eye(4)
    out[:3, :3] = rot
    out[:3, 3] = xyz
    return out


def test_rotation_matrix_is_zyx_euler() -> None:
    rpy = np.random.default_rng(0).uniform(-1.5, 1.5, size=(50, 3))
    ours = K.rotation_matrix(rpy)
    ref = Rotation.from_euler("ZYX", rpy[:, ::-1]).as_matrix()
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_forward_matches_the_dh_chain_of_table_1(model: RobotModel) -> None:
    rng = np.random.default_rng(1)
    l1, l2, l3 = model.link_lengths
    for _ in range(20):
        q = rng.uniform(-1.5, 1.5, size=12)
        pose = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)]
        world = homogeneous(Rotation.from_euler("ZYX", pose[:2:-1]).as_matrix(), pose[:3])
        ours = K.forward(model, q, pose)
        for leg in range(4):
            base = homogeneous(
                Rotation.from_euler("z", model.mount_angles[leg]).as_matrix(), model.hips[leg]
            )
            t1, t2, t3 = q[3 * leg : 3 * leg + 3]
            chain = world @ base @ dh(t1, -np.pi / 2, l1) @ dh(t2, 0, l2) @ dh(t3, 0, l3)
            np.testing.assert_allclose(ours[leg], chain[:3, 3], atol=1e-12)


def reachable_target(model: RobotModel, leg: int, rng_draws: tuple[float, ...]) -> np.ndarray:
    """A foot point in the leg's base frame inside this IK branch's workspace."""
    theta1, dist_frac, elevation = rng_draws
    lo, hi = model.reach
    dist = lo + 1e-4 + dist_frac * (hi - lo - 2e-4)
    # The femur joint sees the foot at ``elevation`` below horizontal; keep the foot on the
    # outward side of the coxa axis (radial distance > 5 mm), where j1 is defined.
    radial = dist * np.cos(elevation)
    drop = dist * np.sin(elevation)
    horizontal = model.link_lengths[0] + radial
    if horizontal < 5e-3:
        horizontal = 5e-3
    return np.array([horizontal * np.cos(theta1), horizontal * np.sin(theta1), -drop])


@settings(max_examples=200, deadline=None)
@given(
    draws=st.lists(
        st.tuples(
            st.floats(-1.0, 1.0, **finite),
            st.floats(0.0, 1.0, **finite),
            st.floats(-1.2, 1.5, **finite),
        ),
        min_size=4,
        max_size=4,
    ),
    pose=st.tuples(*[st.floats(-2.0, 2.0, **finite)] * 3, *[st.floats(-0.6, 0.6, **finite)] * 3),
)
def test_fk_of_ik_returns_the_target(model: RobotModel, draws, pose) -> None:
    pose = np.asarray(pose)
    local = np.stack([reachable_target(model, leg, d) for leg, d in enumerate(draws)])
    targets = K._leg_to_world(model, local, pose, np.arange(4))
    q = K.inverse(model, targets, pose)
    np.testing.assert_allclose(K.forward(model, q, pose), targets, atol=1e-9)
    assert np.all(q[2::3] >= 0)  # the knee-up branch


def test_ik_inverts_fk_on_the_knee_up_branch(model: RobotModel) -> None:
    rng = np.random.default_rng(2)
    q = np.column_stack(
        [rng.uniform(-1, 1, 500), rng.uniform(-1.2, 0.8, 500), rng.uniform(0.3, 2.6, 500)]
    )
    q = np.tile(q, 4)
    pose = np.column_stack([rng.uniform(-1, 1, (500, 3)), rng.uniform(-0.4, 0.4, (500, 3))])
    feet = K.forward(model, q, pose)
    l1, l2, l3 = model.link_lengths
    radial = l1 + l2 * np.cos(q[:, 1::3]) + l3 * np.cos(q[:, 1::3] + q[:, 2::3])
    keep = radial.min(axis=1) > 0.01  # the foot outward of the coxa axis, where j1 is defined
    assert keep.mean() > 0.8
    np.testing.assert_allclose(K.inverse(model, feet[keep], pose[keep]), q[keep], atol=1e-9)


def test_level_body_ik_equals_the_papers_equations(model: RobotModel) -> None:
    """Eq. 6-8 for a level body, with the two sign fixes of docs/decisions.md."""
    l1, l2, l3 = model.link_lengths
    pose = np.array([0.05, -0.02, 0.135, 0.0, 0.0, 0.3])
    hips = K.hip_positions(model, pose)
    rng = np.random.default_rng(3)
    for _ in range(50):
        direction = model.mount_angles + pose[5] + rng.uniform(-0.4, 0.4, 4)
        reach = l1 + rng.uniform(0.12, 0.22, 4)
        feet = hips + np.column_stack(
            [reach * np.cos(direction), reach * np.sin(direction), np.zeros(4)]
        )
        feet[:, 2] = 0.0
        q = K.inverse(model, feet, pose).reshape(4, 3)
        o, p = hips, feet
        # Eq. 6 with the hip-to-foot direction (the printed atan2(O - p) points foot-to-hip).
        theta1 = np.arctan2(p[:, 1] - o[:, 1], p[:, 0] - o[:, 0]) - pose[5] - model.mount_angles
        theta1 = np.angle(np.exp(1j * theta1))
        l_d = np.hypot(o[:, 1] - p[:, 1], o[:, 0] - p[:, 0])
        z_off = pose[2]
        length = np.sqrt((l_d - l1) ** 2 + z_off**2)
        theta3 = np.pi - np.arccos((l2**2 + l3**2 - length**2) / (2 * l2 * l3))  # Eq. 7
        theta2_printed = np.arcsin(l3 / length * np.sin(np.pi - theta3)) - np.arctan2(
            z_off, l_d - l1
        )  # Eq. 8 as printed, valid while the hip angle is below 90 deg
        valid = l2**2 + length**2 > l3**2
        np.testing.assert_allclose(q[:, 0], theta1, atol=1e-12)
        np.testing.assert_allclose(q[:, 2], theta3, atol=1e-9)
        np.testing.assert_allclose(q[valid, 1], -theta2_printed[valid], atol=1e-9)


def test_shapes_broadcast_and_legs_subset(model: RobotModel) -> None:
    q = np.tile([0.1, -0.8, 2.0], 4)
    pose = np.array([0, 0, 0.135, 0, 0, 0])
    feet = K.forward(model, q, pose)
    batch = K.forward(model, np.broadcast_to(q, (7, 5, 12)), pose)
    assert batch.shape == (7, 5, 4, 3)
    np.testing.assert_allclose(batch[3, 2], feet)
    two = K.inverse(model, feet[[1, 3]], pose, legs=[1, 3])
    np.testing.assert_allclose(two, q[[3, 4, 5, 9, 10, 11]], atol=1e-12)
    assert K.leg_points(model, q, pose).shape == (4, 4, 3)
    with pytest.raises(ValueError, match=r"expected \(\.\.\., 6\)"):
        K.forward(model, q, pose[:5])
    with pytest.raises(ValueError, match="distinct leg indices"):
        K.forward(model, q[:6], pose, legs=[1, 1])


def test_unreachable_target_names_leg_step_and_distance(model: RobotModel) -> None:
    pose = np.zeros((10, 6))
    pose[:, 2] = 0.135
    q = np.tile([0.0, -0.9, 2.1], 4)
    feet = K.forward(model, np.broadcast_to(q, (10, 12)), pose).copy()
    feet[6, 2, :2] = model.hips[2, :2] * 5  # leg 3 at time step 6, well beyond reach
    with pytest.raises(K.UnreachableError) as info:
        K.inverse(model, feet, pose)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("leg 3, time step 6: foot ")
    assert "m out of reach" in message
    _, hi = model.reach
    local = K._world_to_leg(model, feet[6:7, 2:3], pose[6], np.array([2]))[0, 0]
    expected = np.hypot(np.hypot(local[0], local[1]) - model.link_lengths[0], local[2]) - hi
    assert f"foot {expected:.4f} m out of reach" in message


def test_too_close_and_axis_targets_raise(model: RobotModel) -> None:
    pose = np.array([0, 0, 0.135, 0, 0, 0])
    hips = K.hip_positions(model, pose)
    feet = K.forward(model, np.tile([0.0, -0.9, 2.1], 4), pose)
    feet[0] = hips[0] + [0, 0, -0.05]  # straight under the coxa axis
    with pytest.raises(K.UnreachableError, match="leg 1: foot target on the coxa axis"):
        K.inverse(model, feet, pose)
    direction = np.array([np.cos(model.mount_angles[1]), np.sin(model.mount_angles[1]), 0])
    feet[0] = K.forward(model, np.tile([0.0, -0.9, 2.1], 4), pose)[0]
    feet[1] = hips[1] + model.link_lengths[0] * direction + [0, 0, -0.05]
    with pytest.raises(K.UnreachableError, match=r"leg 2: foot 0\.0595 m too close"):
        K.inverse(model, feet, pose)


def test_joint_limits_are_checked_on_request(model: RobotModel) -> None:
    pose = np.array([0, 0, 0.135, 0, 0, 0])
    q = np.tile([0.0, -0.9, 2.1], 4)
    q[3] = 1.3  # leg 2 coxa beyond +60 deg
    feet = K.forward(model, q, pose)
    np.testing.assert_allclose(K.inverse(model, feet, pose), q, atol=1e-12)
    with pytest.raises(K.JointLimitError, match=r"leg 2, joint j1: angle 1\.3000 rad outside"):
        K.inverse(model, feet, pose, check_limits=True)
