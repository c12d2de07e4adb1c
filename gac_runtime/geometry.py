"""Deprecated since 0.2.0 (removed in 0.3): import gac_runtime.core.geometry instead. A re-export that warns."""

import warnings

from gac_runtime.core.geometry import *  # noqa: F401,F403
from gac_runtime.core.geometry import __all__  # noqa: F401

warnings.warn("gac_runtime.geometry is deprecated since 0.2.0 and goes in 0.3: import gac_runtime.core.geometry",
              DeprecationWarning, stacklevel=2)
