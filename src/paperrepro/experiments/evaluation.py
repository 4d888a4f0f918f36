"""The evaluations of Section 6: seeded trials of CM and PM, and the held-out pairs.

**Trials.** Walk ``eval.start`` -> ``eval.goal`` ``eval.trials`` times per method (and per epoch
milestone for PM). Each trial differs by seeded perturbations that stand in for what made
the paper's Gazebo trials differ: the start is offset by N(0, ``eval.jitter_xy``) m per axis,
the initial joint angles by N(0, ``eval.jitter_joints``) rad each, and every commanded joint
target by N(0, ``eval.target_noise``) rad (actuator noise). Trial t draws them from the
generator seeded with (``eval.seed``, 0, t), so CM and PM (at every milestone) meet the same
perturbations in trial t, and trial t is the same on every machine.

**Held-out pairs.** ``eval.heldout_pairs`` start/goal pairs from the stream
``eval.heldout_seed`` (drawn like the dataset's runs,
:func:`paperrepro.experiments.pairs.start_goal`, over ``datagen``'s distance range), which
no training run used; pair i is perturbed from (``eval.seed``, 1, i).

Every walk runs in a fresh world, so a walk does not depend on the ones before it.
:func:`run_walks` logs one progress line per walk at INFO.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from paperrepro.config import ConfigError, EvalConfig, EvalSetup
from paperrepro.experiments.datagen import heading_sector, run_start_goal
from paperrepro.experiments.pairs import start_goal
from paperrepro.learning.joint_models import choose_folds, load_joint_models
from paperrepro.planning.planner import CrawlPlanner
from paperrepro.robot.stance import Robot
from paperrepro.sim.policies import ModelPolicy, PlannerPolicy
from paperrepro.sim.records import RecordSummary, WalkRecord
from paperrepro.sim.walker import CycleCommand, Policy, WalkResult, walk
from paperrepro.sim.world import Measurement, World

log = logging.getLogger(__name__)

METHODS = ("cm", "pm")
SETS = {"trials": 0, "heldout": 1}  # the second word of a walk's perturbation seed


@dataclass(frozen=True)
class Perturbation:
    """What makes one evaluation walk differ from another with the same start and goal."""

    seed: tuple[int, int, int]
    start_offset: np.ndarray  # (2,) m
    joint_offsets: np.ndarray  # (12,) rad, on the nominal stance's initial angles
    target_noise: float  # sd of the noise on each joint target (rad)

    def describe(self) -> dict:
        return {
            "seed": list(self.seed),
            "start_offset_m": [round(float(v), 6) for v in self.start_offset],
            "joint_offsets_rad_max": round(float(np.abs(self.joint_offsets).max()), 6),
            "target_noise_rad": self.target_noise,
        }


def perturbation(ev: EvalConfig, walk_set: str, index: int) -> Perturbation:
    """The seeded perturbation of walk ``index`` of ``walk_set`` (``trials`` or ``heldout``)."""
    seed = (ev.seed, SETS[walk_set], int(index))
    rng = np.random.default_rng(seed)
    offset = rng.normal(0.0, ev.jitter_xy, size=2)
    joints = rng.normal(0.0, ev.jitter_joints, size=12)
    return Perturbation(seed, offset, joints, ev.target_noise)


class NoisyTargets:
    """A policy whose every joint target carries seeded Gaussian noise (actuator noise)."""

    def __init__(self, policy: Policy, sd: float, seed: Sequence[int]):
        self.policy = policy
        self.sd = sd
        self.rng = np.random.default_rng([*seed, 1])  # a stream apart from the initial draws

    def __call__(self, state: Measurement, goal: np.ndarray) -> CycleCommand:
        command = self.policy(state, goal)
        if self.sd == 0:
            return command
        noisy = command.targets + self.rng.normal(0.0, self.sd, size=command.targets.shape)
        return CycleCommand(noisy, command.stance, command.compute_s, command.plan)


def heldout_pairs(setup: EvalSetup) -> np.ndarray:
    """The held-out pairs ``(n, 2, 2)`` (start, goal) in m; none is a training run's."""
    dg, ev = setup.datagen, setup.eval
    sector = heading_sector(ev.start, ev.goal, dg)  # drawn as the training runs are
    pairs = np.array(
        [
            start_goal(ev.heldout_seed, i, dg.min_distance, dg.max_distance, sector=sector)
            for i in range(ev.heldout_pairs)
        ]
    ).reshape(-1, 2, 2)
    training = np.array([run_start_goal(setup, dg, r) for r in range(dg.runs)]).reshape(-1, 1, 4)
    clash = np.all(np.isclose(pairs.reshape(1, -1, 4), training, atol=1e-9), axis=2)
    if clash.any():
        run, pair = np.argwhere(clash)[0]
        raise ConfigError(
            f"held-out pair {pair} equals training run {run}: expected eval.heldout_seed "
            f"to give pairs no run used"
        )
    return pairs


def make_policy(
    setup: EvalSetup,
    robot: Robot,
    method: str,
    models_dir: str | os.PathLike[str] | None,
    epochs: int | None,
) -> Policy:
    """CM (the planner online) or PM (the joint models at milestone ``epochs``)."""
    if method == "cm":
        return PlannerPolicy(CrawlPlanner(setup.planner, robot, setup.sim.gravity))
    if method != "pm":
        raise ValueError(f"method {method!r}: expected one of {METHODS}")
    if models_dir is None or epochs is None:
        raise ValueError("method 'pm' needs the models directory and the epochs milestone")
    folds = choose_folds(models_dir, epochs, setup.eval.fold_rule, setup.eval.fold)
    models = load_joint_models(models_dir, epochs, folds)
    return ModelPolicy(models, robot, setup.planner.gait.swing_height)


def perturbed_walk(
    setup: EvalSetup,
    robot: Robot,
    policy: Policy,
    urdf: str | os.PathLike[str],
    start: np.ndarray,
    goal: np.ndarray,
    pert: Perturbation | None,
    gui: bool = False,
) -> WalkResult:
    """One walk in a fresh world, under ``pert`` (none: the unperturbed walk)."""
    angles = robot.stance.angles
    if pert is not None:
        start = np.asarray(start, dtype=float) + pert.start_offset
        angles = angles + pert.joint_offsets
        policy = NoisyTargets(policy, pert.target_noise, pert.seed)
    rate = setup.planner.gait.control_rate_hz
    with World(setup.sim, robot, urdf, rate, gui=gui) as world:
        return walk(world, policy, setup.eval, start, goal, angles)


def run_walks(
    setup: EvalSetup,
    method: str,
    walk_set: str,
    urdf: str | os.PathLike[str],
    outputs: Sequence[str | os.PathLike[str]],
    models_dir: str | os.PathLike[str] | None = None,
    epochs: int | None = None,
) -> list[RecordSummary]:
    """Walk every trial (or held-out pair) of ``walk_set``, writing walk ``k`` to ``outputs[k]``.

    Trials walk ``eval.start`` -> ``eval.goal``; ``len(outputs)`` must equal ``eval.trials`` or
    ``eval.heldout_pairs``. Returns the summaries in order.
    """
    if walk_set == "trials":
        ev = setup.eval
        pairs = np.tile(np.array([ev.start, ev.goal]), (ev.trials, 1, 1))
    elif walk_set == "heldout":
        pairs = heldout_pairs(setup)
    else:
        raise ValueError(f"walk set {walk_set!r}: expected one of {tuple(SETS)}")
    if len(outputs) != len(pairs):
        raise ValueError(f"{len(outputs)} outputs for {len(pairs)} walks of {walk_set}")
    robot = Robot.from_config(setup.robot, setup.planner.gait)
    policy = make_policy(setup, robot, method, models_dir, epochs)
    rate = setup.planner.gait.control_rate_hz
    summaries = []
    for k, (path, (start, goal)) in enumerate(zip(outputs, pairs, strict=True)):
        pert = perturbation(setup.eval, walk_set, k)
        result = perturbed_walk(setup, robot, policy, urdf, start, goal, pert)
        record = WalkRecord.of(
            result,
            rate,
            method=method,
            epochs=epochs,
            set=walk_set,
            index=k + 1,
            perturbation=pert.describe(),
        )
        record.to_npz(path)
        summary = record.summary
        summaries.append(summary)
        log.info(
            "%s %s %d/%d: %s, D %.2f cm, T %.2f s wall, %d cycles",
            method,
            walk_set,
            k + 1,
            len(pairs),
            summary.status,
            100 * summary.D_m,
            summary.T_s,
            summary.cycles,
        )
    return summaries
