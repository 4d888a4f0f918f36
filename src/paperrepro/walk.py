"""Walk once: ``python -m paperrepro.walk method=cm start=[0,0] goal=[0,-0.25] [KEY=VALUE ...]``.

``method``, ``start``, ``goal`` and ``gui`` are this command's own options (start and goal
default to ``eval.start`` and ``eval.goal``); every other argument is a Hydra override of the
experiment's config. Progress goes to stderr, one line per cycle; the last stdout line is one
JSON object with the walk's figures.
"""

from __future__ import annotations

import json
import sys
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from paperrepro.config import Config, ConfigError, build, choice, compose, flag, span
from paperrepro.planning.gait import nominal_stance
from paperrepro.robot.urdf import write_urdf

if TYPE_CHECKING:
    from paperrepro.sim.walker import WalkResult


@dataclass(frozen=True)
class WalkOptions:
    method: str = choice("cm", doc="cm: the planner online")
    start: tuple[float, ...] = span(-100.0, 100.0, length=2, doc="(x, y) m")
    goal: tuple[float, ...] = span(-100.0, 100.0, length=2, doc="(x, y) m")
    gui: bool = flag(doc="open PyBullet's window when a display exists")


OPTION_KEYS = tuple(WalkOptions.__dataclass_fields__)


def parse_args(argv: Sequence[str]) -> tuple[WalkOptions, Config]:
    """Split the command line into this command's options and config overrides."""
    import yaml

    own: dict = {}
    overrides = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if sep and key in OPTION_KEYS:
            own[key] = yaml.safe_load(value)
        elif not sep:
            raise ConfigError(f"argument '{arg}': expected KEY=VALUE")
        else:
            overrides.append(arg)
    cfg = compose(overrides)
    values = {"method": "cm", "start": list(cfg.eval.start), "goal": list(cfg.eval.goal)}
    values["gui"] = False
    values.update(own)
    return build(WalkOptions, values), cfg


def walk_once(options: WalkOptions, cfg: Config, workdir: Path, progress=None) -> WalkResult:
    """One walk of ``options.method`` in a fresh world built from ``cfg``."""
    # PyBullet prints a banner when imported: not before the arguments are known to be good.
    from paperrepro.sim.walker import PlannerPolicy, walk
    from paperrepro.sim.world import World

    urdf = workdir / "robot.urdf"
    write_urdf(cfg.robot, urdf)
    policy = PlannerPolicy(cfg)
    with World(cfg, urdf, gui=options.gui) as world:
        return walk(
            world,
            policy,
            cfg,
            np.array(options.start),
            np.array(options.goal),
            nominal_stance(cfg).angles,
            progress=progress,
        )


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
        result = walk_once(options, cfg, Path(tmp), lambda line: print(line, file=sys.stderr))
    print(f"walk: {result.status}: {result.reason}", file=sys.stderr)
    print(json.dumps({"method": options.method, **result.summary()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
