"""``python -m paperrepro.cost ...``: a profile's job counts and training cost, the same as
``paperrepro cost ...``.

Kept as a module of its own so the documented ``python -m paperrepro.cost`` works; the
command lives in :mod:`paperrepro.apps.cost`.
"""

import sys

from paperrepro.apps.cost import main

if __name__ == "__main__":
    sys.exit(main(prog="paperrepro.cost"))
