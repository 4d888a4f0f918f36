"""Walk once: ``paperrepro walk method=cm|pm start=[0,0] goal=[0,-0.25] [KEY=VALUE ...]``
(also ``python -m paperrepro.walk ...``).

This command's own options: ``method`` (``cm``, the planner online; ``pm``, the joint models),
``start`` and ``goal`` (m; default ``eval.start`` and ``eval.goal``), ``gui``, and for PM
``epochs`` (the milestone, default the nearest of ``train.epochs`` to ``eval.epochs``) and
``models`` (default ``results/{exp}/models``; the model is ``eval.fold_rule``'s: fold
``eval.fold``, each joint's best fold, or its final model); ``trial=t`` applies evaluation
trial t's seeded perturbation (default: none).
Every other argument is a Hydra override of the experiment's config. Progress goes to stderr,
one line per cycle; the last stdout line is one JSON object with the walk's figures.
"""

from __future__ import annotations

import json
import logging
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field
from pydantic.dataclasses import dataclass

from paperrepro.apps.options import help_asked, parse, refuse, usage
from paperrepro.config import (
    SCHEMA,
    Config,
    ConfigError,
    Coordinate,
    Flag,
    Integer,
    eval_setup,
    nearest_milestone,
)
from paperrepro.experiments.evaluation import make_policy, perturbation, perturbed_walk
from paperrepro.io import log_to_stderr
from paperrepro.learning.backend import configure
from paperrepro.learning.joint_models import ModelFileError
from paperrepro.robot.stance import Robot
from paperrepro.robot.urdf import write_urdf
from paperrepro.sim.walker import WalkResult

log = logging.getLogger(__name__)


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


def _defaults(cfg: Config) -> dict:
    return {
        "method": "cm",
        "start": list(cfg.eval.start),
        "goal": list(cfg.eval.goal),
        "gui": False,
        "epochs": nearest_milestone(cfg.train.epochs, cfg.eval.epochs),
        "models": f"results/{cfg.exp}/models",
        "trial": 0,
    }


def parse_args(argv: Sequence[str]) -> tuple[WalkOptions, Config]:
    """Split the command line into this command's options and config overrides."""
    options, cfg, _ = parse(argv, WalkOptions, _defaults)
    if options.method == "pm" and options.epochs not in cfg.train.epochs:
        raise ConfigError(
            f"epochs={options.epochs}: expected a milestone of train.epochs "
            f"{list(cfg.train.epochs)}"
        )
    return options, cfg


def walk_once(options: WalkOptions, cfg: Config, workdir: Path) -> WalkResult:
    """One walk of ``options.method`` in a fresh world built from ``cfg`` (its URDF written
    into ``workdir``); each cycle logs a progress line."""
    urdf = workdir / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    if options.method == "pm":
        configure(cfg.train.backend, 1)
    setup = eval_setup(cfg)
    robot = Robot.from_config(setup.robot, setup.planner.gait)
    policy = make_policy(setup, robot, options.method, options.models, options.epochs)
    pert = perturbation(setup.eval, "trials", options.trial - 1) if options.trial else None
    start, goal = np.array(options.start), np.array(options.goal)
    return perturbed_walk(setup, robot, policy, urdf, start, goal, pert, gui=options.gui)


def main(argv: Sequence[str] | None = None, prog: str = "paperrepro walk") -> int:
    """``paperrepro walk``; ``prog`` names the command in its error line."""
    args = list(sys.argv[1:] if argv is None else argv)
    if help_asked(args):
        print(usage(__doc__, WalkOptions, defaults=False))  # the config gives them
        return 0
    log_to_stderr()
    try:
        options, cfg = parse_args(args)
    except ConfigError as exc:
        return refuse(prog, exc)
    log.info(
        "walk: method=%s start=%s goal=%s", options.method, list(options.start), list(options.goal)
    )
    with tempfile.TemporaryDirectory(prefix="paperrepro-walk-") as tmp:
        try:
            result = walk_once(options, cfg, Path(tmp))
        except ModelFileError as exc:
            return refuse(prog, exc)
    log.info("walk: %s: %s", result.status, result.reason)
    meta = {"method": options.method, "epochs": options.epochs if options.method == "pm" else None}
    print(json.dumps({**meta, **result.summary().to_dict()}))
    return 0
