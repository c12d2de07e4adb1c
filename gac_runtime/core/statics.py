"""Statics of a tool hanging on a force/torque sensor: its weight seen as a load in the sensor frame.

One home for the compensation the runtime's F/T processing subtracts and the emulator's true contact wrench uses.
"""

from __future__ import annotations

import numpy as np

GRAVITY = 9.81  # m/s^2
GRAVITY_WORLD = (0.0, 0.0, -GRAVITY)


def weight_load(R_ws: np.ndarray, mass_gravity_world: np.ndarray, com_s: np.ndarray) -> np.ndarray:
    """The tool weight's wrench on the sensor [f; c x f], sensor frame: R_ws sensor orientation, m·g world, COM in sensor."""
    f = R_ws.T @ mass_gravity_world
    c = com_s
    return np.array((f[0], f[1], f[2], c[1] * f[2] - c[2] * f[1], c[2] * f[0] - c[0] * f[2], c[0] * f[1] - c[1] * f[0]))
