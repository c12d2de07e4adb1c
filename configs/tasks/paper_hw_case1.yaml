# Task 'paper_hw_case1': the paper's hardware Case 1: +30 deg about x
# The paper's hardware protocol (Sec. VI): 0.05 mm clearance, failure when not done within 60 s, no stuck check.
# Where the paper's hardware hole stood is not published: the admittance study's place is kept.
# Source: the paper, Sec. VI and Table III
name: paper_hw_case1
hole:
  pose:
    position: [0.55000, 0.00000, 0.30000]   # m, robot base frame (entrance)
    rpy_deg: [30.0, 0.0, 0.0]            # roll, pitch, yaw: R = Rz Ry Rx
  clearance_m: 0.00005              # per side (19 mm peg)
  depth_m: 0.020
  contact:                            # stiffer than MuJoCo's default: the peg sinks < 0.025 mm into a wall (docs/contact.md)
    solref: [0.001, 1.0]              # time constant s (>= 2 physics steps), damping ratio: for the admittance law's
    solimp: [0.99, 0.999, 0.0001, 0.5, 2.0]  # impacts (<= 30 mm/s); the torque-driven paper_* tasks need 0.5 ms
    physics_step_s: 0.00025           # the emulator steps at most this long with this contact (4 steps per time constant)
  mount:                              # the fixture gives along the hole axis: stiff walls without impacts of the whole arm
    stiffness_n_m: [0.0, 0.0, 1.0e+5] # hole frame x, y, z (0: rigid); 100 N/mm
    mass_kg: 1.0
    damping_ratio: 1.0
goal:                                 # g_d in the hole frame: 20 mm below the bottom (the paper's xd), peg pointing in
  position: [0.0, 0.0, -0.040]
  rpy_deg: [0.0, 180.0, 0.0]
start:                                # relative to g_d, in the goal frame (Proposition 1)
  offset:
    position: [0.0, 0.0, -0.10]       # 10 cm back along the insertion axis
    rpy_deg: [0.0, 0.0, 0.0]
  position_noise_m: [0.05, 0.05, 0.0]
  rpy_noise_deg: [15.0, 15.0, 15.0]
time_limit_s: 60.0
success:
  min_depth_m: 0.016                  # the paper's test: tip within 26 mm of p_d, >= 16 of the 20 mm inserted
  max_lateral_m: 0.001
  hold_s: 0.0
stuck:                               # the paper's test scripts have no stuck check
  max_speed_m_s: 0.0
  duration_s: 3.0
