# `gac run`: the fixed-rate GAC loop against a robot link, on one task episode.
# Units: m, rad, kg, s, N; poses as position + roll/pitch/yaw in degrees.
robot:
  model: lrmate200id7l
  tool: null                     # tool frame in the flange frame; null = peg tip (0.099 m along flange z)
link:
  kind: gac                      # gac: the project's protocol (gac emulator, or a relay; 'udp' is its old name);
                                 # stream-motion: a FANUC controller's J519 (docs/stream_motion.md); sim: in-process
  gac:                           # the gac link's settings (called udp until 0.2: still read)
    robot_host: 127.0.0.1
    robot_port: 60015
    local_host: 127.0.0.1
    local_port: 0                # 0: any free port
    connect_timeout_s: 5.0
    rehearse_sendto: true        # a rehearsal (loop.rehearse_s) sends its scratch command to a socket of the link's own on
                                 #   local_host (never the robot) and reads it back: the kernel's send path is warm
  stream_motion:                 # a FANUC controller (docs/hardware.md)
    robot_host: 127.0.0.1
    robot_port: 60015
    connect_timeout_s: 5.0
    payload: full                # which column of the controller's threshold tables is in force: full | none
    start_move: null             # set the controller's start_move (0-9) before starting; null: leave it
    dry_run: false               # do_motn_ctrl = 0: the law runs, nothing moves (gac run --dry-run)
  sim:
    seed: 0
  franka:                        # an FR3 over FCI through pylibfranka (docs/franka.md); the law's period must be 1 ms
    robot_host: 127.0.0.1        # libfranka connects to TCP 1337 there
    connect_timeout_s: 5.0
    realtime: auto               # auto: libfranka's kEnforce on a PREEMPT_RT kernel, else kIgnore (said in the log)
    recover: false               # a robot in reflex at connect: AutomaticErrorRecovery once (false: refuse)
    collision_torque_nm: [40.0, 40.0, 36.0, 36.0, 32.0, 28.0, 24.0]   # SetCollisionBehavior's thresholds
    collision_force: [60.0, 60.0, 60.0, 20.0, 20.0, 20.0]             # N x3, N m x3
    joint_impedance: [3000.0, 3000.0, 3000.0, 2500.0, 2500.0, 2000.0, 2000.0]   # the velocity mode's, N m/rad
    load_kg: 0.0                 # SetLoad: a payload beyond the end effector Desk knows
    load_com_m: [0.0, 0.0, 0.0]
  ur:                            # a UR e-Series over RTDE through ur_rtde (docs/ur.md); the law's period must be 2 ms
    robot_host: 127.0.0.1        # ur_rtde connects to TCP 29999, 30003 and 30004 there
    connect_timeout_s: 5.0
    watchdog_hz: 50.0            # the control script stops when no command comes for 1/watchdog_hz s (setWatchdog)
    payload_kg: null             # setPayload at connect (the tool beyond the flange); null: the installation's
    payload_cog_m: [0.0, 0.0, 0.0]
  ft:                            # where the wrench comes from (the ft: section below processes it)
    source: robot                # robot: the gac status (an FR3's estimate); status: the J519 v4 status; rdt: a Net F/T box
    host: 127.0.0.1              # the Net F/T box (gac run --ft rdt --ft-host H --ft-port P)
    port: 49152
    counts_per_force: 1000000.0  # from the box's configuration page
    counts_per_torque: 1000000.0
    timeout_s: 0.05              # no new sample for this long (in robot cycles) -> ft_fault, a safe stop
task: default                    # a name under configs/tasks/, or a path to a task YAML
controller:
  law: gac                       # gac (geometric, body frame) | cac (Cartesian baseline, world axes)
  period_s: 0.008
  inertia: [4.0, 4.0, 4.0, 1.0, 1.0, 1.0]   # desired inertia M: kg x3, kg m^2 x3
  joint_speed_scale: 0.5
  fast_path: true                # compiled per-tick math (numba; same commands to 1e-12); false: the reference path
  fast_kinematics: true          # with fast_path, the pose and J_b compiled as well (pinocchio's numbers to the bit)
  compiled_tick: true            # with both, the tick is one compiled call (the same commands to 1e-12)
  # mapping: the action-to-gain mapping h(a); default: the paper's (gac_runtime/core/mapping.py), e.g.
  #   mapping: {scale: [1.0, 1.0, 1.5, 0.6, 0.6, 0.6], offset: [2.5, 2.5, 2.0, 2.0, 2.0, 2.0], damping_factor: 8.0}
loop:                            # the loop's period is controller.period_s
  pacing: robot                  # robot: the robot is the clock: sleep until shortly before each status is due,
                                 #   then spin on the socket, answer at once (realtime or lockstep emulators, real
                                 #   controllers); fixed_rate: local clock, sleep + spin (in-process robot)
  spin_s: 0.0003
  stale_ticks: 10                # no new status for this many ticks -> zero velocity, fault
  taken_window: 25               # of the last this many commands the controller reported on (J519: COMMAND_RECEIVED) ...
  max_not_taken: 12              # ... more not taken (late, lost) -> zero velocity, fault (link_degraded)
  disable_gc: true               # no garbage collection in an episode (one before it), where a clock waits: not
                                 #   for the in-process sim in lockstep (--link sim, pacing robot)
  progress_s: 0.5
  rehearse_s: 0.0012             # robot pacing: run the tick's code once this long before a status is due (warm
                                 #   caches, the law's SVD off the tick: docs/realtime.md), and again and again
                                 #   through the spin_s before it (the gac link); 0: off
  rehearse_repeat: false         # with rehearse_s: rehearse again and again until the status is in (a core kept busy)
  realtime:                      # gac run --rt; docs/realtime.md
    priority: null               # SCHED_FIFO priority 1..99; null: the normal scheduler
    cpus: null                   # pin the loop to these CPUs, e.g. [1] (an isolated core)
    lock_memory: false           # mlockall: no page faults in the loop
    require: false               # a refusal stops the run before motion (else one warning line, and on without it)
ft:                              # F/T processing
  tool_mass_kg: null             # holder + peg on the sensor's measuring side; null: the robot model's (0.5 kg)
  tool_com_m: null               # its centre of mass in the sensor frame; null: the robot model's
  sensor_in_flange: null         # sensor frame in the flange frame; null: the robot model's
  bias_duration_s: 0.24          # average the reading at rest this long, then zero it
  lowpass_tau_s: 0.0             # 0 = no low-pass
  guard:                         # a sensor that changed under the runtime (a foreign 'set software bias', a drift): ft_fault
    enabled: true
    zeroed_force_n: 0.25         # a reading within these on every axis ...
    zeroed_torque_nm: 0.02
    zeroed_step_n: 1.0           # ... reached in one sample by at least this, where the unloaded tool reads more: zeroed
    max_work_j: 0.02             # the measured wrench's work on the tool beyond this + F_peak^2 / 2k + the tool's
    contact_stiffness_n_m: 2.0e+4  #   kinetic energy: a load that pushes the tool through free space (docs/hardware.md)
    min_force_n: 1.0
safety:
  workspace:
    min: [0.15, -0.5, 0.02]
    max: [0.90, 0.5, 0.90]
  max_force_n: 150.0
  max_tool_speed_m_s: 0.03       # bounds impacts on the stiff position-servoed arm (rim, bottom)
schedule:                        # fixed gains per phase; actions a in [-1, 1]^6 through h(a)
  - name: approach               # stiff laterally and in rotation, soft along the axis: align over the hole
    gains:
      action: [0.5, 0.5, -0.6, 0.6, 0.6, 0.6]
    until:
      lateral_below_m: 0.0005
      rotation_below: 0.01
  - name: insert                 # stiff along the axis to push in against friction
    gains:
      action: [0.3, 0.3, 0.67, 0.6, 0.6, 0.6]
robot_schedules:                 # an arm's own phase schedule, followed instead of `schedule` when robot.model names it
  fr3:                           # the FR3: rotation soft (K_R 25 N m/rad, K_d 40): the paper's 229 with K_d 121 oscillates
    - name: orient               #   through its 1-2 ms command latency in torque mode and drives the peg into the rim
      gains:                     #   (docs/franka.md); so the tilt is taken out first, every gain at its softest (else a
        action: [-1.0, -1.0, -1.0, -1.0, -1.0, -1.0]   # start tilted 0.46 rad met the rim 5 mm off axis at 9 cm/s)
      until:
        rotation_below: 0.05
    - name: approach             # along the axis 200 N/m once aligned, not 1000 (the light arm)
      gains:
        action: [0.5, 0.5, -0.6, -1.0, -1.0, -1.0]
      until:
        lateral_below_m: 0.0005
        rotation_below: 0.01
    - name: insert
      gains:
        action: [0.3, 0.3, 0.2, -1.0, -1.0, -1.0]
gain_channel:                    # live gains over UDP (docs/protocol.md, "Gain channel")
  enabled: true
  host: 127.0.0.1                # loopback unless you mean it
  port: 60020
  allow: []                      # sender IPs accepted; [] = any
  hmac_key_file: null            # HMAC-SHA256 key (whole file); or hmac_key_env: NAME of an environment variable
  hmac_key_env: null
  timeout_s: 1.0                 # no valid gain packet for this long after the last one -> safe gains
  slew_tau_s: 0.1                # first-order approach to a new target, time constant
  # bounds: every applied gain is clamped into these; default: the image of the mapping h on [-1, 1]^6, and
  #   kd_min [1 x6], kd_max [900 x3, 200 x3] for a damping override (kp_min, kp_max, kr_min, kr_max, kd_min, kd_max)
  safe:                          # applied when the channel goes silent
    action: [0.0, 0.0, -0.5, 0.3, 0.3, 0.3]
  max_packets_per_tick: 2048      # datagrams read per tick at most ...
  max_poll_s: null               # ... and for this long at most; null: half the control period (the idle part after
                                 #   the command left): the channel's work per tick bounded in time
  per_sender_per_tick: 4         # of them decoded per sender at most; the surplus dropped unread
  bad_before_ignore: 8           # a sender failing its HMAC this often in a row is ignored for ignore_s
  ignore_s: 1.0
  max_subscribers: 8
  max_telemetry_hz: 1000.0
  subscription_ttl_s: 10.0
record:
  dir: null                      # directory for episode recordings; null = none
  auto: false                    # true: record every episode; false: on RECORD_START from the gain channel
  flush_s: 0.1
policy:                          # a learned gain schedule (gac train) as the base gain source
  checkpoint: null               # path to a checkpoint; null: the phase schedule above. CLI: --gains policy:PATH
  input: gcev                    # what this runtime feeds it: gcev (e_G) | cev (e_C); must match the checkpoint
