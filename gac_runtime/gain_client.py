"""Deprecated since 0.2.0 (removed in 0.3): import gac_runtime.transport.gain_client instead. A re-export that warns."""

import warnings

from gac_runtime.transport.gain_client import GainClient  # noqa: F401

warnings.warn("gac_runtime.gain_client is deprecated since 0.2.0 and goes in 0.3: import gac_runtime.transport.gain_client",
              DeprecationWarning, stacklevel=2)
