"""The PyBullet world in real PyBullet: standing, tracking, interpolation, falls, determinism."""

from __future__ import annotations

import dataclasses

import numpy as np
import pybullet as pb
import pytest

from paperrepro.config import Config, ConfigError, compose
from paperrepro.robot import kinematics as K
from paperrepro.robot.model import RobotModel, joint_index
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import write_urdf
from paperrepro.sim.world import Execution, World, interpolate_targets, steps_per_sample

ACTUATORS = ["position", "pd_torque"]


@pytest.fixture(scope="module")
def urdf(tmp_path_factory) -> str:
    path = tmp_path_factory.mktemp("robot") / "robot.urdf"
    write_urdf(compose().robot, path)
    return str(path)


def open_world(cfg: Config, urdf: str, gui: bool = False) -> World:
    robot = Robot.from_config(cfg.robot, cfg.planner.gait)
    return World(cfg.sim, robot, urdf, cfg.planner.gait.control_rate_hz, gui=gui)


def config(actuator: str = "position") -> Config:
    rate = ["sim.physics_hz=240"] if actuator == "pd_torque" else []  # its stable rate
    return compose([f"sim.actuator={actuator}", *rate])


def robot_weight(cfg: Config) -> float:
    r = cfg.robot
    return (r.body_mass + 4 * (sum(r.link_masses) + r.foot_mass)) * cfg.sim.gravity


def hold(q: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(q, (n, 1)), np.ones((n, 4), dtype=bool)


def shift_then_lift_leg1(cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """0.5 s body shift 4 cm away from leg 1, 0.5 s lifting leg 1 (j2 -0.2 rad), 0.25 s hold."""
    model = RobotModel.from_config(cfg.robot)
    offsets = Robot.from_config(cfg.robot, cfg.planner.gait).stance.offsets
    h = cfg.planner.gait.hip_height
    feet = offsets + np.array([0.0, 0.0, h])
    ramp = 0.5 * (1 - np.cos(np.pi * np.linspace(0.0, 1.0, 30)))  # smooth 0 -> 1
    away = -model.hips[0, :2] / np.linalg.norm(model.hips[0, :2])  # towards leg 3
    poses = np.zeros((30, 6))
    poses[:, 2] = h
    poses[:, :2] = ramp[:, None] * 0.04 * away
    shift = K.inverse(model, np.broadcast_to(feet, (30, 4, 3)), poses, check_limits=True)
    lift = np.tile(shift[-1], (30, 1))
    lift[:, joint_index(1, 2)] -= 0.2 * ramp  # a negative j2 raises the femur
    targets = np.vstack([shift, lift, np.tile(lift[-1], (15, 1))])
    stance = np.ones((len(targets), 4), dtype=bool)
    stance[30:, 0] = False
    return targets, stance


# --------------------------------------------------------------------------- standing


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_held_nominal_stance_stays_put(urdf, actuator: str) -> None:
    cfg = config(actuator)
    stance = Robot.from_config(cfg.robot, cfg.planner.gait).stance
    offsets, q = stance.offsets, stance.angles
    h = cfg.planner.gait.hip_height
    with open_world(cfg, urdf) as world:
        world.reset([0.2, -0.1], 0.0, q)
        ex = world.execute(*hold(q, 60))  # 1 s
        end = world.measure()
    assert not ex.fell and ex.samples == 60
    assert np.abs(ex.base_pose[:, 2] - h).max() < 0.01
    assert np.abs(ex.base_pose[:, 3:5]).max() < 0.02
    placed = offsets[:, :2] + [0.2, -0.1]
    assert np.abs(end.feet[:, :2] - placed).max() < 0.005
    assert ex.cop_inside.all()
    assert ex.foot_contact.all() and not ex.other_contact.any()
    weight = robot_weight(cfg)
    assert np.abs(ex.normal_force - weight).max() < 0.05 * weight
    np.testing.assert_array_equal(ex.commanded, np.tile(q, (60, 1)))


def test_cop_inside_needs_three_stance_feet(urdf) -> None:
    cfg = config()
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    stance = np.zeros((10, 4), dtype=bool)
    stance[:, [0, 2]] = True  # two feet span no polygon
    with open_world(cfg, urdf) as world:
        world.reset([0.0, 0.0], 0.0, q)
        ex = world.execute(np.tile(q, (10, 1)), stance)
    assert ex.foot_contact.all() and np.isfinite(ex.cop).all()
    assert not ex.cop_inside.any()


def test_reset_places_the_robot_and_measure_agrees_with_the_kinematics(urdf) -> None:
    cfg = config()
    model = RobotModel.from_config(cfg.robot)
    stance = Robot.from_config(cfg.robot, cfg.planner.gait).stance
    offsets, q = stance.offsets, stance.angles
    yaw = 0.7
    with open_world(cfg, urdf) as world:
        m = world.reset([1.0, 2.0], yaw, q, settle_s=0.25)
    assert m.sim_time_s == pytest.approx(0.25)
    assert m.base_pos == pytest.approx([1.0, 2.0, cfg.planner.gait.hip_height], abs=0.003)
    assert m.base_rpy == pytest.approx([0.0, 0.0, yaw], abs=0.01)
    rot = K.rotation_matrix(np.array([0.0, 0.0, yaw]))
    placed = offsets @ rot.T + [1.0, 2.0, cfg.planner.gait.hip_height]
    assert np.abs(m.feet - placed).max() < 0.003
    # The measured foot centres are our FK of the measured joints at the measured base pose.
    fk = K.forward(model, m.joints, np.r_[m.base_pos, m.base_rpy])
    assert np.abs(m.feet - fk).max() < 1e-6
    assert m.joints.shape == m.joint_vel.shape == (12,) and m.feet.shape == (4, 3)
    assert m.base_lin_vel.shape == m.base_ang_vel.shape == (3,)


# --------------------------------------------------------------------------- tracking


def lift_leg1(cfg, urdf):
    """Shift onto legs 2-4, then lift leg 1; returns the execution, final state and stance."""
    targets, stance = shift_then_lift_leg1(cfg)
    with open_world(cfg, urdf) as world:
        world.reset([0.0, 0.0], 0.0, Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles)
        ex = world.execute(targets, stance)
        return ex, world.measure(), stance


def test_a_lifted_leg_tracks_its_joint_targets(urdf) -> None:
    cfg = config("position")
    ex, end, stance = lift_leg1(cfg, urdf)
    assert not ex.fell
    assert np.abs(ex.joints - ex.commanded).max() < 0.02
    assert ex.foot_contact[:10].all()  # all four stand during the shift
    assert not ex.foot_contact[60:, 0].any()  # leg 1 up
    assert ex.foot_contact[:, 1:].all() and not ex.other_contact.any()
    assert end.feet[0, 2] > cfg.robot.foot_radius + 0.03
    # The shift put the CoP inside the triangle of legs 2-4. While leg 1, already marked as
    # swinging, still touches (its lift has just begun), the CoP can graze the 2-4 edge.
    settled = ~(ex.foot_contact[:, 0] & ~stance[:, 0])
    assert settled.sum() > 60 and ex.cop_inside[settled].all()


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_lifted_leg_settles_without_oscillation(urdf, actuator: str) -> None:
    ex, end, _ = lift_leg1(config(actuator), urdf)
    assert not ex.fell and not ex.foot_contact[60:, 0].any()
    assert np.abs(end.joint_vel).max() < 0.05  # rad/s: the explicit PD is inside its limit
    assert np.abs(ex.joints - ex.commanded).max() < 0.08  # pd_torque sags under load


# --------------------------------------------------------------------------- interpolation


def test_interpolate_targets_is_linear_within_each_sample() -> None:
    rng = np.random.default_rng(0)
    previous = rng.normal(size=12)
    targets = rng.normal(size=(5, 12))
    rows = interpolate_targets(previous, targets, 4)
    assert rows.shape == (5, 4, 12)
    np.testing.assert_array_equal(rows[:, -1], targets)  # exact at each sample's end
    starts = np.vstack([previous, targets[:-1]])
    steps = np.diff(np.concatenate([starts[:, None], rows], axis=1), axis=1)  # (5, 4, 12)
    np.testing.assert_allclose(steps, np.broadcast_to(steps[:, :1], steps.shape), atol=1e-12)
    np.testing.assert_allclose(steps[:, 0], (targets - starts) / 4, atol=1e-12)
    with pytest.raises(ValueError, match="steps=0"):
        interpolate_targets(previous, targets, 0)


def test_execute_commands_the_interpolated_targets_every_physics_step(urdf) -> None:
    cfg = config()
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    steps = round(cfg.sim.physics_hz / cfg.planner.gait.control_rate_hz)
    with open_world(cfg, urdf) as world:
        world.reset([0.0, 0.0], 0.0, q)
        sent: list[list[float]] = []
        original = world._command

        def record(row: list[float]) -> None:
            sent.append(list(row))
            original(row)

        world._command = record  # the per-physics-step motor call
        first = q + np.outer([0.02, 0.05, 0.03], np.tile([0.0, 1.0, -1.0], 4))
        world.execute(first, np.ones((3, 4), dtype=bool))
        second = np.tile(q, (2, 1))
        world.execute(second, np.ones((2, 4), dtype=bool))
    rows = np.array(sent).reshape(5, steps, 12)
    starts = np.vstack([q, first, second[:-1]])
    ends = np.vstack([first, second])
    frac = np.arange(1, steps + 1) / steps
    expected = starts[:, None] + frac[None, :, None] * (ends - starts)[:, None]
    np.testing.assert_allclose(rows, expected, atol=1e-12)  # ramps, also across executions
    np.testing.assert_array_equal(rows[:, -1], ends)


# --------------------------------------------------------------------------- falls


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_folding_all_legs_is_a_fall_by_height(urdf, actuator: str) -> None:
    cfg = config(actuator)
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    targets = np.tile(q, (60, 1))
    femurs = [joint_index(leg, 2) for leg in range(1, 5)]
    targets[:30, femurs] += np.linspace(0.0, 1.0, 30)[:, None] * (-1.4 - q[femurs])
    targets[30:, femurs] = -1.4  # femurs up: the body sinks to the ground
    with open_world(cfg, urdf) as world:
        world.reset([0.0, 0.0], 0.0, q)
        ex = world.execute(targets, np.ones((60, 4), dtype=bool), 0.6, 0.05)
    assert ex.fell and 0 < ex.samples < 60
    assert "height" in ex.fall_reason and "\n" not in ex.fall_reason
    assert ex.base_pose[-1, 2] < 0.05 <= ex.base_pose[:-1, 2].min()
    for f in dataclasses.fields(Execution):
        value = getattr(ex, f.name)
        if isinstance(value, np.ndarray):
            assert len(value) == ex.samples, f.name


def test_a_big_roll_is_a_fall_at_the_first_sample(urdf) -> None:
    cfg = config()
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    with open_world(cfg, urdf) as world:
        world.reset([0.0, 0.0], 0.0, q)
        quat = pb.getQuaternionFromEuler([1.0, 0.0, 0.0])
        pb.resetBasePositionAndOrientation(
            world.robot, [0.0, 0.0, 0.3], quat, physicsClientId=world.client
        )
        ex = world.execute(*hold(q, 30), fall_angle=0.6, fall_height=0.05)
    assert ex.fell and ex.samples == 1 and ex.base_pose.shape == (1, 6)
    assert ex.fall_reason.startswith("roll +")


def test_no_fall_gives_no_reason(urdf) -> None:
    cfg = config()
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    with open_world(cfg, urdf) as world:
        world.reset([0.0, 0.0], 0.0, q, settle_s=0.1)
        ex = world.execute(*hold(q, 5))
    assert not ex.fell and ex.fall_reason is None and ex.samples == 5
    assert ex.physics_wall_s > 0


# --------------------------------------------------------------------------- determinism


@pytest.mark.parametrize("actuator", ACTUATORS)
def test_two_fresh_worlds_give_identical_executions(urdf, actuator: str) -> None:
    cfg = config(actuator)
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    targets, stance = shift_then_lift_leg1(cfg)
    runs = []
    for _ in range(2):
        with open_world(cfg, urdf) as world:
            world.reset([0.1, 0.1], 0.3, q)
            runs.append((world.execute(targets, stance), world.measure()))
    (a, ma), (b, mb) = runs
    for f in dataclasses.fields(Execution):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "physics_wall_s":
            continue
        if isinstance(x, np.ndarray):
            assert np.array_equal(x, y, equal_nan=True), f.name
        else:
            assert x == y, f.name
    assert np.array_equal(ma.feet, mb.feet) and np.array_equal(ma.joint_vel, mb.joint_vel)


# --------------------------------------------------------------------------- input checks


def test_rates_that_do_not_divide_are_refused() -> None:
    # The config refuses them at compose time, and the world's own check says the same.
    with pytest.raises(ConfigError, match=r"^sim.physics_hz=250: expected a whole multiple") as err:
        compose(["sim.physics_hz=250"])
    assert "planner.gait.control_rate_hz=60" in str(err.value) and "\n" not in str(err.value)
    with pytest.raises(ValueError, match=r"^sim.physics_hz=250 / planner.gait.control_rate_hz=60"):
        steps_per_sample(250, 60)
    assert steps_per_sample(240, 60) == 4


def test_bad_execute_inputs_are_refused(urdf) -> None:
    cfg = config()
    q = Robot.from_config(cfg.robot, cfg.planner.gait).stance.angles
    with open_world(cfg, urdf) as world:
        with pytest.raises(RuntimeError, match="before reset"):
            world.execute(np.tile(q, (3, 1)), np.ones((3, 4), dtype=bool))
        world.reset([0.0, 0.0], 0.0, q, settle_s=0.0)
        with pytest.raises(ValueError, match=r"targets has shape \(3, 11\)"):
            world.execute(np.zeros((3, 11)), np.ones((3, 4), dtype=bool))
        with pytest.raises(ValueError, match=r"stance has shape \(2, 4\)"):
            world.execute(np.tile(q, (3, 1)), np.ones((2, 4), dtype=bool))
        with pytest.raises(ValueError, match="dtype int"):
            world.execute(np.tile(q, (3, 1)), np.ones((3, 4), dtype=int))
        with pytest.raises(ValueError, match="joint_angles"):
            world.reset([0.0, 0.0], 0.0, q[:6])


def test_gui_without_a_display_falls_back_to_direct(urdf, monkeypatch, caplog) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    with caplog.at_level("WARNING", logger="paperrepro.sim.world"):
        with open_world(config(), urdf, gui=True) as world:
            assert pb.getConnectionInfo(world.client)["connectionMethod"] == pb.DIRECT
    assert any("DISPLAY is not set" in r.getMessage() for r in caplog.records)
