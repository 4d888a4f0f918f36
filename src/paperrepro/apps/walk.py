"""Walk once: ``python -m paperrepro.walk method=cm|pm start=[0,0] goal=[0,-0.25] [KEY=VALUE ...]``.

This command's own options: ``method`` (``cm``, the planner online; ``pm``, the joint models),
``start`` and ``goal`` (default ``eval.start`` and ``eval.goal``), ``gui``, and for PM
``epochs`` (the milestone, default the nearest of ``train.epochs`` to ``eval.epochs``) and
``models`` (default ``results/{exp}/models``; the fold is ``eval.fold_rule`` and
``eval.fold``); ``trial=t`` applies evaluation trial t's seeded perturbation (default: none).
Every other argument is a Hydra override of the experiment's config. Progress goes to stderr,
one line per cycle; the last stdout line is one JSON object with the walk's figures.
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field
from pydantic.dataclasses import dataclass

from paperrepro.config import (
    SCHEMA,
    Config,
    ConfigError,
    Coordinate,
    Flag,
    Integer,
    build,
    compose,
    eval_setup,
    nearest_milestone,
    override_value,
)
from paperrepro.experiments.evaluation import make_policy, perturbation, perturbed_walk
from paperrepro.learning.backend import configure
from paperrepro.learning.joint_models import ModelFileError
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import write_urdf
from paperrepro.sim.walker import WalkResult


@dataclass(frozen=True, config=SCHEMA)
class WalkOptions:
    """This command's own options, checked like the config (one-line errors)."""

    method: Literal["cm", "pm"] = Field(description="cm: the planner online; pm: the models")
    start: tuple[Coordinate, Coordinate] = Field(description="(x, y) m")
    goal: tuple[Coordinate, Coordinate] = Field(description="(x, y) m")
    gui: Flag = Field(description="open PyBullet's window when a display exists")
    epochs: Integer = Field(default=1, ge=1, le=100000, description="PM: a train.epochs milestone")
    trial: Integer = Field(default=0, ge=0, le=1000, description="trial t's perturbation (0: none)")
    models: str = Field(default="", description="PM: the models directory")


OPTION_KEYS = tuple(WalkOptions.__dataclass_fields__)


def parse_args(argv: Sequence[str]) -> tuple[WalkOptions, Config]:
    """Split the command line into this command's options and config overrides."""
    own: dict = {}
    overrides = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if sep and key in OPTION_KEYS:
            # Hydra's grammar, as for the overrides: [1e-1,0] is two numbers; a path is text.
            own[key] = value if key == "models" else override_value(arg)
        elif not sep:
            raise ConfigError(f"argument '{arg}': expected KEY=VALUE")
        else:
            overrides.append(arg)
    cfg = compose(overrides)
    values = {
        "method": "cm",
        "start": list(cfg.eval.start),
        "goal": list(cfg.eval.goal),
        "gui": False,
        "epochs": nearest_milestone(cfg.train.epochs, cfg.eval.epochs),
        "models": f"results/{cfg.exp}/models",
        "trial": 0,
    }
    values.update(own)
    options = build(WalkOptions, values)
    if options.method == "pm" and options.epochs not in cfg.train.epochs:
        raise ConfigError(
            f"epochs={options.epochs}: expected a milestone of train.epochs "
            f"{list(cfg.train.epochs)}"
        )
    return options, cfg


def walk_once(options: WalkOptions, cfg: Config, workdir: Path, progress=None) -> WalkResult:
    """One walk of ``options.method`` in a fresh world built from ``cfg``."""
    urdf = workdir / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    if options.method == "pm":
        configure(cfg.train.backend, 1)
    setup = eval_setup(cfg)
    robot = Robot.from_config(setup.robot, setup.planner.gait)
    policy = make_policy(setup, robot, options.method, options.models, options.epochs)
    pert = perturbation(setup.eval, "trials", options.trial - 1) if options.trial else None
    return perturbed_walk(
        setup, robot, policy, urdf, np.array(options.start), np.array(options.goal), pert,
        progress=progress, gui=options.gui,
    )  # fmt: skip


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    try:
        options, cfg = parse_args(args)
    except ConfigError as exc:
        print(f"paperrepro.walk: {exc}", file=sys.stderr)
        return 2
    print(
        f"walk: method={options.method} start={list(options.start)} goal={list(options.goal)}",
        file=sys.stderr,
    )
    with tempfile.TemporaryDirectory(prefix="paperrepro-walk-") as tmp:
        try:
            result = walk_once(options, cfg, Path(tmp), lambda line: print(line, file=sys.stderr))
        except ModelFileError as exc:
            print(f"paperrepro.walk: {exc}", file=sys.stderr)
            return 2
    print(f"walk: {result.status}: {result.reason}", file=sys.stderr)
    meta = {"method": options.method, "epochs": options.epochs if options.method == "pm" else None}
    print(json.dumps({**meta, **result.summary().to_dict()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
