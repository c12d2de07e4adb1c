# Task 'paper_case1': the paper's Case 1: hole at xd (0.65, 0.1, 0.08), +30 deg about x
# Hole frame: origin at the centre of the entrance, z out of the hole. Positions in this project's base frame, which is
# the paper code's world frame (its arm stands at the origin, J2 330 mm up, as this model's): its scene file puts the
# hole body at xd with rotation Rt and the entrance 40 mm up that body's z (entrance = xd + Rt (0, 0, 0.04)).
# Its tool point is 0.240 m beyond the flange (sensor, gripper, peg: chain_peg_fanuc.xml), this model's 0.099 m:
# each hole sits 0.141 m further out along its axis, entrance = xd + Rt (0, 0, 0.181), so that the arm's joints
# J1-J5 at the goal are the paper's (case 2 left in place puts J5 at -7 deg, next to the wrist singularity).
# Source: GIC_Learning_public gic_env/utils/cases_handler.py and mujoco_models/pih/square_pih_fanuc_case1.xml
name: paper_case1
hole:
  pose:
    position: [0.65000, 0.00950, 0.23675]   # m, robot base frame (entrance)
    rpy_deg: [30.0, 0.0, 0.0]            # roll, pitch, yaw: R = Rz Ry Rx
  clearance_m: 0.0005               # per side (19 mm peg)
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
goal:                                 # g_d in the hole frame: 20 mm below the bottom (the paper's xd), peg pointing in
  position: [0.0, 0.0, -0.040]
  rpy_deg: [0.0, 180.0, 0.0]
start:                                # relative to g_d, in the goal frame (Proposition 1)
  offset:
    position: [0.0, 0.0, -0.10]       # 10 cm back along the insertion axis
    rpy_deg: [0.0, 0.0, 0.0]
  position_noise_m: [0.04, 0.04, 0.0]
  rpy_noise_deg: [12.0, 12.0, 12.0]
time_limit_s: 10.0
success:
  min_depth_m: 0.016                  # the paper's test: tip within 26 mm of p_d, >= 16 of the 20 mm inserted
  max_lateral_m: 0.001
  hold_s: 0.0
stuck:                               # the paper's test scripts have no stuck check
  max_speed_m_s: 0.0
  duration_s: 3.0
