"""Re-export: reading recordings moved to ``gac_runtime.data.dataset`` (this name keeps working)."""

from gac_runtime.data.dataset import *  # noqa: F401,F403
from gac_runtime.data.dataset import Dataset, DatasetError, Episode, export_npz, verify  # noqa: F401
