"""Re-export: the pinocchio kinematics moved to ``gac_runtime.model.kinematics`` (this name keeps working)."""

from gac_runtime.model.kinematics import TOOL_FRAME, IKError, Kinematics  # noqa: F401
