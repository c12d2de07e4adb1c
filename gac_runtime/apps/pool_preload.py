"""What a local pool's worker loads, imported once by the pool's fork server (apps/backends.py) and never elsewhere:
each worker forked from it starts with the trial's modules in memory (MuJoCo, pinocchio, numba) and numba's kernels
loaded, instead of each fresh interpreter importing and loading them again. No torch:
a trial's policy comes loaded from the driver (learning.policy.preload)."""

import signal

from gac_runtime.apps import evaluate  # noqa: F401  (the trials' code)
from gac_runtime.core import kernels

kernels.compile_all()
# the workers are born ignoring Ctrl-C, as spawned ones were (the driver ends them): the fork server hands its children
# the SIGINT disposition it had before its own loop, which is this one
signal.signal(signal.SIGINT, signal.SIG_IGN)
