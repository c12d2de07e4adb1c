"""Deprecated since 0.2.0 (removed in 0.3): import gac_runtime.core.mapping instead. A re-export that warns."""

import warnings

from gac_runtime.core.mapping import PAPER_MAPPING, ActionMapping  # noqa: F401

warnings.warn("gac_runtime.gains is deprecated since 0.2.0 and goes in 0.3: import gac_runtime.core.mapping",
              DeprecationWarning, stacklevel=2)
