"""Layer: the loop (pacing, explicit phases, per-section timing) and its session (signals, gc, recording, summary).

``gac_runtime.runtime`` keeps the names users imported when it was one module.
"""

from gac_runtime.control.safety import SafetyConfig, WorkspaceConfig
from gac_runtime.control.stop import FAULT_REASONS, StopReason
from gac_runtime.runtime.config import LinkConfig, LoopConfig, PolicyConfig, RecordConfig, RunConfig, load_run_config
from gac_runtime.runtime.episode import Episode, Phase
from gac_runtime.runtime.loop import Runtime, make_robot
from gac_runtime.runtime.summary import Progress, RunSummary

__all__ = ["FAULT_REASONS", "Episode", "LinkConfig", "LoopConfig", "Phase", "PolicyConfig", "Progress", "RecordConfig", "RunConfig",
           "RunSummary", "Runtime", "SafetyConfig", "StopReason", "WorkspaceConfig", "load_run_config", "make_robot"]
