"""Re-export: the gain-channel client moved to ``gac_runtime.transport.gain_client`` (this name keeps working)."""

from gac_runtime.transport.gain_client import GainClient  # noqa: F401
