"""Generate the robot's URDF from the robot config (results/{exp}/robot/robot.urdf)."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.config import RobotConfig, build  # noqa: E402
from paperrepro.robot.urdf import write_urdf  # noqa: E402

write_urdf(build(RobotConfig, snakemake.params.robot, "robot"), snakemake.output.urdf)
