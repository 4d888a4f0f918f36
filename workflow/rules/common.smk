# Configuration: composed once at parse time from Snakemake's own --config.
import sys
from pathlib import Path

from paperrepro.config import ConfigError, compose_from_snakemake, to_dict, walk_setup

try:
    CFG = compose_from_snakemake(config, config_dir=Path(workflow.basedir) / "config")
except ConfigError as exc:
    # One line, before any job starts.
    print(f"paperrepro: config error: {exc}", file=sys.stderr)
    sys.exit(1)

OUT = f"results/{CFG.exp}"


rule resolved_config:
    output:
        config=f"{OUT}/config.yaml",
    params:
        cfg=to_dict(CFG),
    log:
        f"{OUT}/logs/resolved_config.log",
    script:
        "../scripts/resolved_config.py"
