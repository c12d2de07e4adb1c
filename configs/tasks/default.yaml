# Task 'default': hole upright (training case)
# The admittance study's hole, tilted about one fixed entrance (the paper's own placement: paper_default).
# Hole frame: origin at the centre of the entrance, z out of the hole. Hole rotated about its own origin.
name: default
hole:
  pose:
    position: [0.55, 0.0, 0.30]     # m, robot base frame
    rpy_deg: [0.0, 0.0, 0.0]                   # roll, pitch, yaw: R = Rz Ry Rx
  clearance_m: 0.0005               # per side (19 mm peg, 20 mm hole)
  depth_m: 0.020
goal:                               # g_d in the hole frame: 20 mm below the bottom, peg pointing in
  position: [0.0, 0.0, -0.040]
  rpy_deg: [0.0, 180.0, 0.0]
start:                              # relative to g_d, in the goal frame (Proposition 1)
  offset:
    position: [0.0, 0.0, -0.10]     # 10 cm back along the insertion axis
    rpy_deg: [0.0, 0.0, 0.0]
  position_noise_m: [0.05, 0.05, 0.0]
  rpy_noise_deg: [15.0, 15.0, 15.0]
time_limit_s: 15.0
success:
  min_depth_m: 0.016                # >= 16 of the 20 mm inserted
  max_lateral_m: 0.001
  hold_s: 0.0                       # as the paper: success as soon as the tip is 16 mm in
stuck:
  max_speed_m_s: 0.0001
  duration_s: 3.0
