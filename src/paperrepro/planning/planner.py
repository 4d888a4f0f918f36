"""The conventional method (CM): plan one crawl cycle from the measured state to the goal.

Algorithm 1 of the paper, per cycle: footsteps are predefined from the pose S and the goal G
(:mod:`paperrepro.planning.gait`), the COM trajectory is optimised (the footstep MIQP of
:mod:`paperrepro.planning.miqp` over quintic-spline QPs with ZMP constraints,
:mod:`paperrepro.planning.com_qp`), and IK turns it into joint targets, 60 samples per
iteration and four iterations per cycle. Each candidate's QP is a
:class:`~paperrepro.planning.com_qp.ComQp` handed to the planner's solve function
(:func:`paperrepro.planning.com_solve.solve_com` unless another is given).

The cycle's COM spline is cut at every lift-off option of every leg step (one knot grid for
all discrete assignments, see :mod:`paperrepro.planning.cycle_miqp`): a segment before its
step's lift-off keeps the ZMP in the support quadrilateral, one after it in the triangle of the
three other feet. It starts from the measured state. With ``planner.gait.cycle_end =
canonical`` the last leg step ends with a closing four-leg shift of ``closing_samples`` (taken
from its swing; the cycle stays 240 samples), and the COM comes to rest at the nominal
stance's COM about the new stance centre: every cycle then ends, and the next one starts, in
the same state relative to its stance, so that a cycle's targets depend on (S, G) alone. With
``free`` the COM ends at rest anywhere the last triangle allows (the stance centre lies on
that triangle's edge, too near to be reached with the ZMP margin), and the next cycle starts
off centre. The spline is the whole robot's centre of mass (body and legs, at its nominal
height): the body trajectory is then solved for, sample by sample, so that body and legs
together put the COM on the spline. The legs are a fifth of the mass, and ignoring them
(treating the body origin as the COM) moves the real ZMP by about as much as the margin.
The footholds are aimed from the measured stance centre (mean of the feet less the nominal
offsets), not from the base: the base follows the centre only up to tracking error, and under
``free`` it rests off centre in the last support triangle.

Discrete choices per cycle (the MIQP's binaries): the leg order (``planner.gait.leg_order =
miqp``: one of the crawl's four lateral sequences; ``heading``: the one the walking direction
gives; ``fixed``: that of heading 0 for every heading), the stride (a fraction of
``min(stride_max, distance left)``) and each leg step's lift-off among ``shift_samples``
(``switch_timing = per_step``) or one for the cycle (``shared``). Objective: the COM's
acceleration cost (Eq. 11), the swing feet's (``swing_weight`` times their integrated squared
acceleration, in closed form), and ``progress_weight * |G - centre_after|``, the distance the
stance centre will still have to go after the cycle. Solved exactly by enumeration with bounds
(:meth:`CrawlPlanner.solve_by_enumeration`) or by SCIP (``planner.miqp.solver = scip``,
:mod:`paperrepro.planning.miqp_scip`).

Where two assignments cost about the same, a COM velocity of 1 cm/s at the cycle's start
can decide between them, and that state is not in (S, G). With
``planner.miqp.decide_from = nominal`` (the default) the MIQP is therefore solved from the
canonical state about the measured stance centre (COM at rest at its nominal place, all four
feet nominal), so that the choice depends on the stance centre and the goal alone; the chosen
assignment's QP is then solved from the measured state, and where it has no solution there
the measured state's MIQP decides (``CyclePlan.decided_from`` says which). ``measured``
decides from the measured state.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from paperrepro.config import PlannerConfig
from paperrepro.paper import SAMPLES_PER_ITERATION
from paperrepro.planning import com_qp, com_solve, com_structure, gait, miqp, miqp_scip
from paperrepro.planning.cycle_miqp import Assignment, CycleMiqp, Layout, Segment, swing_effort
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
    """One discrete assignment: stride (m of stance-centre travel), each leg step's four-leg
    shift (samples before its lift-off), the legs (0-based) in swing order, and its label."""

    stride: float
    shifts: tuple[int, ...]
    order: tuple[int, ...]
    label: str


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
    qp_s: float  # wall time of the MIQP (its QP solves, or SCIP)
    qp_count: int  # QPs solved, bounds' relaxations included (0 under SCIP)
    problem: CycleMiqp  # the MIQP the assignment was chosen on (from ``decided_from``'s state)
    ik_s: float  # wall time of the IK
    # "measured" or "nominal": the state the assignment was chosen from; under
    # decide_from=nominal, "measured" where the nominal choice had no solution from the
    # measured state (the measured state's MIQP then decided).
    decided_from: str = "measured"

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
        self.fixed_order = gait.crawl_order(forward, self.model.hips[:, :2])
        # The swing feet's squared acceleration counts by the leg's share of the mass unless
        # a weight is given.
        w = cfg.miqp.swing_weight
        self.swing_weight = self.model.leg_mass / self.model.total_mass if w is None else w
        self.shift_options = tuple(sorted(set(cfg.miqp.shift_samples)))
        self.segments = self._segments()
        self.structure = com_structure.com_qp_structure(
            [(seg.end - seg.first) * self.dt for seg in self.segments],
            cfg.qp.zmp_samples_per_segment,
            com_height_m=self.com_height,
            gravity=gravity,
        )
        self.solve = solve

    def _segments(self) -> tuple[Segment, ...]:
        """The cycle's spline segments: each leg step cut at every shift option (one knot
        grid for all assignments, so that they share one QP structure and differ only in
        which polygon each segment's ZMP lies in), then the closing shift if any."""
        out = []
        for k in range(ITERATIONS_PER_CYCLE):
            cuts = [0, *self.shift_options, self._swing_end(k)]
            out.extend(Segment(k, a, b) for a, b in itertools.pairwise(cuts))
        if self.closing:
            last = ITERATIONS_PER_CYCLE - 1
            out.append(Segment(last, self.per_step - self.closing, self.per_step, closing=True))
        return tuple(out)

    def _swing_end(self, k: int) -> int:
        """Sample (within step ``k``) where its swing ends: the last gives up the closing."""
        return self.per_step - (self.closing if k == ITERATIONS_PER_CYCLE - 1 else 0)

    def _swing_samples(self, shift: int, k: int) -> int:
        """Samples of iteration ``k``'s swing (the last one gives up the closing shift)."""
        return self._swing_end(k) - shift

    def stance_centre(self, feet: np.ndarray) -> np.ndarray:
        """Where the body origin would be were the measured feet ``(4, 3)`` nominal (m)."""
        return self.stance.centre(feet)

    def footholds(self, centre: np.ndarray, step: np.ndarray) -> np.ndarray:
        """The nominal stance ``(4, 3)`` (m) about ``centre + step`` (m)."""
        target = centre + step + self.stance.offsets[:, :2]
        return np.column_stack([target, np.full(N_LEGS, self.stance.foot_height)])

    def orders(self, direction: np.ndarray) -> tuple[tuple[int, ...], ...]:
        """The leg orders the MIQP may choose for a walking ``direction``: one under
        ``leg_order`` fixed or heading, the crawl's four lateral sequences under miqp."""
        hips = self.model.hips[:, :2]
        rule = self.cfg.gait.leg_order
        if rule == "fixed":
            return (self.fixed_order,)
        if rule == "heading":
            return (gait.crawl_order(direction, hips),)
        found: list[tuple[int, ...]] = []
        for heading in (0.0, 0.5 * np.pi, np.pi, 1.5 * np.pi):
            order = gait.crawl_order(np.array([np.cos(heading), np.sin(heading)]), hips)
            if order not in found:
                found.append(order)
        return tuple(found)

    def cycle_miqp(self, start, feet, centre, to_goal) -> CycleMiqp:
        """The cycle's MIQP from its start state ``(2, 3)``, feet ``(4, 3)``, stance centre
        ``(2,)`` and goal offset ``(2,)`` (m).

        Raises :class:`~paperrepro.planning.miqp.Infeasible` when no layout has polygons.
        """
        m, g = self.cfg.miqp, self.cfg.gait
        distance = float(np.hypot(*to_goal))
        direction = to_goal / distance
        longest = min(g.stride_max, distance)
        layouts = [
            Layout(order, f * longest)
            for order in self.orders(direction)
            for f in m.stride_fractions
        ]
        four, three, ends, swing, progress, kept, reasons = [], [], [], [], [], [], []
        seconds = self.dt * np.array(
            [
                [self._swing_samples(s, k) for s in self.shift_options]
                for k in range(ITERATIONS_PER_CYCLE)
            ]
        )
        for layout in layouts:
            stride, order = layout.stride, layout.order
            targets = self.footholds(centre, stride * direction)
            now = feet.copy()
            quads, triangles, travel = [], [], []
            try:
                for leg in order:
                    quads.append(support_polygon(now[:, :2]).halfplanes)
                    others = [i for i in range(N_LEGS) if i != leg]
                    triangles.append(support_polygon(now[others, :2]).halfplanes)
                    travel.append(float(np.hypot(*(targets[leg, :2] - now[leg, :2]))))
                    now[leg] = targets[leg]
                closing = support_polygon(now[:, :2]).halfplanes if self.closing else None
            except DegeneratePolygonError as exc:  # this layout has no support polygons
                reasons.append(f"stride {stride:.3f} m: {exc}")
                continue
            kept.append(layout)
            four.append(tuple(closing if s.closing else quads[s.step] for s in self.segments))
            three.append(tuple(closing if s.closing else triangles[s.step] for s in self.segments))
            if self.closing:  # at rest at the nominal COM about the new stance centre
                rest = centre + stride * direction + self.com_offset
                ends.append(np.column_stack([rest, np.zeros(2), np.zeros(2)]))
            else:  # at rest, anywhere the last triangle allows
                ends.append(np.column_stack([np.full(2, np.nan), np.zeros(2), np.zeros(2)]))
            effort = swing_effort(np.array(travel)[:, None], g.swing_height, seconds)
            swing.append(self.swing_weight * effort)
            progress.append(m.progress_weight * float(np.hypot(*(to_goal - stride * direction))))
        if not kept:
            raise miqp.Infeasible(
                f"every layout's support polygons degenerate; first: {reasons[0]}"
            )
        labels = tuple(
            f"iteration {s.step + 1} closing shift"
            if s.closing
            else f"iteration {s.step + 1} samples {s.first}-{s.end}"
            for s in self.segments
        )
        return CycleMiqp(
            structure=self.structure,
            segments=self.segments,
            shift_options=self.shift_options,
            layouts=tuple(kept),
            start=start,
            ends=tuple(ends),
            margin=self.cfg.qp.zmp_margin,
            four_legged=tuple(four),
            three_legged=tuple(three),
            progress=np.array(progress),
            swing=np.array(swing),
            shared=m.switch_timing == "shared",
            labels=labels,
        )

    def solve_by_enumeration(self, problem: CycleMiqp, prune: bool = True):
        """Exact enumeration with bounds: a layout's relaxation (every step shifting longest)
        is solved when first needed and bounds the COM cost of all the layout's assignments.
        Returns the assignment, its solution, the certificate and the QPs solved."""
        relaxations: dict[int, tuple] = {}
        count = [0]

        describe = problem.describe

        def qp_solve(a):
            count[0] += 1
            try:
                return self.solve(problem.qp(a))
            except com_qp.ComQpInfeasible as exc:
                raise miqp.Infeasible(f"{describe(a)}: {exc}") from None
            except com_qp.ComQpSolverError as exc:  # numerical failure: not a solution either
                raise miqp.Infeasible(f"{describe(a)}: piqp failed: {exc}") from None

        def relaxation(i: int):
            if i not in relaxations:
                try:
                    relaxations[i] = (qp_solve(problem.relaxed(i)), None)
                except miqp.Infeasible as exc:
                    relaxations[i] = (None, exc)
            return relaxations[i]

        def refine(a) -> float:
            solution, exc = relaxation(a.layout)
            if solution is None:  # the relaxation's infeasibility covers the whole stride
                raise miqp.Infeasible(f"{describe(a)}: relaxation infeasible: {exc}")
            return problem.known_cost(a) + solution.cost

        def solve(a):
            if a == problem.relaxed(a.layout):
                solution, exc = relaxation(a.layout)
                if solution is None:
                    raise exc
            else:
                solution = qp_solve(a)
            return solution, solution.cost + problem.known_cost(a)

        best = miqp.enumerate_miqp(
            problem.assignments(), problem.known_cost, solve, prune, refine=refine
        )
        return best.candidate, best.solution, best.certificate, count[0]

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
        start = np.column_stack([com_now[:2], np.asarray(base_vel)[:2], np.zeros(2)])
        t_qp = time.perf_counter()
        try:
            problem = self.cycle_miqp(start, feet, centre, to_goal)
            decision, qp_count = None, 0
            if self.cfg.miqp.decide_from == "nominal":
                decision, qp_count = self._decide_nominal(problem, centre, to_goal, prune)
            if decision is not None:
                decided = "nominal"
                problem, assignment, solution, certificate = decision
            else:
                decided = "measured"
                assignment, solution, certificate, count = self._solve_miqp(problem, prune)
                qp_count += count
        except miqp.Infeasible as exc:
            where = centre.round(4).tolist()
            raise PlanningError(f"no feasible cycle from {where}: {exc}") from None
        qp_s = time.perf_counter() - t_qp
        layout = problem.layouts[assignment.layout]
        order = layout.order
        c = Candidate(layout.stride, assignment.shifts, order, problem.describe(assignment))
        t_ik = time.perf_counter()
        com, zmp, feet_traj, stance = self._trajectories(
            solution, c, feet, self.footholds(centre, c.stride * direction), order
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
            certificate=certificate,
            com_solution=solution,
            centre=centre,
            direction=direction,
            plan_s=done - t0,
            qp_s=qp_s,
            qp_count=qp_count,
            problem=problem,
            ik_s=done - t_ik,
            decided_from=decided,
        )

    def nominal_start(self, centre: np.ndarray) -> np.ndarray:
        """The canonical start state ``(2, 3)``: the whole robot's COM at rest at the nominal
        stance's COM about the stance ``centre`` (the state a canonical cycle ends in)."""
        return np.column_stack([centre + self.com_offset, np.zeros(2), np.zeros(2)])

    def _solve_miqp(self, problem: CycleMiqp, prune: bool):
        """The MIQP's optimum by the configured solver: assignment, solution, certificate and
        the QPs solved (0 under SCIP)."""
        if self.cfg.miqp.solver == "scip":
            return (*miqp_scip.solve(problem), 0)
        return self.solve_by_enumeration(problem, prune)

    def _decide_nominal(self, measured: CycleMiqp, centre, to_goal, prune: bool):
        """The assignment the MIQP from the canonical state about ``centre`` (all four feet
        nominal) chooses, followed from the ``measured`` state: ``(nominal MIQP, assignment,
        the measured state's QP solution under it, certificate)``, or None where the nominal
        MIQP or that QP has no solution; and the QPs solved."""
        stance = self.footholds(centre, np.zeros(2))
        try:
            nominal = self.cycle_miqp(self.nominal_start(centre), stance, centre, to_goal)
            chosen, _, certificate, count = self._solve_miqp(nominal, prune)
        except miqp.Infeasible:
            return None, 0
        layout = nominal.layouts[chosen.layout]
        if layout not in measured.layouts:
            return None, count
        followed = Assignment(measured.layouts.index(layout), chosen.shifts)
        try:
            solution = self.solve(measured.qp(followed))
        except (com_qp.ComQpInfeasible, com_qp.ComQpSolverError):
            return None, count + 1
        return (nominal, chosen, solution, certificate), count + 1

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
            swing = self._swing_samples(c.shifts[k], k)
            first = k * self.per_step + c.shifts[k]
            path = gait.swing_trajectory(feet[leg], targets[leg], swing, self.cfg.gait.swing_height)
            feet_traj[first : first + swing, leg] = path
            feet_traj[first + swing :, leg] = targets[leg]
            stance[first : first + swing, leg] = False
        return com, zmp, feet_traj, stance
