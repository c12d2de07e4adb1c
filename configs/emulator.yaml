# `gac emulator`: the emulated LR Mate 200iD/7L with peg and hole, behind the UDP protocol (docs/protocol.md).
robot: lrmate200id7l
task: default                # hole pose and start-pose randomization; a name under configs/tasks/ or a path
seed: 0                      # session i starts from a pose drawn with (seed, i)
protocol: gac                # gac: the project's protocol; stream-motion: FANUC J519 (docs/stream_motion.md)
ft: none                     # rdt: also stream the sensor as an ATI Net F/T box (netft.port); status: in the J519 v4 status
server:
  host: 127.0.0.1            # loopback unless you mean it
  port: 60015                # J519's port
  mode: realtime             # realtime: paced by the wall clock | lockstep: one cycle per command
controller:
  cycle_s: 0.008             # 8 ms as J519 (4 ms possible)
  physics_timestep_s: 0.001  # s; a task whose contact needs a shorter step (hole.contact.physics_step_s) gets it
  watchdog_cycles: 10        # no valid command for this many cycles -> decelerate, WATCHDOG_STOP
  stop_decel_rad_s2: 40.0
  force_limit_n: 200.0       # protective stop above this contact force
  lockstep_timeout_s: 1.0
  ft:
    bias: [0.8, -0.5, 1.2, 0.02, -0.01, 0.03]   # raw sensor offset the runtime must zero (N, N m)
    noise_force_n: 0.05      # white noise, standard deviation
    noise_torque_nm: 0.002
stream_motion:               # the emulated J519 controller (protocol: stream-motion)
  version: 4                 # available_version (4+: status with the F/T block)
  start_move: 0
  delay_s: 0.016             # command-to-motion delay (users report ~60 ms on real controllers); gac emulator --delay-ms
  filter_s: [0.032, 0.032]   # the servo's two acc/dec filters (moving averages), s
  e_stopped: false           # test switches for the runtime's pre-flight
  teach_pendant_enabled: false
  in_error: false
fci:                         # the emulated FR3's FCI (protocol: franka; gac emulator --robot fr3 --protocol fci --host H)
  lockstep_timeout_s: 1.0    # lockstep: a cycle without a command after this long counts as missed
  urdf: null                 # what GetRobotModel returns; null: the FR3's (model/fr3/fr3.urdf)
  missed_for_reflex: 20      # commands missed in a row before the communication reflex: 20 on a real FR3
ur:                          # the emulated UR controller (protocol: ur; gac emulator --robot ur5e --protocol rtde --host H)
  version: 5.23.0.13079      # PolyScope: the controller version RTDE reports (major.minor.bugfix.build)
  serial_number: "20235500001"
  remote_control: true       # the pendant in remote control (ur_rtde needs it for a host not on this machine)
  powered: true              # starts powered on with its brakes released; false: POWER_OFF (the dashboard powers it)
  lockstep_timeout_s: 1.0    # lockstep: a cycle without a real-time command after this long counts as missed
netft:                       # the emulated Net F/T box (ft: rdt)
  host: 127.0.0.1
  port: 49152
  counts_per_force: 1000000.0
  counts_per_torque: 1000000.0
