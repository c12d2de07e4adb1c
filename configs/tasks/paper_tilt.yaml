# Task 'paper_tilt': the paper's arbitrary-tilt case (Fig. 2e, Table II): the hole tilted by tilt_deg about x, its
# entrance on a circle about `centre` with the hole axis pointing at the centre, so that every tilt in +-135 deg stays
# reachable. Tilt it by name: `paper_tilt@60`, `paper_tilt@-112.5` (or `gac eval --sweep x:-135:135:15`).
# The paper's circle (radius 0.6 m about (0.65, 0, 0.65)) suits its 0.26 m tool; with this project's 0.1 m tool its
# +-120 and +-135 deg holes are out of reach, so the circle is smaller and lower here: radius 0.4 m about
# (0.65, 0, 0.6), every tilt in +-135 deg reachable from every start, every joint >= 49 deg inside its limits at the
# goal (tests/test_tasks.py checks the reach).
# Starts and limits as the paper's training (Table II trains on tilts drawn from U(-90, 90) deg).
name: paper_tilt
hole:
  placement:
    centre: [0.65, 0.0, 0.60]         # m, robot base frame
    radius_m: 0.40
    tilt_deg: 0.0
  clearance_m: 0.0005                 # per side (19 mm peg)
  depth_m: 0.020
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
