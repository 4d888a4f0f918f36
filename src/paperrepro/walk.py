"""``python -m paperrepro.walk ...``: one walk, the same as ``paperrepro walk ...``.

Kept as a module of its own so the documented ``python -m paperrepro.walk`` works; the command
lives in :mod:`paperrepro.apps.walk`.
"""

import sys

from paperrepro.apps.walk import main

if __name__ == "__main__":
    sys.exit(main(prog="paperrepro.walk"))
