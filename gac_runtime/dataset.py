"""Deprecated since 0.2.0 (removed in 0.3): import gac_runtime.data.dataset instead. A re-export that warns."""

import warnings

from gac_runtime.data.dataset import *  # noqa: F401,F403
from gac_runtime.data.dataset import Dataset, DatasetError, Episode, export_npz, verify  # noqa: F401

warnings.warn("gac_runtime.dataset is deprecated since 0.2.0 and goes in 0.3: import gac_runtime.data.dataset",
              DeprecationWarning, stacklevel=2)
