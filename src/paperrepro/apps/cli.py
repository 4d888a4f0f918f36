"""``paperrepro``: run the workflow with Hydra overrides given natively.

    paperrepro [profile=NAME] [KEY=VALUE ...] [-- SNAKEMAKE_ARGS ...]

checks the overrides first (a bad one stops here with one line), then runs
``snakemake --config profile=NAME overrides="KEY=VALUE ..."`` from the repository, with
``-c2 all`` unless Snakemake arguments follow ``--``.
"""

from __future__ import annotations

import shlex
import shutil
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from paperrepro.config import ConfigError, compose, default_config_dir


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    split = args.index("--") if "--" in args else len(args)
    overrides, snakemake_args = args[:split], args[split + 1 :] or ["-c2", "all"]
    profile = None
    rest = []
    for item in overrides:
        if item.startswith("profile="):
            profile = item.removeprefix("profile=")
        else:
            rest.append(item)
    try:
        cfg = compose(rest, profile=profile)
    except ConfigError as exc:
        print(f"paperrepro: config error: {exc}", file=sys.stderr)
        return 2
    repo = default_config_dir().parent
    snakemake = shutil.which("snakemake", path=str(Path(sys.executable).parent))
    command = [snakemake or "snakemake", *snakemake_args, "--config", f"profile={cfg.profile}"]
    if rest:
        command.append("overrides=" + " ".join(shlex.quote(o) for o in rest))
    print("paperrepro: " + shlex.join(command), file=sys.stderr)
    return subprocess.call(command, cwd=repo)


if __name__ == "__main__":
    sys.exit(main())
