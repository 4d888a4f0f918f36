"""Run the workflow: ``paperrepro run [profile=NAME] [KEY=VALUE ...] [-- SNAKEMAKE_ARGS ...]``.

Checks the overrides first (a bad one stops here with one line), then runs
``snakemake --config profile=NAME overrides="KEY=VALUE ..."`` from the repository, with
``-c2 all`` unless Snakemake arguments follow ``--``. The command it runs is logged to stderr.
"""

from __future__ import annotations

import logging
import shlex
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from paperrepro.apps.options import help_asked, refuse, split, usage
from paperrepro.config import ConfigError, compose, default_config_dir
from paperrepro.io import log_to_stderr

log = logging.getLogger(__name__)


def snakemake_command(argv: Sequence[str]) -> list[str]:
    """The Snakemake command line for ``argv`` (after the overrides are checked)."""
    split_at = argv.index("--") if "--" in argv else len(argv)
    _, overrides = split(argv[:split_at])
    snakemake_args = list(argv[split_at + 1 :]) or ["-c2", "all"]
    # The Snakefile takes the profile as its own --config key, the rest as one string.
    profile = None
    rest = []
    for item in overrides:
        if item.startswith("profile="):
            profile = item.removeprefix("profile=")
        else:
            rest.append(item)
    cfg = compose(rest, profile=profile)
    snakemake = shutil.which("snakemake", path=str(Path(sys.executable).parent))
    command = [snakemake or "snakemake", *snakemake_args, "--config", f"profile={cfg.profile}"]
    if rest:
        command.append("overrides=" + " ".join(shlex.quote(o) for o in rest))
    return command


def main(argv: Sequence[str] | None = None, prog: str = "paperrepro run") -> int:
    """``paperrepro run``; ``prog`` names the command in its error line."""
    args = list(sys.argv[1:] if argv is None else argv)
    if help_asked(args):
        print(usage(__doc__))
        return 0
    log_to_stderr()
    try:
        command = snakemake_command(args)
    except ConfigError as exc:
        return refuse(prog, exc)
    log.info("%s: %s", prog, shlex.join(command))
    return subprocess.call(command, cwd=default_config_dir().parent)
