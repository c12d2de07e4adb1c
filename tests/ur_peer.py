"""A ur_rtde client (UR's most used Python driver, ur-rtde 1.6.5) run against a controller: `python ur_peer.py HOST
SCENARIO`; prints one JSON line of what it saw. Its own process: ur_rtde's calls hold the GIL while they wait."""

import json
import sys
import time

import dashboard_client
import rtde_control
import rtde_receive


def receive(host: str) -> dict:
    """The receive interface's default recipe (every variable it asks a 5.23 controller for), then its readings."""
    rr = rtde_receive.RTDEReceiveInterface(host)
    stamps = []
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:
        s = rr.getTimestamp()
        if not stamps or s != stamps[-1]:
            stamps.append(s)
        time.sleep(0.0005)
    out = {"q": rr.getActualQ(), "qd": rr.getActualQd(), "robot_mode": rr.getRobotMode(),
           "safety_mode": rr.getSafetyMode(), "runtime_state": rr.getRuntimeState(), "stamps": stamps,
           "tcp_pose": rr.getActualTCPPose(), "tcp_force": rr.getActualTCPForce(), "ft_raw": rr.getFtRawWrench(),
           "payload": rr.getPayload(), "speed_scaling": rr.getSpeedScaling(), "connected": rr.isConnected()}
    try:
        rtde_receive.RTDEReceiveInterface(host, 500.0, ["actual_q", "no_such_variable"])
        out["not_found"] = None
    except RuntimeError as e:
        out["not_found"] = str(e)
    rr.disconnect()
    return out


def _run(rc, seconds: float, f) -> None:
    for _ in range(int(round(seconds / 0.002))):
        t = rc.initPeriod()
        f()
        rc.waitPeriod(t)


def motions(host: str) -> dict:
    """speedJ with its acceleration, speedStop, servoJ, a second control client refused, stopScript."""
    rr = rtde_receive.RTDEReceiveInterface(host)
    rc = rtde_control.RTDEControlInterface(host)
    out = {"running": rc.isProgramRunning()}
    q0, t0 = rr.getActualQ(), rr.getTimestamp()  # the controller's clock: what the ramp is timed by
    _run(rc, 0.1, lambda: rc.speedJ([0.0, 0.0, 0.0, 0.0, 0.0, 0.3], 1.0, 0.002))
    out["qd_ramp"], out["t_ramp"] = rr.getActualQd()[5], rr.getTimestamp() - t0  # a = 1 rad/s^2: 0.1 rad/s after 0.1 s
    _run(rc, 0.4, lambda: rc.speedJ([0.0, 0.0, 0.0, 0.0, 0.0, 0.3], 1.0, 0.002))
    out["qd_after_0.5s"], out["t_run"] = rr.getActualQd()[5], rr.getTimestamp() - t0
    out["dq_speedj"] = rr.getActualQ()[5] - q0[5]
    t0 = time.monotonic()
    out["speed_stop"] = rc.speedStop(3.0)  # waits for done: the arm decelerated (0.1 s at 3 rad/s^2)
    out["speed_stop_s"] = time.monotonic() - t0
    time.sleep(0.05)
    out["qd_after_stop"] = max(abs(v) for v in rr.getActualQd())
    q1 = rr.getActualQ()
    target = list(q1)
    target[4] += 0.05
    _run(rc, 0.6, lambda: rc.servoJ(target, 0.5, 0.5, 0.002, 0.05, 600))
    out["servo_error"] = max(abs(a - b) for a, b in zip(rr.getActualQ(), target))
    out["servo_stop"] = rc.servoStop(3.0)
    try:
        rtde_control.RTDEControlInterface(host)
        out["second_client"] = None
    except RuntimeError as e:
        out["second_client"] = str(e)
    rc.stopScript()
    time.sleep(0.02)
    out["running_after_stop_script"] = rc.isProgramRunning()
    out["speedj_after_stop_script"] = rc.speedJ([0.1] * 6, 1.0, 0.002)
    rc.disconnect()
    rr.disconnect()
    return out


def safety(host: str) -> dict:
    """A joint speed beyond the UR5e's 180 deg/s: a protective stop, unlocked from the dashboard; then the watchdog;
    then a command the emulator does not carry out."""
    rr = rtde_receive.RTDEReceiveInterface(host)
    db = dashboard_client.DashboardClient(host)
    db.connect()
    out = {"version": db.polyscopeVersion(), "serial": db.getSerialNumber(), "remote": db.isInRemoteControl(),
           "robotmode": db.robotmode(), "safetystatus": db.safetystatus()}
    rc = rtde_control.RTDEControlInterface(host)
    _run(rc, 0.1, lambda: rc.speedJ([3.3, 0.0, 0.0, 0.0, 0.0, 0.0], 40.0, 0.002))
    time.sleep(0.05)
    out["protective"] = rr.isProtectiveStopped()
    out["safetystatus_stopped"] = db.safetystatus()
    out["running_after_protective"] = rc.isProgramRunning()
    out["speedj_refused"] = rc.speedJ([0.1] * 6, 1.0, 0.002)
    db.unlockProtectiveStop()
    time.sleep(0.02)
    out["protective_after_unlock"] = rr.isProtectiveStopped()
    out["reupload"] = rc.reuploadScript()
    time.sleep(0.1)
    out["running_after_reupload"] = rc.isProgramRunning()
    out["watchdog_set"] = rc.setWatchdog(50.0)
    time.sleep(0.2)  # no command for 10 periods of the watchdog
    out["running_after_silence"] = rc.isProgramRunning()
    rc.reuploadScript()
    time.sleep(0.1)
    t0 = time.monotonic()
    out["movej"] = rc.moveJ(rr.getActualQ(), 0.5, 0.5)  # not emulated: false at once, the script stopped
    out["movej_s"] = time.monotonic() - t0
    out["running_after_movej"] = rc.isProgramRunning()
    db.powerOff()
    time.sleep(0.02)
    out["robotmode_off"] = db.robotmode()
    out["robot_mode_off"] = rr.getRobotMode()
    db.powerOn()
    db.brakeRelease()
    out["robotmode_on"] = db.robotmode()
    rc.disconnect()
    rr.disconnect()
    db.disconnect()
    return out


if __name__ == "__main__":
    host, what = sys.argv[1], sys.argv[2]
    print(json.dumps({"receive": receive, "motions": motions, "safety": safety}[what](host)), flush=True)
