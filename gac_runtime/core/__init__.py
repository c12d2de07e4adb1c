"""Layer 1, numpy only: SE(3) geometry, the action-to-gain mapping, limits and DLS, the admittance laws."""
