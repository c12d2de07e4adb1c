"""Deprecated since 0.2.0 (removed in 0.3): import gac_runtime.model.kinematics instead. A re-export that warns."""

import warnings

from gac_runtime.model.kinematics import TOOL_FRAME, IKError, Kinematics  # noqa: F401

warnings.warn("gac_runtime.kinematics is deprecated since 0.2.0 and goes in 0.3: import gac_runtime.model.kinematics",
              DeprecationWarning, stacklevel=2)
