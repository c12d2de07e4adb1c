"""Re-export: SE(3) geometry moved to ``gac_runtime.core.geometry`` (this name keeps working)."""

from gac_runtime.core.geometry import *  # noqa: F401,F403
from gac_runtime.core.geometry import __all__  # noqa: F401
