"""Write the resolved config of the experiment (results/{exp}/config.yaml)."""

import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from snakemake.script import snakemake

sys.stderr = open(snakemake.log[0], "w")  # the log stays open for the whole job

from paperrepro.config import Config, build, save_config  # noqa: E402

save_config(build(Config, snakemake.params.cfg), snakemake.output.config)
