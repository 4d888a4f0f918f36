"""Typed configuration: the schema of ``config/`` and ``compose(overrides)``.

Hydra composes the YAML tree in ``config/`` (groups robot, planner, sim, datagen, train, eval,
report, and a profile that sets the experiment's name and adjusts the rest); pydantic then
checks the result against the frozen dataclasses below. Every field has a type and either a
range (``Field(ge=, le=)``) or its allowed values (``Literal``); unknown keys are refused
(``extra="forbid"``); and every rule that spans more than one field is in
:func:`_check_relations`, which runs whenever a config or a part of it is built, so a bad
value stops ``snakemake -n`` before any job. Every error is one line naming the key, the
value it got and what it accepts (:class:`ConfigError`).

The values live in the YAML files; the dataclasses hold only types and checks, so there is
one place for each. Build configs with :func:`build` (or :func:`compose`), which turns
pydantic's ``ValidationError`` into that one line; a direct ``Cls(...)`` checks the same but
raises pydantic's error.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import os
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import annotated_types
import yaml
from pydantic import (
    AfterValidator,
    ConfigDict,
    Field,
    Strict,
    TypeAdapter,
    ValidationError,
    model_validator,
)
from pydantic.dataclasses import dataclass
from pydantic.fields import FieldInfo

from paperrepro.io import write_text
from paperrepro.jobs import fold_chunks
from paperrepro.paper import SAMPLES_PER_ITERATION

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or override that the schema does not accept (one-line message)."""


# --------------------------------------------------------------------------- value types

# Every schema class: unknown keys and NaN or infinite numbers are refused.
SCHEMA = ConfigDict(extra="forbid", allow_inf_nan=False)

Number = Annotated[float, Strict()]  # an int is widened to float; a bool or a string refused
Integer = Annotated[int, Strict()]  # a bool, a float or a string refused
Flag = Annotated[bool, Strict()]  # true or false, not 1 or "yes"


def _is_identifier(value: str) -> str:
    if not (value and value.replace("-", "").replace("_", "").isalnum()):
        raise ValueError("not an identifier")
    return value


# A free name that becomes a directory: letters, digits, '-' and '_' only.
Identifier = Annotated[str, Strict(), AfterValidator(_is_identifier)]
Seed = Annotated[Integer, Field(ge=0, le=2**31 - 1)]
# Elements of fixed-length lists (a tuple type of n items is a list of exactly n).
Coordinate = Annotated[Number, Field(ge=-100.0, le=100.0)]  # m
Length = Annotated[Number, Field(ge=0.01, le=1.0)]  # m
Size = Annotated[Number, Field(ge=0.01, le=2.0)]  # m
Mass = Annotated[Number, Field(ge=0.001, le=10.0)]  # kg


# --------------------------------------------------------------------------- schema


@dataclass(frozen=True, config=SCHEMA)
class HipMount:
    """One row of Table 2: the first joint's attachment O_i in the body frame."""

    x: Number = Field(ge=-1.0, le=1.0, description="X_i (m)")
    y: Number = Field(ge=-1.0, le=1.0, description="Y_i (m)")
    theta_z_deg: Number = Field(
        ge=-180.0, le=180.0, description="theta_Zi as printed in Table 2 (deg)"
    )


@dataclass(frozen=True, config=SCHEMA)
class JointLimits:
    """Limits of one joint kind (coxa j1, femur j2 or tibia j3), applied to all four legs."""

    lower: Number = Field(ge=-math.pi, le=math.pi, description="rad")
    upper: Number = Field(ge=-math.pi, le=math.pi, description="rad")
    effort: Number = Field(ge=0.01, le=1000.0, description="largest motor torque (N m)")
    velocity: Number = Field(ge=0.01, le=100.0, description="largest joint speed (rad/s)")


@dataclass(frozen=True, config=SCHEMA)
class RobotConfig:
    """The sprawling quadruped: Tables 1-2 plus the physical values the paper leaves out."""

    link_lengths: tuple[Length, Length, Length] = Field(description="L1, L2, L3 (m), Table 1")
    hips: tuple[HipMount, HipMount, HipMount, HipMount] = Field(description="Table 2, legs 1-4")
    mounting: Literal["radial", "printed"] = Field(
        description="how theta_Zi is read, docs/decisions.md"
    )
    body_mass: Number = Field(ge=0.1, le=100.0, description="kg")
    body_size: tuple[Size, Size, Size] = Field(description="box x, y, z (m)")
    link_masses: tuple[Mass, Mass, Mass] = Field(description="coxa, femur, tibia (kg)")
    link_radius: Number = Field(ge=0.001, le=0.1, description="capsule radius of the links (m)")
    foot_radius: Number = Field(ge=0.001, le=0.1, description="sphere at the end of L3 (m)")
    foot_mass: Number = Field(ge=0.001, le=1.0, description="kg")
    joints: tuple[JointLimits, JointLimits, JointLimits] = Field(description="j1, j2, j3")
    lateral_friction: Number = Field(ge=0.0, le=5.0, description="foot-ground Coulomb coefficient")
    spinning_friction: Number = Field(ge=0.0, le=1.0, description="PyBullet spinning friction")
    rolling_friction: Number = Field(ge=0.0, le=1.0, description="PyBullet rolling friction")


@dataclass(frozen=True, config=SCHEMA)
class GaitConfig:
    """The crawl gait: one leg swings at a time, four iterations (leg steps) per cycle.

    An iteration is ``paperrepro.paper.SAMPLES_PER_ITERATION`` (60) control samples, the
    paper's constant: the models' 240 outputs per cycle depend on it.
    """

    control_rate_hz: Number = Field(ge=1.0, le=1000.0, description="control samples per second")
    hip_height: Number = Field(ge=0.02, le=0.5, description="nominal hip height (m)")
    foot_reach: Number = Field(ge=0.0, le=0.5, description="foot distance beyond L1 (m)")
    swing_height: Number = Field(ge=0.0, le=0.2, description="apex of the swing foot (m)")
    # Zero would plan cycles that never move, and keep them as training data.
    stride_max: Number = Field(gt=0.0, le=0.5, description="largest body travel per cycle (m)")
    # canonical: every cycle ends with the COM at rest at the nominal stance's COM about the
    # new stance centre, after a closing four-leg shift; free: at rest anywhere in the last
    # support triangle (docs/decisions.md, "Cycle boundaries").
    cycle_end: Literal["canonical", "free"] = Field(description="how a cycle's COM ends")
    closing_samples: Integer = Field(
        ge=1, le=999, description="closing four-leg shift, of the last leg step (canonical)"
    )
    # heading: the crawl's lateral sequence relative to the walking direction (four orders,
    # switching with the heading); fixed: the sequence of heading 0 (+x) for every heading.
    # miqp: the footstep MIQP chooses among the crawl's four lateral sequences, per cycle.
    leg_order: Literal["heading", "fixed", "miqp"] = Field(description="swing order of the legs")


@dataclass(frozen=True, config=SCHEMA)
class QpConfig:
    """The COM quadratic programs."""

    zmp_margin: Number = Field(ge=0.0, le=0.2, description="ZMP distance from the edges (m)")
    zmp_samples_per_segment: Integer = Field(
        ge=2, le=1000, description="ZMP check samples per spline segment"
    )


@dataclass(frozen=True, config=SCHEMA)
class MiqpConfig:
    """The discrete choices of each cycle, enumerated exactly (one QP per assignment)."""

    stride_fractions: tuple[Annotated[Number, Field(ge=0.01, le=1.0)], ...] = Field(
        description="strides, of the largest one"
    )
    shift_samples: tuple[Annotated[Integer, Field(ge=1, le=999)], ...] = Field(
        description="four-leg shift samples per leg step"
    )
    progress_weight: Number = Field(ge=0.0, le=1e6, description="weight of the distance left")
    # per_step: each leg step chooses its own lift-off (support switch) among shift_samples;
    # shared: one shift for the whole cycle (the formulation whose choice never varied).
    switch_timing: Literal["per_step", "shared"] = Field(
        description="support-switch timing chosen per leg step or once per cycle"
    )
    # The swing feet's squared acceleration joins the COM's in the objective (the paper's "sum
    # of the second derivative of the robot's states"), times this weight; 0 leaves the COM.
    # None: the leg's share of the robot's mass (a mass-weighted sum of the states' costs).
    swing_weight: Number | None = Field(
        ge=0.0, le=1e6, description="weight of the swing feet's cost"
    )
    # enumerate: exact enumeration with bounds (ours); scip: the same MIQP by SCIP.
    solver: Literal["enumerate", "scip"] = Field(description="MIQP solver")
    # measured: the assignment is the MIQP's optimum from the measured state (COM position
    # and velocity, the feet where they stand); nominal: from the canonical state about the
    # measured stance centre (the state a cycle is meant to start in), so that it depends on
    # the stance centre and the goal alone; the chosen assignment's QP is then solved from
    # the measured state either way.
    decide_from: Literal["nominal", "measured"] = Field(
        description="state the discrete assignment is chosen from"
    )


@dataclass(frozen=True, config=SCHEMA)
class PlannerConfig:
    gait: GaitConfig
    qp: QpConfig
    miqp: MiqpConfig


@dataclass(frozen=True, config=SCHEMA)
class SimConfig:
    """The PyBullet world shared by data generation and evaluation."""

    physics_hz: Number = Field(ge=60.0, le=10000.0, description="physics steps per second")
    # The COM QP divides by g (ZMP = x - h/g x''), so zero gravity is refused here.
    gravity: Number = Field(gt=0.0, le=20.0, description="m/s^2")
    solver_iterations: Integer = Field(ge=1, le=1000, description="constraint-solver iterations")
    actuator: Literal["position", "pd_torque"] = Field(description="joint actuator model")
    position_gain: Number = Field(ge=0.0, le=10.0, description="PyBullet position gain")
    velocity_gain: Number = Field(ge=0.0, le=10.0, description="PyBullet velocity gain")
    friction_anchor: Flag = Field(description="anchor stance feet against creep")
    friction_erp: Number = Field(
        ge=0.0, le=1.0, description="share of a friction anchor's drift corrected per step"
    )


@dataclass(frozen=True, config=SCHEMA)
class DatagenConfig:
    """Seeded start/goal pairs walked by the conventional method to make the dataset."""

    runs: Integer = Field(ge=1, le=100000, description="number of walks (paper: 400)")
    seed: Seed = Field(description="seed of the start/goal generator")
    min_distance: Number = Field(ge=0.0, le=10.0, description="smallest start-goal distance (m)")
    max_distance: Number = Field(ge=0.0, le=10.0, description="largest start-goal distance (m)")
    runs_per_job: Integer = Field(
        ge=1,
        le=100000,
        description="runs one workflow job walks in one process (saves a process start and "
        "the imports per run; changes no run)",
    )
    heading_half_width_deg: Number = Field(
        ge=0.0,
        le=180.0,
        description="goal headings drawn within this many degrees either side of the "
        "evaluation walk's direction, eval.start -> eval.goal (180: the whole circle)",
    )


@dataclass(frozen=True, config=SCHEMA)
class TrainConfig:
    """Twelve per-joint MLPs (Table 4) over an epoch sweep with RepeatedKFold."""

    backend: Literal["jax", "tensorflow"] = Field(description="Keras 3 backend")
    epochs: tuple[Annotated[Integer, Field(ge=1, le=100000)], ...] = Field(
        description="epoch milestones, increasing"
    )
    # The stacked trainer steps every member one sample at a time; "expected" replaces the
    # generated "[1, 1]" in the error, to say why.
    batch_size: Integer = Field(
        ge=1,
        le=1,
        description="paper: 1",
        json_schema_extra={"expected": "1, the only batch size the trainer supports (paper: 1)"},
    )
    learning_rate: Number = Field(ge=1e-7, le=1.0, description="Adam step size (Keras: 0.001)")
    n_splits: Integer = Field(ge=2, le=100, description="RepeatedKFold folds per repeat")
    n_repeats: Integer = Field(ge=1, le=1000, description="RepeatedKFold repeats (paper: 240)")
    random_state: Seed = Field(description="RepeatedKFold seed (paper: 1)")
    seed: Seed = Field(description="weight initialisation and shuffle seed")
    final_model: Flag = Field(description="also fit one model per joint on every cycle")
    # How the work is cut into jobs, not what it computes (EXECUTION_KEYS): a chunk of folds
    # trains as its own job, and a job saves its state every checkpoint_minutes.
    folds_per_job: Integer | None = Field(
        ge=2,
        le=100000,
        description="folds of one joint one training job trains (null: all of them; changes "
        "no weight)",
    )
    checkpoint_minutes: Number | None = Field(
        gt=0.0,
        le=10000.0,
        description="minutes between a training job's saved states inside a milestone, to "
        "resume a killed job (null: none)",
    )
    compile_cache: Flag = Field(
        description="keep XLA's compiled programs between jobs in results/{exp}/.cache/xla "
        "(changes no output)"
    )


# Algorithm 1's stop test as printed (steps 2 and 5: the S read before the cycle) or on a
# fresh S after each cycle (one cycle earlier); see docs/decisions.md.
StopRule = Literal["algorithm1", "fresh"]


@dataclass(frozen=True, config=SCHEMA)
class WalkLimits:
    """The part of ``eval`` every walk obeys, the dataset's included: the evaluation walk and
    Algorithm 1's stop rules (``stop_rule``: how its step 5 is read).

    The other ``eval`` keys (trials, perturbations, models, held-out pairs) concern the
    evaluations alone, so the dataset's walks do not depend on them.
    """

    start: tuple[Coordinate, Coordinate] = Field(description="(x, y) m")
    goal: tuple[Coordinate, Coordinate] = Field(description="(x, y) m")
    stop_distance: Number = Field(ge=0.0, le=10.0, description="reached below this |G - S| (m)")
    time_limit: Number = Field(ge=1.0, le=100000.0, description="simulated s before giving up")
    fall_angle: Number = Field(ge=0.05, le=3.1, description="|roll| or |pitch| of a fall (rad)")
    fall_height: Number = Field(ge=0.0, le=1.0, description="body height of a fall (m)")
    stop_rule: StopRule = Field(
        description="algorithm1: |G - S| of the S read at the cycle's start, tested after it; "
        "fresh: of the S measured after each cycle"
    )


@dataclass(frozen=True, config=SCHEMA)
class EvalConfig(WalkLimits):
    """Walking evaluations of the planner (CM) and the learned policy (PM)."""

    trials: Integer = Field(ge=1, le=1000, description="walks per method and epoch milestone")
    # CM trials 1..scip_trials again with planner.miqp.solver=scip (0: none), for CM's T under
    # a general MIQP solver beside the enumeration's.
    scip_trials: Integer = Field(ge=0, le=1000, description="CM trials also planned by SCIP")
    seed: Seed = Field(description="seed of the trial perturbations")
    jitter_xy: Number = Field(ge=0.0, le=0.1, description="sd of the start's offset (m)")
    jitter_joints: Number = Field(ge=0.0, le=0.2, description="sd of the joints' offsets (rad)")
    target_noise: Number = Field(ge=0.0, le=0.2, description="sd of target noise (rad)")
    epochs: Integer = Field(ge=1, le=100000, description="PM milestone of Table 5 (nearest)")
    fold_rule: Literal["fixed", "best", "all"] = Field(
        description="fixed: eval.fold; best: lowest RMSE; all: the final model of every cycle"
    )
    fold: Integer = Field(ge=0, le=100000, description="the fold under fold_rule=fixed")
    heldout_pairs: Integer = Field(ge=0, le=10000, description="held-out start/goal pairs")
    heldout_seed: Seed = Field(description="their stream; must differ from datagen.seed")


@dataclass(frozen=True, config=SCHEMA)
class ReportConfig:
    """Figures, tables and the reproduction report."""

    dpi: Integer = Field(ge=50, le=600, description="figure resolution")
    relative_tolerance: Number = Field(ge=0.0, le=10.0, description="|ours - paper| / |paper|")
    gif_fps: Integer = Field(ge=1, le=60, description="frames per second of the PM animation")
    gif_width: Integer = Field(ge=64, le=1920, description="its width (px)")
    gif_height: Integer = Field(ge=48, le=1080, description="its height (px)")


@dataclass(frozen=True, config=SCHEMA)
class Config:
    """The whole experiment."""

    exp: Identifier = Field(description="experiment name: outputs go to results/{exp}/")
    profile: Identifier = Field(description="the profile that composed this config")
    seed: Seed = Field(description="global seed")
    robot: RobotConfig = Field(description="config/robot/")
    planner: PlannerConfig = Field(description="config/planner/")
    sim: SimConfig = Field(description="config/sim/")
    datagen: DatagenConfig = Field(description="config/datagen/")
    train: TrainConfig = Field(description="config/train/")
    eval: EvalConfig = Field(description="config/eval/")
    report: ReportConfig = Field(description="config/report/")

    @model_validator(mode="after")
    def _relations(self) -> Config:
        _check_relations(self)
        return self


@dataclass(frozen=True, config=SCHEMA)
class WalkSetup:
    """The part of the config one walk depends on: robot, planner, simulation, stop rules.

    :class:`Config` has the same attributes, so anything that takes a WalkSetup takes a
    Config too; the workflow passes only this part to the walking rules, so that changing,
    say, the training settings does not re-run the walks.
    """

    robot: RobotConfig
    planner: PlannerConfig
    sim: SimConfig
    eval: WalkLimits

    @model_validator(mode="after")
    def _relations(self) -> WalkSetup:
        _check_relations(self)
        return self


def walk_setup(cfg: Config) -> WalkSetup:
    """The walking part of ``cfg``."""
    limits = {f.name: getattr(cfg.eval, f.name) for f in dataclasses.fields(WalkLimits)}
    return WalkSetup(cfg.robot, cfg.planner, cfg.sim, WalkLimits(**limits))


@dataclass(frozen=True, config=SCHEMA)
class EvalSetup:
    """The part of the config the evaluation walks depend on (:class:`Config` has the same
    attributes): the walking part, the whole ``eval`` group, and ``datagen``, whose runs the
    held-out pairs must avoid."""

    robot: RobotConfig
    planner: PlannerConfig
    sim: SimConfig
    eval: EvalConfig
    datagen: DatagenConfig

    @model_validator(mode="after")
    def _relations(self) -> EvalSetup:
        _check_relations(self)
        return self


def eval_setup(cfg: Config, miqp_solver: str | None = None, trials: int | None = None) -> EvalSetup:
    """The evaluation part of ``cfg``, its planner's MIQP solver and ``eval.trials`` replaced
    where given (the CM trials under SCIP: the first ``eval.scip_trials`` trials)."""
    planner, ev = cfg.planner, cfg.eval
    if miqp_solver is not None:
        miqp = dataclasses.replace(planner.miqp, solver=miqp_solver)
        planner = dataclasses.replace(planner, miqp=miqp)
    if trials is not None:
        ev = dataclasses.replace(ev, trials=trials)
    return EvalSetup(cfg.robot, planner, cfg.sim, ev, cfg.datagen)


def nearest_milestone(milestones: Sequence[int], epochs: int) -> int:
    """The milestone of ``train.epochs`` closest to ``epochs`` (the larger on a tie)."""
    return min(milestones, key=lambda m: (abs(m - epochs), -m))


PD_TORQUE_MIN_HZ = 240.0


# --------------------------------------------------------------------------- cross-field rules


def steps_per_sample_ratio(physics_hz: float, control_rate_hz: float) -> int | None:
    """Physics steps per control sample, or None unless the rates divide exactly.

    The one test of the rates (relative 1e-9): :func:`paperrepro.sim.world.steps_per_sample`
    calls it, so a config accepted here builds a world.
    """
    ratio = physics_hz / control_rate_hz
    steps = round(ratio)
    if steps < 1 or abs(ratio - steps) > 1e-9 * max(1.0, ratio):
        return None
    return steps


def _check_relations(cfg: Config | WalkSetup | EvalSetup) -> None:
    """Every rule that spans more than one field, in one place.

    ``cfg`` is a whole :class:`Config` or one of its parts (:class:`WalkSetup`,
    :class:`EvalSetup`); each rule runs where the part holds all of its fields, so the
    workflow's scripts, which rebuild a part, check what they receive. Raises
    :class:`ConfigError` (pydantic passes it on inside its ValidationError; :func:`build`
    unwraps it).
    """
    robot, gait, miqp, sim = cfg.robot, cfg.planner.gait, cfg.planner.miqp, cfg.sim
    for k, joint in enumerate(robot.joints, start=1):
        if joint.lower >= joint.upper:
            raise ConfigError(
                f"robot.joints[{k - 1}] (j{k}): lower={joint.lower} is not below "
                f"upper={joint.upper}; expected lower < upper"
            )
    shifts = miqp.shift_samples
    if not shifts or max(shifts) >= SAMPLES_PER_ITERATION:
        raise ConfigError(
            f"planner.miqp.shift_samples={list(shifts)}: expected a non-empty list of values "
            f"below the {SAMPLES_PER_ITERATION} samples of a leg step (the rest of a step swings)"
        )
    closing = gait.closing_samples if gait.cycle_end == "canonical" else 0
    if shifts and max(shifts) + closing >= SAMPLES_PER_ITERATION:
        raise ConfigError(
            f"planner.gait.closing_samples={gait.closing_samples}: expected "
            f"max(planner.miqp.shift_samples)={max(shifts)} plus it below the "
            f"{SAMPLES_PER_ITERATION} samples of the last leg step (the rest of it swings)"
        )
    if not miqp.stride_fractions:
        raise ConfigError("planner.miqp.stride_fractions=[]: expected at least one stride")
    if steps_per_sample_ratio(sim.physics_hz, gait.control_rate_hz) is None:
        raise ConfigError(
            f"sim.physics_hz={sim.physics_hz:g}: expected a whole multiple of "
            f"planner.gait.control_rate_hz={gait.control_rate_hz:g} (physics steps per "
            f"control sample: {sim.physics_hz / gait.control_rate_hz:.6g})"
        )
    if sim.actuator == "pd_torque" and sim.physics_hz < PD_TORQUE_MIN_HZ:
        # Explicit torques once per step: the PD loop is stable only for small enough steps
        # (docs/decisions.md); at 180 Hz 4 of 20 walks fell.
        raise ConfigError(
            f"sim.physics_hz={sim.physics_hz:g} with sim.actuator=pd_torque: expected "
            f"sim.physics_hz >= {PD_TORQUE_MIN_HZ:g}, where its PD gains are stable"
        )
    if cfg.eval.fall_height >= gait.hip_height:
        # The body starts at hip height: every walk would count as a fall at its first sample.
        raise ConfigError(
            f"eval.fall_height={cfg.eval.fall_height:g}: expected a height below "
            f"planner.gait.hip_height={gait.hip_height:g}, where the body stands"
        )
    datagen = getattr(cfg, "datagen", None)  # Config and EvalSetup
    if datagen is not None and datagen.min_distance > datagen.max_distance:
        raise ConfigError(
            f"datagen.min_distance={datagen.min_distance}: expected at most "
            f"datagen.max_distance={datagen.max_distance}"
        )
    if (
        datagen is not None
        and datagen.heading_half_width_deg < 180.0
        and isinstance(cfg.eval, EvalConfig)
        and math.dist(cfg.eval.start, cfg.eval.goal) == 0.0
    ):
        raise ConfigError(
            f"datagen.heading_half_width_deg={datagen.heading_half_width_deg:g}: expected 180 "
            f"(the whole circle) when eval.start equals eval.goal, which give no direction"
        )
    train = getattr(cfg, "train", None)  # Config
    if train is not None:
        epochs = train.epochs
        if not epochs or any(b <= a for a, b in itertools.pairwise(epochs)):
            raise ConfigError(f"train.epochs={list(epochs)}: expected a non-empty increasing list")
    if datagen is not None and isinstance(cfg.eval, EvalConfig):
        ev = cfg.eval
        if ev.heldout_pairs and ev.heldout_seed == datagen.seed:
            raise ConfigError(
                f"eval.heldout_seed={ev.heldout_seed}: expected a seed other than "
                f"datagen.seed={datagen.seed}, or the held-out pairs would be training runs"
            )
    if train is not None:
        folds = train.n_splits * train.n_repeats
        if cfg.eval.fold >= folds:
            raise ConfigError(
                f"eval.fold={cfg.eval.fold}: expected a fold below train.n_splits * "
                f"train.n_repeats = {folds}"
            )
        chunks = fold_chunks(folds, train.folds_per_job)
        if len(chunks) > 1 and min(len(c) for c in chunks) < 2:
            # One member trains through another XLA program, which rounds otherwise.
            raise ConfigError(
                f"train.folds_per_job={train.folds_per_job}: it leaves a job of one fold of the "
                f"{folds} (train.n_splits * train.n_repeats); expected a value leaving at least "
                "2 folds in every job (or null: all in one)"
            )
        if cfg.eval.fold_rule == "all" and not train.final_model:
            raise ConfigError(
                "eval.fold_rule=all: expected train.final_model=true, which fits the model "
                "of every cycle that fold_rule=all walks with"
            )


# --------------------------------------------------------------------------- building


def _unpack(tp: Any, metadata: Sequence[Any] = ()) -> tuple[Any, list[Any]]:
    """A type without its ``Annotated`` layers, and their constraints flattened."""
    found = list(metadata)
    while typing.get_origin(tp) is Annotated:
        tp, *extra = typing.get_args(tp)
        found = [*extra, *found]
    flat: list[Any] = []
    for item in found:
        if isinstance(item, FieldInfo):
            flat.extend(item.metadata)
            flat.append(item)
        else:
            flat.append(item)
    return tp, flat


def _fields(cls: type) -> dict[str, FieldInfo]:
    """The schema class's fields, in order, with pydantic's view of each."""
    return dict(cls.__pydantic_fields__)  # type: ignore[attr-defined]


def _is_schema(tp: Any) -> bool:
    return isinstance(tp, type) and hasattr(tp, "__pydantic_fields__")


def _describe(tp: Any, metadata: Sequence[Any] = ()) -> str:
    """What a field (annotation ``tp`` with ``metadata``) accepts, in words."""
    tp, meta = _unpack(tp, metadata)
    for item in meta:
        extra = getattr(item, "json_schema_extra", None)
        if isinstance(extra, dict) and "expected" in extra:
            return str(extra["expected"])
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(tp) if a is not type(None)]
        if len(options) == 1:  # X | None: the field's bounds are X's
            return f"{_describe(options[0], meta)} or null"
    if typing.get_origin(tp) is tuple:
        args = typing.get_args(tp)
        n = None if Ellipsis in args else len(args)
        return f"a list of {n or 'any number of'} items, each {_describe(args[0])}"
    if _is_schema(tp):
        return f"a mapping with keys {', '.join(_fields(tp))}"
    if typing.get_origin(tp) is Literal:
        return "one of " + ", ".join(repr(c) for c in typing.get_args(tp))
    base = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[tp]
    lower = [(m.ge, "[") for m in meta if isinstance(m, annotated_types.Ge)]
    lower += [(m.gt, "(") for m in meta if isinstance(m, annotated_types.Gt)]
    upper = [(m.le, "]") for m in meta if isinstance(m, annotated_types.Le)]
    if lower and upper:
        (lo, left), (hi, right) = lower[0], upper[0]
        return f"{base} in {left}{lo:g}, {hi:g}{right}"
    if any(isinstance(m, AfterValidator) and m.func is _is_identifier for m in meta):
        return "an identifier (letters, digits, '-', '_')"
    return base


def _error_line(cls: type, error: Mapping[str, Any], path: str) -> tuple[tuple, str]:
    """One pydantic error as (its place in schema order, the one-line message).

    The place orders errors as a depth-first walk that checks a mapping's unknown keys
    before its fields, so the reported error is the first such a walk meets.
    """
    ctx = error.get("ctx") or {}
    if isinstance(ctx.get("error"), ConfigError):
        return (), str(ctx["error"])
    tp: Any = cls
    meta: Sequence[Any] = ()
    key, parent, place = path, path, []
    for depth, item in enumerate(error["loc"], start=1):
        tp, _ = _unpack(tp, meta)
        if error["type"] == "missing" and depth == len(error["loc"]) and not _is_schema(tp):
            # An item missing from a fixed-length list: the list is too short.
            return tuple(place), f"{key}={error['input']!r}: expected {_describe(tp, meta)}"
        parent = key
        if _is_schema(tp):
            fields = _fields(tp)
            key = f"{key}.{item}" if key else str(item)
            if item not in fields:
                where = f"'{parent}'" if parent else "the top level"
                accepts = ", ".join(fields)
                return (*place, (-1, str(item))), f"unknown key '{key}'; {where} accepts: {accepts}"
            place.append((list(fields).index(item), ""))
            info = fields[item]
            tp, meta = info.annotation, [info]
        else:  # a tuple's element
            key = f"{key}[{item}]"
            place.append((int(item), ""))
            tp, meta = typing.get_args(tp)[0], ()
    if error["type"] == "missing":
        return tuple(place), f"missing key '{key}': expected {_describe(tp, meta)}"
    return tuple(place), f"{key}={error['input']!r}: expected {_describe(tp, meta)}"


@functools.cache
def _adapter(cls: type) -> TypeAdapter:
    return TypeAdapter(cls)


def build(cls: type[T], data: Mapping[str, Any], path: str = "") -> T:
    """Build the schema class ``cls`` from a plain mapping, checking every key and value.

    ``path`` is the dotted key of ``data`` inside the whole config, for error messages.
    Raises :class:`ConfigError` with one line: the first error in schema order, or the
    first cross-field rule broken.
    """
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path or 'the config'}={data!r}: expected {_describe(cls)}")
    try:
        return _adapter(cls).validate_python(dict(data))
    except ValidationError as exc:
        lines = [_error_line(cls, e, path) for e in exc.errors()]
        raise ConfigError(min(lines, key=lambda line: line[0])[1]) from None


def to_dict(obj: Any) -> Any:
    """A dataclass config as plain dicts and lists (for YAML, JSON and Snakemake params)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_dict(v) for v in obj]
    return obj


def schema_keys(cls: type = Config, prefix: str = "") -> dict[str, Any]:
    """Every dotted key of the schema mapped to its type (dataclass nodes included)."""
    keys: dict[str, Any] = {}
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        key = prefix + f.name
        keys[key] = hints[f.name]
        if dataclasses.is_dataclass(hints[f.name]):
            keys.update(schema_keys(hints[f.name], key + "."))
    return keys


# --------------------------------------------------------------------------- composing

GROUPS = ("robot", "planner", "sim", "datagen", "train", "eval", "report", "profile")


def default_config_dir() -> Path:
    """``$PAPERREPRO_CONFIG_DIR`` if set, else the ``config/`` of this source checkout."""
    env = os.environ.get("PAPERREPRO_CONFIG_DIR")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "config"


def group_options(group: str, config_dir: Path | None = None) -> list[str]:
    """The options of a config group: the YAML files in ``config/{group}/``."""
    folder = (config_dir or default_config_dir()) / group
    return sorted(p.stem for p in folder.glob("*.yaml"))


def _parse_override(text: str) -> Any:
    """One Hydra override (its grammar: ``[1e-1,0]`` is a list of two numbers)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        (override,) = OverridesParser.create().parse_overrides([text])
    except HydraException as exc:
        raise ConfigError(
            f"cannot parse override '{text}': expected KEY=VALUE with a dotted KEY "
            f"({str(exc).splitlines()[0]})"
        ) from None
    if not override.key_or_group:
        raise ConfigError(f"cannot parse override '{text}': expected KEY=VALUE with a dotted KEY")
    if override.is_delete() or override.is_add() or override.is_force_add():
        raise ConfigError(
            f"override '{text}': adding or deleting keys is not supported; expected KEY=VALUE"
        )
    return override


def override_value(text: str) -> Any:
    """The value of ``KEY=VALUE`` typed by Hydra's override grammar, as compose reads it.

    Raises :class:`ConfigError` (one line) when it does not parse or is a sweep.
    """
    override = _parse_override(text)
    if override.is_sweep_override():
        raise ConfigError(f"override '{text}': sweeps are not supported; expected KEY=VALUE")
    return override.value()


def _check_override(text: str, config_dir: Path) -> None:
    """Reject an override whose key the schema does not know, before Hydra sees it."""
    override = _parse_override(text)
    key = override.key_or_group
    if key in GROUPS:
        options = group_options(key, config_dir)
        value = override.value()
        if not isinstance(value, str) or value not in options:
            raise ConfigError(
                f"unknown {key} '{value}' in override '{text}'; available: {', '.join(options)}"
            )
        return
    # Walk the dotted key down the schema: a mapping takes its field names, a fixed-length
    # list its indices (robot.joints.1.upper), so the deepest node that exists is named.
    tp: Any = Config
    parent = ""
    for part in key.split("."):
        if dataclasses.is_dataclass(tp):
            accepted = [f.name for f in dataclasses.fields(tp)]
            following = typing.get_type_hints(tp).get(part)
        elif typing.get_origin(tp) is tuple and Ellipsis not in typing.get_args(tp):
            accepted = [str(i) for i in range(len(typing.get_args(tp)))]
            following = typing.get_args(tp)[0]
        else:
            accepted, following = [], None
        if not accepted:
            raise ConfigError(
                f"unknown key '{key}' in override '{text}'; '{parent}' has no keys: "
                f"expected {parent}=VALUE"
            )
        if part not in accepted:
            where = f"'{parent}'" if parent else "the top level"
            raise ConfigError(
                f"unknown key '{key}' in override '{text}'; {where} accepts: {', '.join(accepted)}"
            )
        tp, parent = following, f"{parent}.{part}" if parent else part


def compose(
    overrides: Iterable[str] = (),
    profile: str | None = None,
    config_dir: str | os.PathLike[str] | None = None,
) -> Config:
    """Compose ``config/`` with Hydra, apply ``overrides`` and return the checked config.

    ``profile`` picks ``config/profile/{profile}.yaml`` (same as the override
    ``profile=NAME``). Raises :class:`ConfigError` with a one-line message on any bad input,
    cross-field rules included.
    """
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    cdir = Path(config_dir or default_config_dir()).resolve()
    if not (cdir / "config.yaml").is_file():
        raise ConfigError(f"config directory {cdir} has no config.yaml")
    overrides = [o for o in overrides if o.strip()]
    if profile is not None:
        overrides = [f"profile={profile}", *overrides]
    for text in overrides:
        _check_override(text, cdir)
    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(cdir), version_base=None):
            composed = hydra_compose(config_name="config", overrides=list(overrides))
        data = OmegaConf.to_container(composed, resolve=True)
    except (HydraException, OmegaConfBaseException) as exc:
        first = str(exc).strip().splitlines()[0]
        raise ConfigError(f"cannot compose the config with {overrides}: {first}") from None
    finally:
        GlobalHydra.instance().clear()
    assert isinstance(data, dict)
    return build(Config, data)


def parse_override_string(text: str | None) -> list[str]:
    """Split Snakemake's ``--config overrides="a=1 b=[1,2]"`` into Hydra overrides."""
    import shlex

    return shlex.split(text or "")


SNAKEMAKE_CONFIG_KEYS = ("profile", "overrides")


def compose_from_snakemake(
    smk_config: Mapping[str, Any], config_dir: str | os.PathLike[str] | None = None
) -> Config:
    """Compose from Snakemake's ``--config profile=NAME overrides="KEY=VALUE ..."``."""
    unknown = sorted(set(smk_config) - set(SNAKEMAKE_CONFIG_KEYS))
    if unknown:
        raise ConfigError(
            f"unknown --config key '{unknown[0]}'; expected profile=NAME and/or "
            'overrides="KEY=VALUE ..."'
        )
    overrides = smk_config.get("overrides")
    if overrides is not None and not isinstance(overrides, str):
        raise ConfigError(
            f"--config overrides={overrides!r}: expected one quoted string of space-separated "
            "Hydra overrides"
        )
    profile = smk_config.get("profile")
    return compose(
        parse_override_string(overrides),
        profile=None if profile is None else str(profile),
        config_dir=config_dir,
    )


def config_yaml(cfg: Config) -> str:
    """The resolved config as YAML text."""
    return yaml.safe_dump(to_dict(cfg), sort_keys=False, default_flow_style=None)


# Keys that say how the work is cut into jobs, not what it computes: no output but timings
# depends on them (tests of each: runs per job in tests/experiments/test_datagen.py and
# tests/test_workflow.py, folds per job and checkpoints in tests/learning/test_trainer.py).
EXECUTION_KEYS = (
    "datagen.runs_per_job",
    "train.folds_per_job",
    "train.checkpoint_minutes",
    "train.compile_cache",
)
# Keys added after results were recorded, with the value that computes what the code did
# before them: a recorded config without one is read with that value.
ADDED_KEYS = {
    "datagen.heading_half_width_deg": 180.0,
    "planner.miqp.decide_from": "measured",
}


def _copied(data: Any) -> Any:
    """A copy of nested mappings as dicts (other values shared)."""
    if isinstance(data, Mapping):
        return {k: _copied(v) for k, v in data.items()}
    return data


def _parent(data: dict[str, Any], key: str) -> tuple[dict[str, Any] | None, str]:
    """The mapping that holds dotted ``key`` in ``data`` (None if a level is missing), and
    the key's last part."""
    *groups, name = key.split(".")
    for group in groups:
        data = data.get(group)
        if not isinstance(data, dict):
            return None, name
    return data, name


def results_config(data: Mapping[str, Any]) -> dict[str, Any]:
    """A resolved config (as :func:`to_dict` or a saved ``config.yaml`` gives it) without
    :data:`EXECUTION_KEYS`: what two runs must share to compute the same outputs. A key of
    :data:`ADDED_KEYS` it lacks gets the value that reproduces the code before the key."""
    kept = _copied(data)
    for key, value in ADDED_KEYS.items():
        parent, name = _parent(kept, key)
        if parent is not None:
            parent.setdefault(name, value)
    for key in EXECUTION_KEYS:
        parent, name = _parent(kept, key)
        if parent is not None:
            parent.pop(name, None)
    return kept


def save_config(cfg: Config, path: str | os.PathLike[str]) -> None:
    """Write the resolved config to ``path`` atomically."""
    write_text(path, config_yaml(cfg))


def load_config(path: str | os.PathLike[str]) -> Config:
    """Read a config written by :func:`save_config` back, with the same checks."""
    with open(path) as handle:
        data = yaml.safe_load(handle)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a YAML mapping of the resolved config")
    return build(Config, data)


__all__ = [
    "EXECUTION_KEYS",
    "PD_TORQUE_MIN_HZ",
    "SCHEMA",
    "Config",
    "ConfigError",
    "Coordinate",
    "DatagenConfig",
    "EvalConfig",
    "EvalSetup",
    "Flag",
    "GaitConfig",
    "HipMount",
    "Integer",
    "JointLimits",
    "MiqpConfig",
    "Number",
    "PlannerConfig",
    "QpConfig",
    "ReportConfig",
    "RobotConfig",
    "SimConfig",
    "StopRule",
    "TrainConfig",
    "WalkLimits",
    "WalkSetup",
    "build",
    "compose",
    "compose_from_snakemake",
    "config_yaml",
    "default_config_dir",
    "eval_setup",
    "group_options",
    "load_config",
    "nearest_milestone",
    "override_value",
    "results_config",
    "save_config",
    "schema_keys",
    "to_dict",
    "walk_setup",
]
