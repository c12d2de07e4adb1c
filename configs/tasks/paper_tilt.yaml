# Task 'paper_tilt': the paper's arbitrary-tilt case (Fig. 2e, Table II): the hole tilted by tilt_deg about x, its
# entrance on a circle about `centre` with the hole axis pointing at the centre, so that every tilt in +-135 deg stays
# reachable. Tilt it by name: `paper_tilt@60`, `paper_tilt@-112.5` (or `gac eval --sweep x:-135:135:15`).
# The paper's circle: hole body on radius 0.6 m about (0.65, 0, 0.65), its entrance 40 mm up the hole axis, so
# entrance = centre - 0.56 z_hole. Its tool point is 0.240 m beyond the flange, this model's 0.099 m: as the Table I
# holes (paper_default.yaml), the hole sits 0.141 m further out along its axis, radius 0.419 m, so that the arm's
# J1-J5 at each goal are the paper's; every tilt in +-135 deg is reachable from every start (tests/test_tasks.py).
# Starts and limits as the paper's training (Table II trains on tilts drawn from U(-90, 90) deg).
name: paper_tilt
hole:
  placement:
    centre: [0.65, 0.0, 0.65]         # m, robot base frame
    radius_m: 0.419
    tilt_deg: 0.0
  clearance_m: 0.0005                 # per side (19 mm peg)
  depth_m: 0.020
  block_side_m: 0.8                   # the paper's 0.8 m plate around the hole (its four wall boxes)
  contact:                            # stiffer than MuJoCo's default: the peg sinks < 0.025 mm into a wall (docs/contact.md)
    solref: [0.0005, 1.0]             # time constant s (>= 2 physics steps), damping ratio: short enough for the
    solimp: [0.99, 0.999, 0.0001, 0.5, 2.0]  # torque-driven arm's impacts (up to 0.25 m/s); paper_hw_* take 2 ms
    physics_step_s: 0.000125          # the emulator steps at most this long with this contact (4 steps per time constant)
  mount:                              # the fixture gives along the hole axis: stiff walls without impacts of the whole arm
    stiffness_n_m: [0.0, 0.0, 1.0e+5] # hole frame x, y, z (0: rigid); 100 N/mm
    mass_kg: 0.5
    damping_ratio: 1.0
goal:                                 # g_d in the hole frame: 20 mm below the bottom, peg pointing in
  position: [0.0, 0.0, -0.040]
  rpy_deg: [0.0, 180.0, 0.0]
start:                                # relative to g_d, in the goal frame (Proposition 1)
  offset:
    position: [0.0, 0.0, -0.10]
    rpy_deg: [0.0, 0.0, 0.0]
  position_noise_m: [0.05, 0.05, 0.0]
  rpy_noise_deg: [15.0, 15.0, 15.0]
time_limit_s: 15.0
success:
  min_depth_m: 0.016
  max_lateral_m: 0.001
  hold_s: 0.0
stuck:                                # the paper's training: < 1e-5 m per 2 ms step for 3 s
  max_speed_m_s: 0.005
  duration_s: 3.0
