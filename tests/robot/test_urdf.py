"""The generated URDF in real PyBullet: joints, limits, and our FK against PyBullet's."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

from paperrepro.config import Config, compose
from paperrepro.robot import kinematics as K
from paperrepro.robot.model import JOINT_NAMES, RobotModel
from paperrepro.robot.urdf import foot_link_name, write_urdf


def load(bullet, cfg: Config, tmp_path, fixed: bool = True):
    pb, client = bullet
    path = tmp_path / "robot.urdf"
    write_urdf(cfg.robot, path)
    body = pb.loadURDF(str(path), useFixedBase=fixed, physicsClientId=client)
    count = pb.getNumJoints(body, physicsClientId=client)
    joints = [pb.getJointInfo(body, j, physicsClientId=client) for j in range(count)]
    return pb, client, body, joints


def test_urdf_has_12_revolute_joints_with_configured_limits(bullet, cfg: Config, tmp_path):
    pb, client, body, joints = load(bullet, cfg, tmp_path, fixed=False)
    revolute = [j for j in joints if j[2] == pb.JOINT_REVOLUTE]
    assert [j[1].decode() for j in revolute] == list(JOINT_NAMES)
    for k, info in enumerate(revolute):
        limits = cfg.robot.joints[k % 3]
        assert (info[8], info[9]) == pytest.approx((limits.lower, limits.upper), abs=1e-9)
        assert info[10] == pytest.approx(limits.effort)
        assert info[11] == pytest.approx(limits.velocity)
    feet = [j[12].decode() for j in joints if j[2] == pb.JOINT_FIXED]
    assert feet == [foot_link_name(leg) for leg in range(4)]
    mass = pb.getDynamicsInfo(body, -1, physicsClientId=client)[0] + sum(
        pb.getDynamicsInfo(body, j, physicsClientId=client)[0] for j in range(len(joints))
    )
    r = cfg.robot
    assert mass == pytest.approx(r.body_mass + 4 * (sum(r.link_masses) + r.foot_mass))


def random_poses(pb, client, body, joints, model: RobotModel, seed: int, count: int):
    """Put the robot in ``count`` random joint configurations and base poses; yield each."""
    revolute = [j[0] for j in joints if j[2] == pb.JOINT_REVOLUTE]
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(model.lower, model.upper)
        pose = np.r_[rng.uniform(-1, 1, 3), rng.uniform(-0.5, 0.5, 3)]
        pb.resetBasePositionAndOrientation(
            body, pose[:3], pb.getQuaternionFromEuler(pose[3:]), physicsClientId=client
        )
        for index, angle in zip(revolute, q, strict=True):
            pb.resetJointState(body, index, angle, physicsClientId=client)
        yield q, pose


@pytest.mark.parametrize("mounting", ["radial", "printed"])
def test_our_fk_matches_pybullet_link_frames(bullet, tmp_path, mounting: str) -> None:
    cfg = compose([f"robot.mounting={mounting}"])
    model = RobotModel.from_config(cfg.robot)
    pb, client, body, joints = load(bullet, cfg, tmp_path)
    worst = 0.0
    for q, pose in random_poses(pb, client, body, joints, model, seed=4, count=25):
        ours = K.leg_points(model, q, pose)  # (4 legs, 4 points, 3)
        for leg in range(4):
            for point in range(4):  # coxa, femur, tibia link frames, then the foot
                state = pb.getLinkState(
                    body, 4 * leg + point, computeForwardKinematics=True, physicsClientId=client
                )
                worst = max(worst, float(np.abs(np.array(state[4]) - ours[leg, point]).max()))
    assert worst < 1e-6


def test_urdf_is_deterministic_and_well_formed(cfg: Config, tmp_path) -> None:
    a, b = tmp_path / "a.urdf", tmp_path / "b.urdf"
    write_urdf(cfg.robot, a)
    write_urdf(cfg.robot, b)
    assert a.read_bytes() == b.read_bytes()
    root = ET.parse(a).getroot()
    assert root.tag == "robot" and len(root.findall("link")) == 1 + 4 * 4


def test_centre_of_mass_matches_pybullet_link_masses(bullet, cfg: Config, tmp_path) -> None:
    model = RobotModel.from_config(cfg.robot)
    pb, client, body, joints = load(bullet, cfg, tmp_path)
    for q, pose in random_poses(pb, client, body, joints, model, seed=5, count=10):
        total = model.body_mass * pose[:3]
        for link in range(len(joints)):
            mass = pb.getDynamicsInfo(body, link, physicsClientId=client)[0]
            com = pb.getLinkState(body, link, computeForwardKinematics=True, physicsClientId=client)
            total = total + mass * np.array(com[0])
        np.testing.assert_allclose(
            K.centre_of_mass(model, q, pose), total / model.total_mass, atol=1e-6
        )
