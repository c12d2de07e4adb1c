"""Re-export: the action-to-gain mapping h(a) moved to ``gac_runtime.core.mapping`` (this name keeps working)."""

from gac_runtime.core.mapping import PAPER_MAPPING, ActionMapping  # noqa: F401
