# `gac freespace`: the geometric admittance law drives the LR Mate 200iD/7L in MuJoCo (in-process, free space)
# from a start pose to a goal pose. Units: m, rad, kg, s; poses as position + roll/pitch/yaw in degrees.
robot:
  model: lrmate200id7l
  tool: null                 # tool frame in the flange frame; null = peg tip (0.099 m along flange z)
controller:
  law: gac                   # gac (geometric, body frame) | cac (Cartesian baseline, world axes)
  period_s: 0.008            # FANUC Stream Motion cycle
  inertia: [4.0, 4.0, 4.0, 1.0, 1.0, 1.0]   # desired inertia M: kg x3, kg m^2 x3
  joint_speed_scale: 0.5     # use at most half of each data-sheet joint speed
  mapping:                   # h(a), § Action Mapping to Gains
    scale: [1.0, 1.0, 1.5, 0.6, 0.6, 0.6]
    offset: [2.5, 2.5, 2.0, 2.0, 2.0, 2.0]
    damping_factor: 8.0      # K_d = 8 sqrt(K)
  dls:
    sigma_threshold: 0.02
    lambda_max: 0.05
gains:
  action: [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]    # through h(a): kp = 1000, 1000, 562 N/m; kr = 200 N m/rad
goal:                        # g_d relative to the tool pose at home
  position: [0.05, -0.10, -0.05]
  rpy_deg: [0.0, 15.0, 0.0]
start:                       # start relative to g_d, in the goal frame
  position: [0.04, -0.03, -0.08]
  rpy_deg: [10.0, -8.0, 12.0]
duration_s: 4.0
tolerance_m: 0.001
tolerance_rad: 0.01
transform:                   # second run: goal and start left-transformed by g_l (tilted about the goal)
  position: [0.0, 0.0, 0.0]
  rpy_deg: [30.0, 0.0, 0.0]
