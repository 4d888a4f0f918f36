"""The conventional method (CM): plan one crawl cycle from the measured state to the goal.

Algorithm 1 of the paper, per cycle: footsteps are predefined from the pose S and the goal G
(:mod:`paperrepro.planning.gait`), the COM trajectory is optimised (the footstep MIQP of
:mod:`paperrepro.planning.miqp` over quintic-spline QPs with ZMP constraints,
:mod:`paperrepro.planning.com_qp`), and IK turns it into joint targets, 60 samples per
iteration and four iterations per cycle. Each candidate's QP is a
:class:`~paperrepro.planning.com_qp.ComQp` handed to the planner's solve function
(:func:`paperrepro.planning.com_solve.solve_com` unless another is given).

The cycle's COM spline has two segments per iteration: the four-leg shift (support
quadrilateral) and the swing (support triangle of the three other feet). It starts from the
measured state. With ``planner.gait.cycle_end = canonical`` the last leg step ends with a
closing four-leg shift of ``closing_samples`` (taken from its swing; the cycle stays 240
samples), and the COM comes to rest at the nominal stance's COM about the new stance centre:
every cycle then ends, and the next one starts, in the same state relative to its stance, so
that a cycle's targets depend on (S, G) alone. With ``free`` the COM ends at rest anywhere the
last triangle allows (the stance centre lies on that triangle's edge, too near to be reached
with the ZMP margin), and the next cycle starts off centre. The spline is the whole
robot's centre of mass (body and legs, at its nominal height): the body trajectory is then
solved for, sample by sample, so that body and legs together put the COM on the spline. The
legs are a fifth of the mass, and ignoring them (treating the body origin as the COM) moves
the real ZMP by about as much as the margin.
The leg order is the crawl's lateral sequence relative to the walking direction
(``planner.gait.leg_order = heading``), or that of heading 0 for every heading (``fixed``).
The footholds are aimed from the measured stance centre (mean of the feet less the nominal
offsets), not from the base: the base follows the centre only up to tracking error, and under
``free`` it rests off centre in the last support triangle.

Discrete choices per cycle (one-hot binaries of the MIQP): the stride, a fraction of
``min(stride_max, distance left)``, and the shift-phase length. Objective: the COM's
acceleration cost (Eq. 11) plus ``progress_weight * |G - centre_after|``, the distance the
stance centre will still have to go after the cycle. That progress term is known before the QP
is solved and the acceleration cost is non-negative, so it is the lower bound that prunes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from paperrepro.config import PlannerConfig
from paperrepro.paper import SAMPLES_PER_ITERATION
from paperrepro.planning import com_qp, com_solve, com_structure, gait, miqp
from paperrepro.planning.quintic import evaluate
from paperrepro.planning.zmp import DegeneratePolygonError, support_polygon, zmp_at_height
from paperrepro.robot import kinematics
from paperrepro.robot.model import N_LEGS
from paperrepro.robot.stance import Robot

ITERATIONS_PER_CYCLE = N_LEGS

#: A COM QP solve function: one candidate's problem to its solution; raises
#: :class:`~paperrepro.planning.com_qp.ComQpInfeasible` or
#: :class:`~paperrepro.planning.com_qp.ComQpSolverError` when there is none.
SolveCom = Callable[[com_qp.ComQp], com_qp.ComSolution]


class PlanningError(RuntimeError):
    """No feasible cycle: the message names the cycle's choices and the failing constraint."""


@dataclass(frozen=True)
class Candidate:
    """One discrete assignment: stride (m of stance-centre travel) and shift samples."""

    stride: float
    shift: int


@dataclass(frozen=True, eq=False)
class CyclePlan:
    """One planned cycle; arrays hold one row per control sample (end of the sample)."""

    joint_targets: np.ndarray  # (240, 12) rad
    com: np.ndarray  # (240, 3) planned centre of mass of the whole robot (m)
    base: np.ndarray  # (240, 3) planned body origin (m)
    zmp: np.ndarray  # (240, 2) planned ZMP (m)
    feet: np.ndarray  # (240, 4, 3) planned foot centres (m)
    stance: np.ndarray  # (240, 4) bool: the foot bears weight during the sample
    order: tuple[int, ...]  # legs (0-based) in swing order
    candidate: Candidate
    certificate: miqp.Certificate
    com_solution: com_qp.ComSolution
    centre: np.ndarray  # (2,) measured stance centre at the cycle's start
    direction: np.ndarray  # (2,) unit walking direction
    plan_s: float  # wall time of the whole plan (MIQP and IK)
    qp_s: float  # wall time inside the QP solves
    ik_s: float  # wall time of the IK

    @property
    def iterations(self) -> int:
        return ITERATIONS_PER_CYCLE


class CrawlPlanner:
    """Plans cycles for one configuration; what does not change between cycles is built once.

    ``cfg`` the planner's settings, ``robot`` the robot, ``gravity`` in m/s^2; ``solve``
    solves one candidate's COM QP (default :func:`~paperrepro.planning.com_solve.solve_com`,
    PIQP on the cached sparse structure).
    """

    def __init__(
        self,
        cfg: PlannerConfig,
        robot: Robot,
        gravity: float,
        *,
        solve: SolveCom = com_solve.solve_com,
    ):
        self.cfg = cfg
        self.gravity = gravity
        self.model = robot.model
        self.stance = robot.stance
        g = cfg.gait
        self.dt = 1.0 / g.control_rate_hz
        self.per_step = SAMPLES_PER_ITERATION
        self.samples = ITERATIONS_PER_CYCLE * self.per_step
        nominal = np.array([0.0, 0.0, g.hip_height, 0.0, 0.0, 0.0])
        com = kinematics.centre_of_mass(self.model, self.stance.angles, nominal)
        self.com_height = float(com[2])  # the legs hang below the hips
        # Level body at the stance centre, nominal stance: the canonical COM about the centre.
        self.com_offset = com[:2] - nominal[:2]
        self.closing = g.closing_samples if g.cycle_end == "canonical" else 0
        # One order for every heading keeps the targets continuous in the heading.
        forward = np.array([1.0, 0.0])
        fixed = g.leg_order == "fixed"
        self.fixed_order = gait.crawl_order(forward, self.model.hips[:, :2]) if fixed else None
        self.structures = {
            shift: com_structure.com_qp_structure(
                self._durations(shift),
                cfg.qp.zmp_samples_per_segment,
                com_height_m=self.com_height,
                gravity=gravity,
            )
            for shift in cfg.miqp.shift_samples
        }
        self.solve = solve

    def _durations(self, shift: int) -> tuple[float, ...]:
        """Segment durations (s): shift and swing per leg step, then the closing shift if any."""
        steps = (shift * self.dt, (self.per_step - shift) * self.dt) * ITERATIONS_PER_CYCLE
        if not self.closing:
            return steps
        last_swing = (self.per_step - shift - self.closing) * self.dt
        return (*steps[:-1], last_swing, self.closing * self.dt)

    def _swing_samples(self, shift: int, k: int) -> int:
        """Samples of iteration ``k``'s swing (the last one gives up the closing shift)."""
        closing = self.closing if k == ITERATIONS_PER_CYCLE - 1 else 0
        return self.per_step - shift - closing

    def stance_centre(self, feet: np.ndarray) -> np.ndarray:
        """Where the body origin would be were the measured feet ``(4, 3)`` nominal (m)."""
        return self.stance.centre(feet)

    def candidates(self, distance: float) -> list[Candidate]:
        m = self.cfg.miqp
        longest = min(self.cfg.gait.stride_max, distance)
        return [Candidate(f * longest, n) for f in m.stride_fractions for n in m.shift_samples]

    def plan_cycle(
        self,
        base_pose: np.ndarray,
        joints: np.ndarray,
        base_vel: np.ndarray,
        feet: np.ndarray,
        goal: np.ndarray,
        prune: bool = True,
    ) -> CyclePlan:
        """Plan one cycle from the measured state: base pose ``(6,)`` (m, rad), joint angles
        ``(12,)``, base velocity ``(3,)`` (m/s) and foot centres ``(4, 3)`` (m).

        ``prune=False`` solves every discrete assignment (brute force, for checking).
        """
        t0 = time.perf_counter()
        com_now = kinematics.centre_of_mass(self.model, joints, base_pose)
        feet = np.array(feet, dtype=float)
        feet[:, 2] = self.stance.foot_height  # stance feet stand on the ground
        centre = self.stance_centre(feet)
        to_goal = np.asarray(goal, dtype=float) - centre
        distance = float(np.hypot(*to_goal))
        if distance < 1e-6:
            raise PlanningError(f"goal {list(goal)} is at the stance centre: nothing to plan")
        direction = to_goal / distance
        order = self.fixed_order or gait.crawl_order(direction, self.model.hips[:, :2])
        start = np.column_stack([com_now[:2], np.asarray(base_vel)[:2], np.zeros(2)])
        weight = self.cfg.miqp.progress_weight
        margin = self.cfg.qp.zmp_margin
        labels = [
            f"iteration {k + 1} {phase} (leg {order[k] + 1} swings)"
            for k in range(ITERATIONS_PER_CYCLE)
            for phase in ("shift", "swing")
        ]
        if self.closing:
            labels.append(f"iteration {ITERATIONS_PER_CYCLE} closing shift")

        def end_state(c: Candidate) -> np.ndarray:
            if not self.closing:  # at rest, anywhere the last triangle allows
                return np.column_stack([np.full(2, np.nan), np.zeros(2), np.zeros(2)])
            rest = centre + c.stride * direction + self.com_offset
            return np.column_stack([rest, np.zeros(2), np.zeros(2)])

        qp_time = [0.0]

        def footholds(c: Candidate) -> np.ndarray:
            target = centre + c.stride * direction + self.stance.offsets[:, :2]
            return np.column_stack([target, np.full(N_LEGS, self.stance.foot_height)])

        def progress(c: Candidate) -> float:
            return weight * float(np.hypot(*(to_goal - c.stride * direction)))

        def solve(c: Candidate):
            what = f"stride {c.stride:.3f} m, shift {c.shift}"
            targets = footholds(c)
            now = feet.copy()
            halfplanes = []
            try:
                for leg in order:
                    halfplanes.append(support_polygon(now[:, :2]).halfplanes)
                    others = [i for i in range(N_LEGS) if i != leg]
                    halfplanes.append(support_polygon(now[others, :2]).halfplanes)
                    now[leg] = targets[leg]
                if self.closing:
                    halfplanes.append(support_polygon(now[:, :2]).halfplanes)
            except DegeneratePolygonError as exc:
                raise miqp.Infeasible(f"{what}: {exc}") from None
            t = time.perf_counter()
            try:
                structure = self.structures[c.shift]
                qp = com_qp.ComQp(structure, halfplanes, start, end_state(c), margin, labels)
                solution = self.solve(qp)
            except com_qp.ComQpInfeasible as exc:
                raise miqp.Infeasible(f"{what}: {exc}") from None
            except com_qp.ComQpSolverError as exc:  # numerical failure: not a solution either
                raise miqp.Infeasible(f"{what}: piqp failed: {exc}") from None
            finally:
                qp_time[0] += time.perf_counter() - t
            return solution, solution.cost + progress(c)

        try:
            best = miqp.enumerate_miqp(self.candidates(distance), progress, solve, prune)
        except miqp.Infeasible as exc:
            where = centre.round(4).tolist()
            raise PlanningError(f"no feasible cycle from {where}: {exc}") from None

        t_ik = time.perf_counter()
        c = best.candidate
        com, zmp, feet_traj, stance = self._trajectories(
            best.solution, c, feet, footholds(c), order
        )
        pose, q = self._body_for_com(com, feet_traj)
        done = time.perf_counter()
        return CyclePlan(
            joint_targets=q,
            com=com,
            base=pose[:, :3],
            zmp=zmp,
            feet=feet_traj,
            stance=stance,
            order=order,
            candidate=c,
            certificate=best.certificate,
            com_solution=best.solution,
            centre=centre,
            direction=direction,
            plan_s=done - t0,
            qp_s=qp_time[0],
            ik_s=done - t_ik,
        )

    def _body_for_com(self, com: np.ndarray, feet: np.ndarray, rounds: int = 3):
        """Level body poses ``(n, 6)`` and joint angles ``(n, 12)`` whose COM is ``com[:, :2]``.

        Fixed-point iteration: move the body by the COM's remaining error. The legs' share of
        the COM changes little with the body's position, so each round shrinks the error about
        five times over: three rounds leave under 1e-5 m (tested).
        """
        pose = np.zeros((len(com), 6))
        pose[:, :2] = com[:, :2]
        pose[:, 2] = self.cfg.gait.hip_height
        for _ in range(rounds):
            q = kinematics.inverse(self.model, feet, pose)
            pose[:, :2] += com[:, :2] - kinematics.centre_of_mass(self.model, q, pose)[:, :2]
        return pose, kinematics.inverse(self.model, feet, pose, check_limits=True)

    def _trajectories(self, solution, c: Candidate, feet, targets, order):
        """Sample the COM, ZMP and feet at the end of each control sample of the cycle."""
        t = np.arange(1, self.samples + 1) * self.dt
        t[-1] = min(t[-1], float(np.sum(solution.durations)))  # rounding at the last knot
        xy = evaluate(solution.coeffs, solution.durations, t, 0)
        acc = evaluate(solution.coeffs, solution.durations, t, 2)
        h = self.com_height
        com = np.column_stack([xy, np.full(self.samples, h)])
        zmp = zmp_at_height(xy, acc, h, self.gravity)
        feet_traj = np.broadcast_to(feet, (self.samples, N_LEGS, 3)).copy()
        stance = np.ones((self.samples, N_LEGS), dtype=bool)
        for k, leg in enumerate(order):
            swing = self._swing_samples(c.shift, k)
            first = k * self.per_step + c.shift
            path = gait.swing_trajectory(feet[leg], targets[leg], swing, self.cfg.gait.swing_height)
            feet_traj[first : first + swing, leg] = path
            feet_traj[first + swing :, leg] = targets[leg]
            stance[first : first + swing, leg] = False
        return com, zmp, feet_traj, stance
