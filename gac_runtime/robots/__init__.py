"""Layer: the ``Robot`` interface and one folder per link (config beside implementation), built by a lazy factory.

``make_robot`` imports only the chosen link: driving a UDP robot never imports MuJoCo. The robot models live in
``gac_runtime.model``; ``RobotDescription``, ``LRMATE200ID7L`` and ``get_robot`` are re-exported here, where
users have always imported them.
"""

from gac_runtime.model.description import RobotDescription
from gac_runtime.model.lrmate200id7l import LRMATE200ID7L
from gac_runtime.model.registry import get_robot

__all__ = ["RobotDescription", "LRMATE200ID7L", "get_robot"]
