"""The PyBullet world: a plane, the robot, its actuators, and execution of joint targets.

:class:`World` owns one PyBullet client (DIRECT, or GUI when asked and a display exists).
Joint targets arrive at the planner's control rate (``planner.gait.control_rate_hz``) as
arrays ``(n, 12)`` in joint-index order j = 3 (leg - 1) + (k - 1); the physics runs at
``sim.physics_hz``, an integer multiple of it. Within each control sample the target moves
linearly from the previous sample's target to the new one over that sample's physics steps
(:func:`interpolate_targets`), so the motors never see a step change per sample.

Two actuator models (``sim.actuator``):

- ``position``: PyBullet's position motors with ``sim.position_gain`` and ``sim.velocity_gain``,
  their torque limited to each joint's ``effort``;
- ``pd_torque``: the default velocity motors switched off and, every physics step, the torque
  ``tau = KP (q* - q) - KD qdot`` clipped to +-effort (:data:`KP`, :data:`KD`).

Units: m, rad, s, N, N m. Base pose is the body frame (the body's centre of mass) as
(x, y, z, roll, pitch, yaw) with the rotation Rz(yaw) Ry(pitch) Rx(roll), as in
:mod:`paperrepro.robot.kinematics`. Foot points are the centres of the foot spheres.
Nothing here is random: the same calls in a fresh world give bit-identical results.
"""

from __future__ import annotations

import logging
import math
import os
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pybullet_data
from numpy.typing import ArrayLike

from paperrepro.config import SimConfig, steps_per_sample_ratio
from paperrepro.planning.zmp import DegeneratePolygonError, support_polygon
from paperrepro.robot.model import JOINT_NAMES, N_JOINTS, N_LEGS
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import foot_link_name


def _quiet_import_pybullet():
    """``import pybullet`` without its build-time banner on stderr, so that a command's error
    stays one line (the banner is printed by the C library, past ``sys.stderr``)."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


pb = _quiet_import_pybullet()
log = logging.getLogger(__name__)

# Gains of the ``pd_torque`` actuator, the same for all twelve joints.
# Load: a stance leg carries 3.8 kg * 9.81 m/s^2 / 4 = 9.3 N, 1-2 N m at its femur and knee
# at the nominal stance, so KP sets the static sag: about 2.5 mm of body height at KP = 40
# N m/rad (6 mm at 20, 1.7 mm at 60), and about 0.04 rad of joint error on three legs.
# Stability: the torque is explicit, applied once per physics step of dt = 1/240 s, and the
# stiffest mode of a leg is light: the largest eigenvalue lambda of the leg's block of the
# inverse joint-space mass matrix is about 1200-1600 /(kg m^2) for knee angles j3 of 1.5-2.7
# rad (a swing leg, body held by the others; more for straighter knees). Semi-implicit Euler
# is stable while dt^2 KP lambda + 2 dt KD lambda < 4. KD = 0.8 N m s/rad (critical damping
# of the tibia alone) breaks this by far: the lifted leg oscillates at tens of rad/s. With
# KP = 40 and KD = 0.1 the sum is 2.5 at lambda = 1600 (stable down to j3 of about 1 rad);
# a held stance and a lifted leg then settle without oscillation (scan of KP 20-80 and KD
# 0.05-0.3 against tests/sim/test_world.py's hold and lift); KD = 0.3 was unstable.
KP = 40.0  # N m/rad
KD = 0.1  # N m s/rad

# A link "touches" the ground when its closest distance to the plane is at most this (m).
# Bullet's contact points come and go with separations of a few hundredths of a millimetre
# (a lightly loaded stance foot lifts off for single physics steps), and it also keeps points
# with a small positive distance and no force; a distance test is the stable reading.
CONTACT_TOLERANCE = 1e-3


def _readonly(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Measurement:
    """The robot's state at one instant (world frame; m, rad, m/s, rad/s, s)."""

    base_pos: np.ndarray  # (3,) body-frame origin (the body's centre of mass)
    base_rpy: np.ndarray  # (3,) roll, pitch, yaw
    base_lin_vel: np.ndarray  # (3,)
    base_ang_vel: np.ndarray  # (3,) world-frame angular velocity
    joints: np.ndarray  # (12,) joint angles in joint-index order
    joint_vel: np.ndarray  # (12,)
    feet: np.ndarray  # (4, 3) foot-sphere centres
    sim_time_s: float  # simulated time since the world was created, settling included


@dataclass(frozen=True, eq=False)
class Execution:
    """What :meth:`World.execute` recorded, one row per executed control sample.

    The rows are taken at the end of each sample, after its last physics step: contact forces
    (``cop``, ``normal_force``) are that one step's, not averages over the sample. A link
    touches the ground within :data:`CONTACT_TOLERANCE`. On a fall the arrays stop at the
    sample that detected it (that sample included).
    """

    base_pose: np.ndarray  # (n, 6) x, y, z (m), roll, pitch, yaw (rad)
    joints: np.ndarray  # (n, 12) measured joint angles (rad)
    commanded: np.ndarray  # (n, 12) the sample's target, reached by the end of the sample (rad)
    cop: np.ndarray  # (n, 2) centre of pressure on the ground (m); NaN without contact
    normal_force: np.ndarray  # (n,) total normal force robot-ground (N)
    foot_contact: np.ndarray  # (n, 4) bool: foot touches the ground
    other_contact: np.ndarray  # (n,) bool: a link other than a foot touches the ground
    cop_inside: np.ndarray  # (n,) bool: CoP inside the support polygon of the stance feet
    fell: bool
    fall_reason: str | None  # one line naming the quantity and its value, None if not fell
    physics_wall_s: float  # wall time inside stepSimulation and the motor calls (s)
    samples: int  # control samples executed (= n)


def interpolate_targets(previous: np.ndarray, targets: np.ndarray, steps: int) -> np.ndarray:
    """Per-physics-step joint targets ``(n, steps, 12)`` for control-sample targets ``(n, 12)``.

    Step s = 1..steps of sample i commands ``a + (s / steps) (targets[i] - a)``, where ``a`` is
    ``targets[i - 1]`` (``previous`` for i = 0): the target moves linearly across each sample
    and equals ``targets[i]`` exactly at its last step. Angles in rad.
    """
    previous = np.asarray(previous, dtype=float)
    targets = np.asarray(targets, dtype=float)
    if targets.ndim != 2 or previous.shape != targets.shape[1:]:
        raise ValueError(
            f"previous {previous.shape} and targets {targets.shape}: expected (m,) and (n, m)"
        )
    if not (isinstance(steps, int | np.integer) and steps >= 1):
        raise ValueError(f"steps={steps!r}: expected an integer >= 1")
    starts = np.concatenate([previous[None], targets[:-1]], axis=0)
    fraction = np.arange(1, steps + 1, dtype=float) / steps
    out = starts[:, None, :] + fraction[None, :, None] * (targets - starts)[:, None, :]
    out[:, -1] = targets
    return out


def steps_per_sample(physics: float, control: float) -> int:
    """Physics steps per control sample (rates in Hz); ValueError unless they divide exactly
    (the config's own rule, :func:`paperrepro.config.steps_per_sample_ratio`)."""
    steps = steps_per_sample_ratio(physics, control)
    if steps is None:
        raise ValueError(
            f"sim.physics_hz={physics:g} / planner.gait.control_rate_hz={control:g} = "
            f"{physics / control:.6g}: expected a whole number of physics steps per control sample"
        )
    return steps


def _vector(value: ArrayLike, shape: tuple[int, ...], what: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} has shape {a.shape}: expected finite values of shape {shape}")
    return a


class World:
    """One PyBullet client with a ground plane and the robot (use as a context manager).

    ``World(sim, robot, urdf_path, control_rate_hz, gui=False)``: the ``sim`` settings, the
    robot, its URDF (:func:`paperrepro.robot.urdf.write_urdf`) and the rate of the control
    samples that :meth:`execute` takes (Hz). Raises ValueError when ``sim.physics_hz`` is not
    an integer multiple of ``control_rate_hz``.
    """

    def __init__(
        self,
        sim: SimConfig,
        robot: Robot,
        urdf_path: str | os.PathLike[str],
        control_rate_hz: float,
        gui: bool = False,
    ):
        self.sim = sim
        self.robot_spec = robot
        # Before connecting: nothing to leak.
        self.steps_per_sample = steps_per_sample(sim.physics_hz, control_rate_hz)
        path = Path(urdf_path)
        if not path.is_file():
            raise FileNotFoundError(f"robot URDF {path} does not exist: expected a URDF file")
        self.dt = 1.0 / sim.physics_hz
        self.model = robot.model
        mode = pb.DIRECT
        if gui:
            if os.environ.get("DISPLAY"):
                mode = pb.GUI
            else:
                log.warning("World: gui=True but DISPLAY is not set; using DIRECT")
        self.client = pb.connect(mode)
        if self.client < 0:
            raise RuntimeError("could not connect to PyBullet")
        try:
            self._setup(path)
        except BaseException:
            self.close()
            raise

    def _setup(self, path: Path) -> None:
        sim, c = self.sim, self.client
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(
            deterministicOverlappingPairs=1,
            numSolverIterations=sim.solver_iterations,
            frictionERP=sim.friction_erp,
            physicsClientId=c,
        )
        pb.setGravity(0.0, 0.0, -sim.gravity, physicsClientId=c)
        pb.setTimeStep(self.dt, physicsClientId=c)
        plane_path = os.path.join(pybullet_data.getDataPath(), "plane.urdf")
        self.plane = pb.loadURDF(plane_path, physicsClientId=c)
        pb.changeDynamics(self.plane, -1, lateralFriction=1.0, physicsClientId=c)
        self.robot = pb.loadURDF(str(path), useFixedBase=False, physicsClientId=c)

        by_joint: dict[str, int] = {}
        by_link: dict[str, int] = {}
        for j in range(pb.getNumJoints(self.robot, physicsClientId=c)):
            info = pb.getJointInfo(self.robot, j, physicsClientId=c)
            by_joint[info[1].decode()] = j
            by_link[info[12].decode()] = j  # link index = index of its parent joint
        missing = [n for n in JOINT_NAMES if n not in by_joint]
        missing += [
            foot_link_name(leg) for leg in range(N_LEGS) if foot_link_name(leg) not in by_link
        ]
        if missing:
            raise ValueError(f"URDF {path} lacks {missing}: expected the generated robot URDF")
        self.joint_indices = [by_joint[n] for n in JOINT_NAMES]
        self.foot_links = [by_link[foot_link_name(leg)] for leg in range(N_LEGS)]
        self._foot_slot = {link: leg for leg, link in enumerate(self.foot_links)}
        anchor = 1 if sim.friction_anchor else 0
        for link in self.foot_links:
            pb.changeDynamics(self.robot, link, frictionAnchor=anchor, physicsClientId=c)

        self.effort = np.tile([j.effort for j in self.robot_spec.config.joints], N_LEGS)
        self._effort_list = self.effort.tolist()
        self._kp_list = [sim.position_gain] * N_JOINTS
        self._kd_list = [sim.velocity_gain] * N_JOINTS
        self.actuator = sim.actuator
        if self.actuator == "pd_torque":
            pb.setJointMotorControlArray(
                self.robot,
                self.joint_indices,
                pb.VELOCITY_CONTROL,
                forces=[0.0] * N_JOINTS,
                physicsClientId=c,
            )
            self._command = self._command_pd
        else:
            self._command = self._command_position
        self._target = np.zeros(N_JOINTS)
        self._placed = False  # reset() has put the robot on its feet
        self._steps = 0  # physics steps since creation: the simulated clock

    # ------------------------------------------------------------------ actuators

    def _command_position(self, target: list[float]) -> None:
        """Position motors towards ``target`` (12 floats, rad) for the next physics step."""
        pb.setJointMotorControlArray(
            self.robot,
            self.joint_indices,
            pb.POSITION_CONTROL,
            targetPositions=target,
            forces=self._effort_list,
            positionGains=self._kp_list,
            velocityGains=self._kd_list,
            physicsClientId=self.client,
        )

    def _command_pd(self, target: list[float]) -> None:
        """PD torques towards ``target`` (12 floats, rad) for the next physics step."""
        states = pb.getJointStates(self.robot, self.joint_indices, physicsClientId=self.client)
        q = np.fromiter((s[0] for s in states), float, N_JOINTS)
        qd = np.fromiter((s[1] for s in states), float, N_JOINTS)
        tau = np.clip(KP * (np.asarray(target) - q) - KD * qd, -self.effort, self.effort)
        pb.setJointMotorControlArray(
            self.robot,
            self.joint_indices,
            pb.TORQUE_CONTROL,
            forces=tau.tolist(),
            physicsClientId=self.client,
        )

    def _run(self, rows: list[list[float]]) -> float:
        """Command and step once per row; returns the wall time spent (s)."""
        step, client, command = pb.stepSimulation, self.client, self._command
        start = time.perf_counter()
        for row in rows:
            command(row)
            step(physicsClientId=client)
        elapsed = time.perf_counter() - start
        self._steps += len(rows)
        return elapsed

    # ------------------------------------------------------------------ public

    @property
    def sim_time_s(self) -> float:
        """Simulated time since the world was created (s)."""
        return self._steps * self.dt

    @property
    def target(self) -> np.ndarray:
        """The last joint target commanded (rad), where the next execution starts from."""
        return self._target.copy()

    def reset(
        self, base_xy: ArrayLike, yaw: float, joint_angles: ArrayLike, settle_s: float = 0.5
    ) -> Measurement:
        """Place the robot and let it settle; returns the measurement after settling.

        The base goes to (x, y, planner.gait.hip_height) m with roll = pitch = 0 and the given
        yaw (rad), at rest; the joints to ``joint_angles (12,)`` (rad), which are then held
        for ``settle_s`` (s) of simulated time.
        """
        xy = _vector(base_xy, (2,), "base_xy")
        q = _vector(joint_angles, (N_JOINTS,), "joint_angles")
        if not (math.isfinite(yaw) and math.isfinite(settle_s) and settle_s >= 0):
            raise ValueError(f"yaw={yaw}, settle_s={settle_s}: expected finite, settle_s >= 0")
        c = self.client
        position = [float(xy[0]), float(xy[1]), self.robot_spec.stance.body_height]
        orientation = pb.getQuaternionFromEuler([0.0, 0.0, float(yaw)])
        pb.resetBasePositionAndOrientation(self.robot, position, orientation, physicsClientId=c)
        pb.resetBaseVelocity(self.robot, [0.0] * 3, [0.0] * 3, physicsClientId=c)
        for index, angle in zip(self.joint_indices, q.tolist(), strict=True):
            pb.resetJointState(self.robot, index, angle, targetVelocity=0.0, physicsClientId=c)
        self._target = q.copy()
        self._placed = True
        steps = round(settle_s * self.sim.physics_hz)
        self._run([q.tolist()] * steps)
        return self.measure()

    def measure(self) -> Measurement:
        """The robot's current state (see :class:`Measurement`)."""
        c = self.client
        pos, quat = pb.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        lin, ang = pb.getBaseVelocity(self.robot, physicsClientId=c)
        states = pb.getJointStates(self.robot, self.joint_indices, physicsClientId=c)
        links = pb.getLinkStates(
            self.robot, self.foot_links, computeForwardKinematics=True, physicsClientId=c
        )
        return Measurement(
            base_pos=_readonly(np.array(pos, dtype=float)),
            base_rpy=_readonly(np.array(pb.getEulerFromQuaternion(quat), dtype=float)),
            base_lin_vel=_readonly(np.array(lin, dtype=float)),
            base_ang_vel=_readonly(np.array(ang, dtype=float)),
            joints=_readonly(np.array([s[0] for s in states], dtype=float)),
            joint_vel=_readonly(np.array([s[1] for s in states], dtype=float)),
            feet=_readonly(np.array([s[4] for s in links], dtype=float)),
            sim_time_s=self.sim_time_s,
        )

    def _base_pose(self) -> np.ndarray:
        pos, quat = pb.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        return np.array([*pos, *pb.getEulerFromQuaternion(quat)], dtype=float)

    def _pressure(self) -> tuple[float, float, float]:
        """Total normal force (N) and its moments about the world z axis' x and y (N m)."""
        points = pb.getContactPoints(
            bodyA=self.robot, bodyB=self.plane, physicsClientId=self.client
        )
        total = moment_x = moment_y = 0.0
        for point in points:
            force = point[9]
            total += force
            moment_x += force * point[6][0]
            moment_y += force * point[6][1]
        return total, moment_x, moment_y

    def _touching(self) -> tuple[np.ndarray, bool]:
        """Feet within CONTACT_TOLERANCE of the ground (4,), and whether any other link is."""
        near = pb.getClosestPoints(
            bodyA=self.robot,
            bodyB=self.plane,
            distance=CONTACT_TOLERANCE,
            physicsClientId=self.client,
        )
        feet = np.zeros(N_LEGS, dtype=bool)
        other = False
        for point in near:
            leg = self._foot_slot.get(point[3])
            if leg is None:
                other = True
            else:
                feet[leg] = True
        return feet, other

    def _feet_xy(self) -> np.ndarray:
        links = pb.getLinkStates(
            self.robot, self.foot_links, computeForwardKinematics=True, physicsClientId=self.client
        )
        return np.array([s[4][:2] for s in links], dtype=float)

    def execute(
        self,
        targets: np.ndarray,
        stance: np.ndarray,
        fall_angle: float = math.inf,
        fall_height: float = -math.inf,
    ) -> Execution:
        """Execute joint targets ``(n, 12)`` (rad), one row per control sample.

        ``stance (n, 4)`` (bool) marks the feet meant to support the body in each sample (for
        ``cop_inside``). The run stops after the first sample that ends with |roll| or |pitch|
        above ``fall_angle`` (rad) or the base below ``fall_height`` (m) (Algorithm 1's
        ``eval.fall_angle`` and ``eval.fall_height``, from the walk loop; by default none).
        """
        if not self._placed:
            raise RuntimeError("execute() before reset(): expected reset() to place the robot")
        targets = np.asarray(targets, dtype=float)
        if targets.ndim != 2 or targets.shape[1] != N_JOINTS or targets.shape[0] < 1:
            raise ValueError(f"targets has shape {targets.shape}: expected (n, 12) with n >= 1")
        if not np.all(np.isfinite(targets)):
            raise ValueError("targets contain NaN or infinite values: expected finite angles")
        stance = np.asarray(stance)
        if stance.shape != (len(targets), N_LEGS) or stance.dtype != bool:
            raise ValueError(
                f"stance has shape {stance.shape} and dtype {stance.dtype}: expected booleans "
                f"of shape ({len(targets)}, 4)"
            )
        fall_angle, fall_height = float(fall_angle), float(fall_height)

        n = len(targets)
        rows = interpolate_targets(self._target, targets, self.steps_per_sample)
        pose = np.empty((n, 6))
        joints = np.empty((n, N_JOINTS))
        cop = np.empty((n, 2))
        normal = np.empty(n)
        foot_contact = np.empty((n, N_LEGS), dtype=bool)
        other_contact = np.empty(n, dtype=bool)
        inside = np.empty(n, dtype=bool)
        wall = 0.0
        fall_reason = None
        done = 0
        command, step, client = self._command, pb.stepSimulation, self.client
        for i in range(n):
            # The CoP of a sample is that of the ground's impulse over the sample: normal
            # forces and their moments summed over its physics steps. One step's contact
            # forces alone swing by tens of percent as the constraint solver shares the load.
            impulse = np.zeros(3)
            for row in rows[i].tolist():
                start = time.perf_counter()
                command(row)
                step(physicsClientId=client)
                wall += time.perf_counter() - start
                impulse += self._pressure()
            self._steps += self.steps_per_sample
            self._target = targets[i].copy()
            done = i + 1
            states = pb.getJointStates(self.robot, self.joint_indices, physicsClientId=client)
            joints[i] = [s[0] for s in states]
            pose[i] = self._base_pose()
            total = impulse[0]
            cop[i] = impulse[1:] / total if total > 0 else np.nan
            normal[i] = total / self.steps_per_sample
            foot_contact[i], other_contact[i] = self._touching()
            inside[i] = self._cop_inside(cop[i], stance[i])
            fall_reason = self._fall(pose[i], fall_angle, fall_height, i)
            if fall_reason is not None:
                break
        cut = slice(0, done)
        return Execution(
            base_pose=_readonly(pose[cut].copy()),
            joints=_readonly(joints[cut].copy()),
            commanded=_readonly(targets[cut].copy()),
            cop=_readonly(cop[cut].copy()),
            normal_force=_readonly(normal[cut].copy()),
            foot_contact=_readonly(foot_contact[cut].copy()),
            other_contact=_readonly(other_contact[cut].copy()),
            cop_inside=_readonly(inside[cut].copy()),
            fell=fall_reason is not None,
            fall_reason=fall_reason,
            physics_wall_s=wall,
            samples=done,
        )

    def _cop_inside(self, cop: np.ndarray, stance: np.ndarray) -> bool:
        if stance.sum() < 3 or not np.all(np.isfinite(cop)):
            return False
        try:
            polygon = support_polygon(self._feet_xy()[stance])
        except DegeneratePolygonError:
            return False
        return polygon.contains(cop)

    def _fall(self, pose: np.ndarray, fall_angle: float, fall_height: float, i: int):
        when = f"at sample {i} (t = {self.sim_time_s:.3f} s)"
        for name, value in (("roll", pose[3]), ("pitch", pose[4])):
            if abs(value) > fall_angle:
                return f"{name} {value:+.3f} rad beyond fall_angle {fall_angle:.3f} rad {when}"
        if pose[2] < fall_height:
            return f"base height {pose[2]:.4f} m below fall_height {fall_height:.4f} m {when}"
        return None

    def close(self) -> None:
        """Disconnect the PyBullet client (safe to call twice)."""
        if getattr(self, "client", -1) >= 0:
            try:
                pb.disconnect(physicsClientId=self.client)
            finally:
                self.client = -1

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


__all__ = [
    "KD",
    "KP",
    "Execution",
    "Measurement",
    "World",
    "interpolate_targets",
    "steps_per_sample",
]
