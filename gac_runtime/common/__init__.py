"""Layer 0: what every other layer may use: errors, typed config loading, logging, timing, shipped files."""
