"""The emulated robot: all of MuJoCo lives in this layer (physics, scene, controller, UDP server)."""
