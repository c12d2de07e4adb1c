"""A Universal Robots e-Series arm over RTDE, through ur_rtde (the 'ur' extra); its settings in ``config``."""

from gac_runtime.robots.ur.config import UrConfig

__all__ = ["UrConfig"]
