# `gac teleop`: the live tuner. Presets are keys 1..9; gains as an action through h(a) or explicit kp/kr.
step_decades: 0.1        # one key press: x 10^0.1 (about 26 %)
heartbeat_s: 0.2         # resend the request this often (the runtime falls back to safe gains after 1 s of silence)
telemetry_hz: 30.0
presets:
  - name: free           # soft everywhere: hand-guide-like
    gains: {action: [-0.5, -0.5, -0.5, -0.5, -0.5, -0.5]}
  - name: approach       # stiff laterally and in rotation, soft along the axis
    gains: {action: [0.5, 0.5, -0.6, 0.6, 0.6, 0.6]}
  - name: insert         # stiff along the axis
    gains: {action: [0.3, 0.3, 0.67, 0.6, 0.6, 0.6]}
web:                     # gac teleop --web: the browser tuner
  host: 127.0.0.1        # loopback: only this machine's browser reaches it (the page also needs the printed token)
  port: 8765             # 0: any free port
  push_hz: 30.0          # telemetry to the page (plots of e_G, wrench and gains)
