"""paperrepro: reproduction of supervised MLP joint models for a 12-DoF sprawling quadruped."""

import importlib.util
import sys

from paperrepro.kernels import pin

__version__ = "0.1.0"

# PIQP's, OpenBLAS's and numpy's kernels the same on every CPU with AVX2, AVX-512 or not
# (paperrepro.kernels): before anything of the package imports numpy or PIQP.
pin()

# qpsolvers probes its jaxopt backend by importing jax.numpy before jaxopt; with JAX installed
# (the Keras backend) and jaxopt not, that costs about 1 s per process for a backend that then
# fails to load anyway. Every workflow job is a fresh process, so skip the probe when jaxopt
# is absent: the set of available solvers is the same either way.
if importlib.util.find_spec("jaxopt") is None:
    sys.modules.setdefault("qpsolvers.solvers.jaxopt_osqp_", None)  # type: ignore[arg-type]
