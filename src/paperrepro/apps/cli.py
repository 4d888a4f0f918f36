"""``paperrepro COMMAND ...``: the package's one command line.

    paperrepro run [profile=NAME] [KEY=VALUE ...] [-- SNAKEMAKE_ARGS ...]   the workflow
    paperrepro walk method=cm|pm start=[x,y] goal=[x,y] [KEY=VALUE ...]     one walk
    paperrepro campaign pairs=N seed=S [KEY=VALUE ...]                      many seeded walks
    paperrepro cost [profile=NAME] [KEY=VALUE ...]                          jobs and core-hours

Every argument is ``KEY=VALUE``: a command's own option or a Hydra override of the config, in
the config's units (m, s, rad). ``paperrepro COMMAND -h`` lists a command's options. Progress
goes to stderr; bad input stops with one line on stderr and exit code 2.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence

from paperrepro.apps import campaign, cost, run, walk

COMMANDS: dict[str, Callable[..., int]] = {
    "run": run.main,
    "walk": walk.main,
    "campaign": campaign.main,
    "cost": cost.main,
}


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in ("-h", "--help"):
        print(__doc__.strip())
        return 0
    if not args or args[0] not in COMMANDS:
        got = f"command '{args[0]}'" if args else "no command"
        print(
            f"paperrepro: {got}: expected one of {', '.join(COMMANDS)} "
            "(paperrepro COMMAND -h for its options)",
            file=sys.stderr,
        )
        return 2
    name, rest = args[0], args[1:]
    return COMMANDS[name](rest, prog=f"paperrepro {name}")


if __name__ == "__main__":
    sys.exit(main())
