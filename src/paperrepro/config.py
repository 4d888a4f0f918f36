"""Typed configuration: the schema of ``config/`` and ``compose(overrides)``.

Hydra composes the YAML tree in ``config/`` (groups robot, planner, sim, datagen, train, eval,
report, and a profile that sets the experiment's name and adjusts the rest); the result is
then checked against the frozen dataclasses below, field by field. Every field has a type and
either a checked range or a set of allowed values, and every error is one line naming the
key, the value it got and what it accepts.

The values live in the YAML files; the dataclasses hold only types and checks, so there is
one place for each.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import typing
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import MISSING, dataclass, field
from pathlib import Path
from typing import Any, TypeVar

import yaml

from paperrepro.io import write_text

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration value or override that the schema does not accept (one-line message)."""


# --------------------------------------------------------------------------- field helpers


def span(
    lo: float, hi: float, *, length: int | None = None, doc: str = "", default: Any = MISSING
) -> Any:
    """A field whose value (or each element, for tuples) lies in the closed range [lo, hi]."""
    return field(default=default, metadata={"range": (lo, hi), "length": length, "doc": doc})


def choice(*allowed: str, doc: str = "") -> Any:
    """A field whose value is one of ``allowed``."""
    return field(metadata={"choices": allowed, "doc": doc})


def name(doc: str = "") -> Any:
    """A free identifier: letters, digits, '-' and '_' only (it becomes a directory name)."""
    return field(metadata={"identifier": True, "doc": doc})


def flag(doc: str = "") -> Any:
    """A boolean field."""
    return field(metadata={"doc": doc})


# --------------------------------------------------------------------------- schema


@dataclass(frozen=True)
class HipMount:
    """One row of Table 2: the first joint's attachment O_i in the body frame."""

    x: float = span(-1.0, 1.0, doc="X_i (m)")
    y: float = span(-1.0, 1.0, doc="Y_i (m)")
    theta_z_deg: float = span(-180.0, 180.0, doc="theta_Zi as printed in Table 2 (deg)")


@dataclass(frozen=True)
class JointLimits:
    """Limits of one joint kind (coxa j1, femur j2 or tibia j3), applied to all four legs."""

    lower: float = span(-math.pi, math.pi, doc="rad")
    upper: float = span(-math.pi, math.pi, doc="rad")
    effort: float = span(0.01, 1000.0, doc="largest motor torque (N m)")
    velocity: float = span(0.01, 100.0, doc="largest joint speed (rad/s)")


@dataclass(frozen=True)
class RobotConfig:
    """The sprawling quadruped: Tables 1-2 plus the physical values the paper leaves out."""

    link_lengths: tuple[float, ...] = span(0.01, 1.0, length=3, doc="L1, L2, L3 (m), Table 1")
    hips: tuple[HipMount, ...] = field(metadata={"length": 4, "doc": "Table 2, legs 1-4"})
    mounting: str = choice("radial", "printed", doc="how theta_Zi is read, docs/decisions.md")
    body_mass: float = span(0.1, 100.0, doc="kg")
    body_size: tuple[float, ...] = span(0.01, 2.0, length=3, doc="box x, y, z (m)")
    link_masses: tuple[float, ...] = span(0.001, 10.0, length=3, doc="coxa, femur, tibia (kg)")
    link_radius: float = span(0.001, 0.1, doc="capsule radius of the leg links (m)")
    foot_radius: float = span(0.001, 0.1, doc="sphere at the end of L3 (m)")
    foot_mass: float = span(0.001, 1.0, doc="kg")
    joints: tuple[JointLimits, ...] = field(metadata={"length": 3, "doc": "j1, j2, j3"})
    lateral_friction: float = span(0.0, 5.0, doc="foot-ground Coulomb coefficient")
    spinning_friction: float = span(0.0, 1.0, doc="PyBullet spinning friction of the feet")
    rolling_friction: float = span(0.0, 1.0, doc="PyBullet rolling friction of the feet")


@dataclass(frozen=True)
class GaitConfig:
    """The crawl gait: one leg swings at a time, four iterations (leg steps) per cycle."""

    samples_per_iteration: int = span(4, 1000, doc="control samples per leg step (paper: 60)")
    control_rate_hz: float = span(1.0, 1000.0, doc="control samples per second")
    hip_height: float = span(0.02, 0.5, doc="nominal hip height above the ground (m)")
    foot_reach: float = span(0.0, 0.5, doc="nominal foot distance beyond L1 from the hip (m)")
    swing_height: float = span(0.0, 0.2, doc="apex of the swing foot above the ground (m)")
    stride_max: float = span(0.0, 0.5, doc="largest body displacement per cycle (m)")


@dataclass(frozen=True)
class QpConfig:
    """The COM quadratic programs."""

    zmp_margin: float = span(0.0, 0.2, doc="ZMP distance kept from the support edges (m)")
    zmp_samples_per_segment: int = span(2, 1000, doc="ZMP check samples per spline segment")


@dataclass(frozen=True)
class MiqpConfig:
    """The discrete choices of each cycle, enumerated exactly (one QP per assignment)."""

    stride_fractions: tuple[float, ...] = span(0.01, 1.0, doc="strides, of the largest one")
    shift_samples: tuple[int, ...] = span(1, 999, doc="four-leg shift samples per leg step")
    progress_weight: float = span(0.0, 1e6, doc="weight of the distance left (m/s^3)")


@dataclass(frozen=True)
class PlannerConfig:
    gait: GaitConfig
    qp: QpConfig
    miqp: MiqpConfig


@dataclass(frozen=True)
class SimConfig:
    """The PyBullet world shared by data generation and evaluation."""

    physics_hz: float = span(60.0, 10000.0, doc="physics steps per second")
    gravity: float = span(0.0, 20.0, doc="m/s^2")
    solver_iterations: int = span(1, 1000, doc="PyBullet constraint-solver iterations per step")
    actuator: str = choice("position", "pd_torque", doc="joint actuator model")
    position_gain: float = span(0.0, 10.0, doc="PyBullet position-control gain")
    velocity_gain: float = span(0.0, 10.0, doc="PyBullet velocity-control gain")
    friction_anchor: bool = flag(doc="anchor stance feet against creep")
    friction_erp: float = span(
        0.0, 1.0, doc="share of a friction anchor's drift corrected per step"
    )


@dataclass(frozen=True)
class DatagenConfig:
    """Seeded start/goal pairs walked by the conventional method to make the dataset."""

    runs: int = span(1, 100000, doc="number of walks (paper: 400)")
    seed: int = span(0, 2**31 - 1, doc="seed of the start/goal generator")
    min_distance: float = span(0.0, 10.0, doc="smallest start-goal distance (m)")
    max_distance: float = span(0.0, 10.0, doc="largest start-goal distance (m)")


@dataclass(frozen=True)
class TrainConfig:
    """Twelve per-joint MLPs (Table 4) over an epoch sweep with RepeatedKFold."""

    backend: str = choice("jax", "tensorflow", doc="Keras 3 backend")
    epochs: tuple[int, ...] = span(1, 100000, doc="epoch milestones, increasing")
    batch_size: int = span(1, 65536, doc="paper: 1")
    learning_rate: float = span(1e-7, 1.0, doc="Adam step size (Keras default 0.001)")
    n_splits: int = span(2, 100, doc="RepeatedKFold folds per repeat")
    n_repeats: int = span(1, 1000, doc="RepeatedKFold repeats (paper: 240)")
    random_state: int = span(0, 2**31 - 1, doc="RepeatedKFold seed (paper: 1)")
    seed: int = span(0, 2**31 - 1, doc="weight initialisation and shuffle seed")


@dataclass(frozen=True)
class WalkLimits:
    """The part of ``eval`` every walk obeys: the evaluation walk and Algorithm 1's stop rules.

    The other ``eval`` keys (trials, perturbations, models, held-out pairs) concern the
    evaluations alone, so the dataset's walks do not depend on them.
    """

    start: tuple[float, ...] = span(-100.0, 100.0, length=2, doc="start (x, y) (m)")
    goal: tuple[float, ...] = span(-100.0, 100.0, length=2, doc="goal (x, y) (m)")
    stop_distance: float = span(0.0, 10.0, doc="reached when |G - S| is below this (m)")
    time_limit: float = span(1.0, 100000.0, doc="simulated seconds before giving up")
    fall_angle: float = span(0.05, 3.1, doc="|roll| or |pitch| that counts as a fall (rad)")
    fall_height: float = span(0.0, 1.0, doc="body height below which the robot fell (m)")


@dataclass(frozen=True)
class EvalConfig(WalkLimits):
    """Walking evaluations of the planner (CM) and the learned policy (PM)."""

    trials: int = span(1, 1000, doc="walks per method and epoch milestone")
    seed: int = span(0, 2**31 - 1, doc="seed of the trial perturbations")
    jitter_xy: float = span(0.0, 0.1, doc="sd of the start's offset per axis (m)")
    jitter_joints: float = span(0.0, 0.2, doc="sd of the initial joint angles' offsets (rad)")
    target_noise: float = span(0.0, 0.2, doc="sd of the noise on every joint target (rad)")
    epochs: int = span(1, 100000, doc="PM milestone of Table 5 and the held-out set (nearest)")
    fold_rule: str = choice("fixed", "best", doc="fixed: fold eval.fold; best: lowest RMSE")
    fold: int = span(0, 100000, doc="the fold serving every joint under fold_rule=fixed")
    heldout_pairs: int = span(0, 10000, doc="held-out start/goal pairs walked by CM and PM")
    heldout_seed: int = span(0, 2**31 - 1, doc="their stream; must differ from datagen.seed")


@dataclass(frozen=True)
class ReportConfig:
    """Figures, tables and the reproduction report."""

    dpi: int = span(50, 600, doc="figure resolution")
    relative_tolerance: float = span(0.0, 10.0, doc="|ours - paper| / |paper| for a match")
    gif_fps: int = span(1, 60, doc="frames per second of the PM walk's animation")
    gif_width: int = span(64, 1920, doc="its width (px)")
    gif_height: int = span(48, 1080, doc="its height (px)")


@dataclass(frozen=True)
class Config:
    """The whole experiment."""

    exp: str = name(doc="experiment name: outputs go to results/{exp}/")
    profile: str = name(doc="the profile that composed this config")
    seed: int = span(0, 2**31 - 1, doc="global seed")
    robot: RobotConfig = field(metadata={"doc": "config/robot/"})
    planner: PlannerConfig = field(metadata={"doc": "config/planner/"})
    sim: SimConfig = field(metadata={"doc": "config/sim/"})
    datagen: DatagenConfig = field(metadata={"doc": "config/datagen/"})
    train: TrainConfig = field(metadata={"doc": "config/train/"})
    eval: EvalConfig = field(metadata={"doc": "config/eval/"})
    report: ReportConfig = field(metadata={"doc": "config/report/"})

    def __post_init__(self) -> None:
        _check_relations(self)


@dataclass(frozen=True)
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

    def __post_init__(self) -> None:
        _check_walk(self)


def walk_setup(cfg: Config) -> WalkSetup:
    """The walking part of ``cfg``."""
    limits = {f.name: getattr(cfg.eval, f.name) for f in dataclasses.fields(WalkLimits)}
    return WalkSetup(cfg.robot, cfg.planner, cfg.sim, WalkLimits(**limits))


@dataclass(frozen=True)
class EvalSetup:
    """The part of the config the evaluation walks depend on (:class:`Config` has the same
    attributes): the walking part, the whole ``eval`` group, and ``datagen``, whose runs the
    held-out pairs must avoid."""

    robot: RobotConfig
    planner: PlannerConfig
    sim: SimConfig
    eval: EvalConfig
    datagen: DatagenConfig

    def __post_init__(self) -> None:
        _check_walk(self)
        _check_heldout(self)


def eval_setup(cfg: Config) -> EvalSetup:
    """The evaluation part of ``cfg``."""
    return EvalSetup(cfg.robot, cfg.planner, cfg.sim, cfg.eval, cfg.datagen)


def nearest_milestone(milestones: Sequence[int], epochs: int) -> int:
    """The milestone of ``train.epochs`` closest to ``epochs`` (the larger on a tie)."""
    return min(milestones, key=lambda m: (abs(m - epochs), -m))


PD_TORQUE_MIN_HZ = 240.0


def _check_walk(cfg: Config | WalkSetup) -> None:
    """Checks that span more than one field of the walking part."""
    for k, joint in enumerate(cfg.robot.joints, start=1):
        if joint.lower >= joint.upper:
            raise ConfigError(
                f"robot.joints[{k - 1}] (j{k}): lower={joint.lower} is not below "
                f"upper={joint.upper}; expected lower < upper"
            )
    per_step = cfg.planner.gait.samples_per_iteration
    shifts = cfg.planner.miqp.shift_samples
    if not shifts or max(shifts) >= per_step:
        raise ConfigError(
            f"planner.miqp.shift_samples={list(shifts)}: expected a non-empty list of values "
            f"below planner.gait.samples_per_iteration={per_step} (the rest of a step swings)"
        )
    if not cfg.planner.miqp.stride_fractions:
        raise ConfigError("planner.miqp.stride_fractions=[]: expected at least one stride")
    if cfg.sim.actuator == "pd_torque" and cfg.sim.physics_hz < PD_TORQUE_MIN_HZ:
        # Explicit torques once per step: the PD loop is stable only for small enough steps
        # (docs/decisions.md); at 180 Hz 4 of 20 walks fell.
        raise ConfigError(
            f"sim.physics_hz={cfg.sim.physics_hz:g} with sim.actuator=pd_torque: expected "
            f"sim.physics_hz >= {PD_TORQUE_MIN_HZ:g}, where its PD gains are stable"
        )


def _check_heldout(cfg: Config | EvalSetup) -> None:
    if cfg.eval.heldout_pairs and cfg.eval.heldout_seed == cfg.datagen.seed:
        raise ConfigError(
            f"eval.heldout_seed={cfg.eval.heldout_seed}: expected a seed other than "
            f"datagen.seed={cfg.datagen.seed}, or the held-out pairs would be training runs"
        )


def _check_relations(cfg: Config) -> None:
    """Checks that span more than one field."""
    _check_walk(cfg)
    if cfg.datagen.min_distance > cfg.datagen.max_distance:
        raise ConfigError(
            f"datagen.min_distance={cfg.datagen.min_distance}: expected at most "
            f"datagen.max_distance={cfg.datagen.max_distance}"
        )
    epochs = cfg.train.epochs
    if not epochs or any(b <= a for a, b in itertools.pairwise(epochs)):
        raise ConfigError(f"train.epochs={list(epochs)}: expected a non-empty increasing list")
    _check_heldout(cfg)
    folds = cfg.train.n_splits * cfg.train.n_repeats
    if cfg.eval.fold >= folds:
        raise ConfigError(
            f"eval.fold={cfg.eval.fold}: expected a fold below train.n_splits * "
            f"train.n_repeats = {folds}"
        )


# --------------------------------------------------------------------------- building


def _describe(tp: Any, meta: Mapping[str, Any]) -> str:
    """What a field accepts, in words, for error messages."""
    origin = typing.get_origin(tp)
    if origin is tuple:
        (elem,) = {a for a in typing.get_args(tp) if a is not Ellipsis}
        n = meta.get("length")
        inner = _describe(elem, {k: v for k, v in meta.items() if k != "length"})
        return f"a list of {n or 'any number of'} items, each {inner}"
    if dataclasses.is_dataclass(tp):
        return f"a mapping with keys {', '.join(f.name for f in dataclasses.fields(tp))}"
    if "choices" in meta:
        return "one of " + ", ".join(repr(c) for c in meta["choices"])
    base = {bool: "a boolean", int: "an integer", float: "a number", str: "a string"}[tp]
    if meta.get("range"):
        lo, hi = meta["range"]
        return f"{base} in [{lo:g}, {hi:g}]"
    if meta.get("identifier"):
        return "an identifier (letters, digits, '-', '_')"
    return base


def _convert(value: Any, tp: Any, meta: Mapping[str, Any], key: str) -> Any:
    """Check ``value`` against the type and metadata of the field at ``key``; return it typed."""

    def bad() -> ConfigError:
        return ConfigError(f"{key}={value!r}: expected {_describe(tp, meta)}")

    origin = typing.get_origin(tp)
    if origin is tuple:
        elem = typing.get_args(tp)[0]
        if isinstance(value, str | bytes) or not isinstance(value, Sequence):
            raise bad()
        n = meta.get("length")
        if n is not None and len(value) != n:
            raise bad()
        elem_meta = {k: v for k, v in meta.items() if k != "length"}
        return tuple(_convert(v, elem, elem_meta, f"{key}[{i}]") for i, v in enumerate(value))
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise bad()
        return build(tp, value, key)
    if tp is bool:
        if not isinstance(value, bool):
            raise bad()
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise bad()
        out: Any = value
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise bad()
        out = float(value)
        if not math.isfinite(out):
            raise bad()
    elif tp is str:
        if not isinstance(value, str):
            raise bad()
        out = value
        if "choices" in meta and value not in meta["choices"]:
            raise bad()
        if meta.get("identifier") and not (
            value and value.replace("-", "").replace("_", "").isalnum()
        ):
            raise bad()
    else:  # pragma: no cover - schema authoring error
        raise TypeError(f"unsupported schema type {tp!r} at {key}")
    if meta.get("range"):
        lo, hi = meta["range"]
        if not lo <= out <= hi:
            raise bad()
    return out


def build(cls: type[T], data: Mapping[str, Any], path: str = "") -> T:
    """Build the dataclass ``cls`` from a plain mapping, checking every key and value.

    ``path`` is the dotted key of ``data`` inside the whole config, for error messages.
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    prefix = f"{path}." if path else ""
    unknown = sorted(set(data) - set(fields))
    if unknown:
        where = f"'{path}'" if path else "the top level"
        raise ConfigError(
            f"unknown key '{prefix}{unknown[0]}'; {where} accepts: {', '.join(fields)}"
        )
    values = {}
    for fname, f in fields.items():
        if fname not in data:
            raise ConfigError(
                f"missing key '{prefix}{fname}': expected {_describe(hints[fname], f.metadata)}"
            )
        values[fname] = _convert(data[fname], hints[fname], f.metadata, prefix + fname)
    return cls(**values)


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


def _check_override(text: str, config_dir: Path) -> None:
    """Reject an override whose key the schema does not know, before Hydra sees it."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    try:
        (override,) = OverridesParser.create().parse_overrides([text])
    except HydraException as exc:
        raise ConfigError(
            f"cannot parse override '{text}': expected KEY=VALUE with a dotted KEY "
            f"({str(exc).splitlines()[0]})"
        ) from None
    key = override.key_or_group
    if not key:
        raise ConfigError(f"cannot parse override '{text}': expected KEY=VALUE with a dotted KEY")
    if override.is_delete() or override.is_add() or override.is_force_add():
        raise ConfigError(
            f"override '{text}': adding or deleting keys is not supported; expected KEY=VALUE"
        )
    if key in GROUPS:
        options = group_options(key, config_dir)
        value = override.value()
        if not isinstance(value, str) or value not in options:
            raise ConfigError(
                f"unknown {key} '{value}' in override '{text}'; available: {', '.join(options)}"
            )
        return
    keys = schema_keys()
    if key not in keys:
        parent = key.rpartition(".")[0]
        while parent and parent not in keys:  # name the deepest node that does exist
            parent = parent.rpartition(".")[0]
        accepted = [k.rpartition(".")[2] for k in keys if k.rpartition(".")[0] == parent]
        where = f"'{parent}'" if parent else "the top level"
        raise ConfigError(
            f"unknown key '{key}' in override '{text}'; {where} accepts: {', '.join(accepted)}"
        )


def compose(
    overrides: Iterable[str] = (),
    profile: str | None = None,
    config_dir: str | os.PathLike[str] | None = None,
) -> Config:
    """Compose ``config/`` with Hydra, apply ``overrides`` and return the checked config.

    ``profile`` picks ``config/profile/{profile}.yaml`` (same as the override
    ``profile=NAME``). Raises :class:`ConfigError` with a one-line message on any bad input.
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
    "Config",
    "ConfigError",
    "DatagenConfig",
    "EvalConfig",
    "EvalSetup",
    "GaitConfig",
    "HipMount",
    "JointLimits",
    "MiqpConfig",
    "PlannerConfig",
    "QpConfig",
    "ReportConfig",
    "RobotConfig",
    "SimConfig",
    "TrainConfig",
    "WalkLimits",
    "WalkSetup",
    "build",
    "compose",
    "compose_from_snakemake",
    "config_yaml",
    "eval_setup",
    "load_config",
    "nearest_milestone",
    "save_config",
    "to_dict",
    "walk_setup",
]
