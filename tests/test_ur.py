"""The UR5e over RTDE (issue 28): the codec byte for byte; ur_rtde (UR's most used Python driver, 1.6.5) driving the
emulated controller as a real one (its receive recipe served, speedJ / servoJ / speedStop / stopScript as the script
says, the watchdog, protective stops, the dashboard); the runtime's UR link running the task, refusing a robot not
ready in one line, a dry run sending nothing, a lost controller ending in a named stop."""

import json
import math
import os
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import given, settings, strategies as st

from gac_runtime.apps.procs import free_loopback_host
from gac_runtime.common.errors import ProtocolError
from gac_runtime.transport import rtde as R

from conftest import ENV, MODULE_PROCESSES, gac, gac_argv, gac_here, start_emulator, stop

PEER = Path(__file__).with_name("ur_peer.py")
needs_ur_rtde = pytest.mark.skipif(__import__("importlib.util").util.find_spec("rtde_control") is None,
                                   reason="ur_rtde: the 'ur' extra (pip install -e .[ur])")


# ------------------------------------------------------------------ the codec
def test_packets_have_rtdes_layout():
    """Header {u16 size incl. header, u8 type}, big-endian; the setup replies' recipe id and types; U's values packed
    in the recipe's order (a VECTOR6D six doubles)."""
    assert R.encode(R.Type.CONTROL_PACKAGE_START) == b"\x00\x03S"
    assert R.encode_accepted(R.Type.REQUEST_PROTOCOL_VERSION, True) == b"\x00\x04V\x01"
    assert R.encode_controller_version(5, 23, 0, 13079) == b"\x00\x13v" + struct.pack(">IIII", 5, 23, 0, 13079)
    assert R.encode_setup_reply(R.Type.CONTROL_PACKAGE_SETUP_OUTPUTS, 1, ["DOUBLE", "VECTOR6D"]) == \
        b"\x00\x13O\x01DOUBLE,VECTOR6D"
    r = R.Recipe(2, ["timestamp", "actual_q", "robot_mode"], ["DOUBLE", "VECTOR6D", "INT32"])
    data = r.encode([1.5, [0.0, 1.0, 2.0, 3.0, 4.0, 5.0], 7])
    assert data[:4] == struct.pack(">HBB", 3 + 1 + 8 + 48 + 4, 85, 2) and data[4:12] == struct.pack(">d", 1.5)
    (p,) = R.split(bytearray(data))
    assert r.decode(p.payload) == {"timestamp": 1.5, "actual_q": (0.0, 1.0, 2.0, 3.0, 4.0, 5.0), "robot_mode": 7}
    assert R.decode_setup_outputs(struct.pack(">d", 500.0) + b"timestamp,actual_q,") == (500.0, ["timestamp", "actual_q"])


def test_a_stream_splits_into_whole_packets_and_bad_bytes_are_typed_errors():
    buf = bytearray(R.encode(R.Type.CONTROL_PACKAGE_START) + R.encode(R.Type.CONTROL_PACKAGE_PAUSE)[:2])
    assert [p.type for p in R.split(buf)] == [R.Type.CONTROL_PACKAGE_START] and buf == b"\x00\x03"
    buf += b"P"
    assert [p.type for p in R.split(buf)] == [R.Type.CONTROL_PACKAGE_PAUSE] and not buf
    with pytest.raises(R.PacketLengthError, match="size field 2"):
        R.split(bytearray(b"\x00\x02S"))
    r = R.Recipe(1, ["input_double_register_0"], ["DOUBLE"])
    with pytest.raises(R.NonFiniteValueError):
        r.decode(b"\x01" + struct.pack(">d", math.nan))
    with pytest.raises(R.PacketLengthError):
        r.decode(b"\x01" + b"\x00" * 7)
    with pytest.raises(R.FieldValueError, match="empty name"):
        R.decode_setup_inputs(b"input_int_register_0,,input_int_register_1")
    assert R.OUTPUTS["actual_q"] == "VECTOR6D" and R.INPUTS["input_int_register_47"] == "INT32"
    assert "actual_q" not in R.INPUTS  # an output is not something a client writes


@settings(max_examples=300, deadline=None)
@given(st.binary(max_size=80))
def test_fuzzed_bytes_give_typed_errors_only(data):
    r = R.Recipe(1, ["input_int_register_0", "input_double_register_0"], ["INT32", "DOUBLE"])
    for decode in (lambda b: R.split(bytearray(b)), R.decode_protocol_version, R.decode_setup_outputs,
                   R.decode_setup_inputs, r.decode, R.recipe_id_of):
        try:
            decode(data)
        except ProtocolError:
            pass


# ------------------------------------------------------------------ ur_rtde against the emulated controller
@pytest.fixture(scope="module")
def ur():
    """A realtime emulated UR5e on a loopback address of its own (ur_rtde's ports are fixed); yields its host."""
    host = free_loopback_host(R.PORT)
    p = start_emulator("--robot", "ur5e", "--protocol", "rtde", "--host", host, log_level="warning")
    MODULE_PROCESSES.add(p.pid)  # one controller for the module's ur_rtde sessions
    yield host
    MODULE_PROCESSES.discard(p.pid)
    stop(p)


def peer(host: str, what: str, timeout: float = 60) -> dict:
    r = subprocess.run([sys.executable, str(PEER), host, what], capture_output=True, text=True, timeout=timeout, env=ENV)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout.strip().splitlines()[-1])


@needs_ur_rtde
def test_ur_rtdes_receive_interface_gets_its_default_recipe_at_500_hz(ur):
    """Every variable the receive interface asks a PolyScope 5.23 controller for is served (one not there: ur_rtde's own
    NOT_FOUND error naming it); the controller's clock steps 2 ms a package; the arm stands at home, powered."""
    s = peer(ur, "receive")
    steps = [round(b - a, 9) for a, b in zip(s["stamps"], s["stamps"][1:])]
    assert len(steps) > 20 and all(d > 0 and abs(d / 0.002 - round(d / 0.002)) < 1e-6 for d in steps)
    assert 0.002 in steps  # (how many the reader misses depends on its host's load, not on the controller)
    assert s["robot_mode"] == 7 and s["safety_mode"] == 1 and s["runtime_state"] == 1 and s["connected"]
    assert len(s["q"]) == 6 and max(abs(v) for v in s["qd"]) < 1e-2 and s["speed_scaling"] == 1.0
    assert "not found by the controller: [no_such_variable]" in s["not_found"]
    assert 6.0 < math.hypot(*s["ft_raw"][:3]) < 8.0  # the raw wrist sensor: the tool stack's 0.75 kg, uncompensated
    assert max(abs(v) for v in s["tcp_force"]) < 0.05  # compensated: no contact, no force (the arm settling: mN)


@needs_ur_rtde
def test_ur_rtdes_control_interface_moves_the_arm_as_its_script_says(ur):
    """ur_rtde uploads its control script and the program plays; speedJ ramps at the acceleration given (1 rad/s^2:
    a·t after t s of the controller's clock, up to the 0.3 rad/s asked, and the travel its integral); speedStop waits
    until the arm stands (0.1 s at 3 rad/s^2); servoJ reaches its target; a second control client is refused (its
    inputs IN_USE); stopScript stops the program, after which speedJ is refused."""
    s = peer(ur, "motions")
    assert s["running"] is True
    lag = 0.01  # the servo follows the ramp a few cycles behind
    assert min(s["t_ramp"], 0.3) - lag - 0.005 <= s["qd_ramp"] <= min(s["t_ramp"], 0.3) + 0.002, s
    assert s["qd_after_0.5s"] == pytest.approx(0.3, abs=0.002) and s["t_run"] > 0.3
    travel = 0.045 + 0.3 * (s["t_run"] - 0.3)  # 0.3 s ramping (0.045 rad), then 0.3 rad/s
    assert s["dq_speedj"] == pytest.approx(travel, abs=0.3 * lag + 0.003), s
    assert s["speed_stop"] is True and s["speed_stop_s"] >= 0.09 and s["qd_after_stop"] < 0.01
    assert s["servo_error"] < 2e-3 and s["servo_stop"] is True
    assert "input registers are already in use" in s["second_client"]
    assert s["running_after_stop_script"] is False and s["speedj_after_stop_script"] is False


@needs_ur_rtde
def test_what_a_ur_does_on_its_own_protective_stops_watchdog_and_the_dashboard(ur):
    """A joint speed beyond 180 deg/s: a protective stop (the program stops, speedJ refused) until the dashboard
    unlocks it; the script's RTDE watchdog stops the program after a silence; a command the emulator does not carry
    out (moveJ) returns false at once instead of a false success; power off and on through the dashboard."""
    s = peer(ur, "safety")
    assert s["version"] == "5.23.0.13079" and s["serial"] == "20235500001" and s["remote"] is True
    assert s["robotmode"] == "Robotmode: RUNNING" and s["safetystatus"] == "Safetystatus: NORMAL"
    assert s["protective"] is True and s["safetystatus_stopped"] == "Safetystatus: PROTECTIVE_STOP"
    assert s["running_after_protective"] is False and s["speedj_refused"] is False
    assert s["protective_after_unlock"] is False and s["reupload"] is True and s["running_after_reupload"] is True
    assert s["watchdog_set"] is True and s["running_after_silence"] is False
    assert s["movej"] is False and s["movej_s"] < 1.0 and s["running_after_movej"] is False
    assert s["robotmode_off"] == "Robotmode: POWER_OFF" and s["robot_mode_off"] == 3
    assert s["robotmode_on"] == "Robotmode: RUNNING"


# ------------------------------------------------------------------ the runtime's UR link
def run_ur(host, *args, timeout=90):
    return gac("run", "--robot", "ur5e", "--link", "ur", "--host", host, "--no-gain-channel", "--quiet", *args,
               timeout=timeout)


@pytest.fixture
def ur_emulator(arm_emulator):
    """``ur_emulator(*args)``: an emulated UR5e of its own (host, process), stopped at the test's end."""
    return lambda *args, log_level="warning": arm_emulator("ur5e", "rtde", R.PORT, *args, log_level=log_level)


@needs_ur_rtde
def test_gac_demo_on_the_ur5e_inserts_over_rtde(tmp_path):
    """`gac demo --robot ur5e`: the arm's own link (ur), the emulated controller in another process, ur_rtde between;
    inserted, nothing beyond the limits, no protective stop."""
    r = gac("demo", "--robot", "ur5e", "--summary-json", str(tmp_path / "demo.json"), timeout=120)
    assert r.returncode == 0 and "RESULT: INSERTED" in r.stdout, (r.stdout, r.stderr)
    assert "via rtde://127." in r.stdout and "period 2 ms" in r.stdout
    s = json.loads((tmp_path / "demo.json").read_text())
    e = s["emulator"]
    assert e["protocol"] == "ur" and e["ur"]["scripts"] == 1 and e["controller"]["protective_stops"] == 0
    assert e["controller"]["limit_violations"] == 0 and e["arm"]["peak_applied_accel_ratio"] <= 1.0 + 1e-9
    assert s["run"]["stop_reason"] == "success" and s["run"]["link"]["commands_refused"] == 0


@needs_ur_rtde
def test_pre_flight_refuses_a_robot_not_ready_in_one_line(ur_emulator, tmp_path):
    """Powered off; the pendant in local control; no controller at the host; a wrong period: one line each, exit 3,
    and nothing uploaded (the emulator ran no script)."""
    host, emu = ur_emulator("--set", "ur.powered=false", "--summary-json", str(tmp_path / "off.json"))
    r = run_ur(host, timeout=60)
    assert r.returncode == 3 and "the robot is not running (Robotmode: POWER_OFF): power it on" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    stop(emu)
    assert json.loads((tmp_path / "off.json").read_text())["ur"]["scripts"] == 0
    host, _ = ur_emulator("--set", "ur.remote_control=false")
    r = run_ur(host, timeout=60)
    assert r.returncode == 3 and "the robot is in local control: switch the pendant to remote control" in r.stderr
    nobody = free_loopback_host(R.PORT)
    r = run_ur(nobody, "--set", "link.ur.connect_timeout_s=0.3", timeout=60)
    assert r.returncode == 3 and f"no UR dashboard server at {nobody}:29999" in r.stderr and "Traceback" not in r.stderr
    r = gac_here("run", "--robot", "ur5e", "--link", "ur", "--host", nobody, "--period", "0.008", "--no-gain-channel")
    assert r.returncode == 3 and "an e-Series controller cycles every 2 ms; controller.period_s is 0.008 s" in r.stderr


@needs_ur_rtde
def test_a_dry_run_reads_the_robot_runs_the_law_and_uploads_nothing(ur_emulator, tmp_path):
    """A dry run: the states read, the law run, no script uploaded, no package in. The controller a PolyScope 5.4 one
    whose pendant says local control: remote control came with 5.6, so the pre-flight does not ask it."""
    import yaml

    from gac_runtime.common import resources

    d = yaml.safe_load(resources.config_path("tasks/default.yaml").read_text())
    d["stuck"]["duration_s"] = 0.5  # a dry run ends on the stall check: the arm never moves
    task = tmp_path / "quick_stall.yaml"
    task.write_text(yaml.safe_dump(d))
    host, emu = ur_emulator("--sessions", "1", "--summary-json", str(tmp_path / "emu.json"), "--set",
                            "ur.version=5.4.0.0", "--set", "ur.remote_control=false")
    r = run_ur(host, "--dry-run", "--task", str(task), "--summary-json", str(tmp_path / "run.json"), timeout=60)
    assert r.stdout.splitlines()[0].startswith("gac run: DRY RUN (no control script uploaded: nothing is sent) GAC")
    dry = [x for x in r.stdout.splitlines() if x.startswith("DRY RUN: nothing moved.")]
    assert dry and "within them" in dry[0], r.stdout
    assert json.loads((tmp_path / "run.json").read_text())["ticks"] > 200
    stop(emu)
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["ur"]["scripts"] == 0 and e["ur"]["packages_in"] == 0 and e["arm"]["cycles"] > 200


def start_streaming(host: str, emu, tmp_path) -> subprocess.Popen:
    """`gac run --link ur` against ``emu``, returned once the emulator's log says the control script started."""
    run = subprocess.Popen(gac_argv("--log-level", "warning", "run", "--robot", "ur5e", "--link", "ur", "--host", host,
                                    "--no-gain-channel", "--summary-json", str(tmp_path / "run.json")),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=ENV)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and "ur_script_started" not in emu.stderr.readline():
        pass
    return run


@needs_ur_rtde
def test_a_controller_gone_mid_motion_ends_in_a_named_stop(ur_emulator, tmp_path):
    """The emulator killed while the runtime streams: no more states, the runtime stops in a named fault within a second
    (ur_rtde's own reconnects and its 300 s wait for a speedStop's answer kept out of the stop)."""
    host, emu = ur_emulator(log_level="info")
    run = start_streaming(host, emu, tmp_path)
    time.sleep(0.3)
    os.kill(emu.pid, signal.SIGKILL)
    t0 = time.monotonic()
    out, err = run.communicate(timeout=60)
    assert time.monotonic() - t0 < 10
    s = json.loads((tmp_path / "run.json").read_text())
    assert run.returncode == 3 and "Traceback" not in err, (out, err)
    assert s["stop_reason"] == "stale_state" and "robot link lost: no new status" in err, (s["stop_reason"], err)
    assert "ur_link_lost" in err  # no speedStop into a dead link (ur_rtde would wait 300 s for its answer)


@pytest.mark.slow
@pytest.mark.long(35)
def test_gac_reproduce_ur5e_runs_the_admittance_study_on_the_ur5e_at_2_ms(tmp_path):
    """`gac reproduce ur5e`, tiny (4 demonstrations per law, 2 trials per cell, case 1 only): the expert's data
    collected on the UR5e (the collection's emulated arm is the runtime config's, not the shipped LR Mate) at its 2 ms,
    the four admittance policies evaluated at the period they were trained at, no paper's number in any cell."""
    from gac_runtime.data.dataset import episode_files, read_episode

    r = gac("reproduce", "ur5e", "--scale", "0.011", "--epochs", "5", "--tasks", "case1", "--out", str(tmp_path),
            timeout=600)
    assert r.returncode == 0, r.stderr
    s = json.loads((tmp_path / "ur5e.json").read_text())
    assert s["robot"] == "ur5e" and s["velocity_period_s"] == 0.002 and s["tasks"] == ["case1"]
    assert set(s["cells"]) == {"GAC+GCEV", "CAC+CEV", "GAC+CEV", "CAC+GCEV"}
    assert all(c["paper"] is None for row in s["cells"].values() for c in row.values())
    assert set(s["transfer_test"]) == {"case1"} and 0 < s["transfer_test"]["case1"] <= 1  # GAC+GCEV against CAC+CEV
    for law in ("gac", "cac"):
        assert s["stages"][f"collect_{law}"]["successes"] == 4
        meta = read_episode(episode_files(tmp_path / f"data_{law}")[0]).meta
        assert meta["robot"] == "ur5e" and meta["period_s"] == 0.002, meta
    assert {d["period_s"] for d in s["details"]} == {0.002} and {d["robot"] for d in s["details"]} == {"ur5e"}
    md = (tmp_path / "ur5e.md").read_text()
    assert md.startswith("The admittance transfer study on the UR5e (the paper has no such table)") and "/ —" in md


@needs_ur_rtde
def test_an_emergency_stop_mid_motion_is_named_and_the_robot_refused_until_reset(ur_emulator, tmp_path):
    """The pendant's emergency stop pressed while the runtime streams (SIGUSR1 to the emulator): the runtime ends in
    the robot's named emergency stop, the arm braked within its limits; the next run is refused at the pre-flight
    while the button is down, and, released, until the arm is powered on again."""
    host, emu = ur_emulator(log_level="info")
    run = start_streaming(host, emu, tmp_path)
    time.sleep(0.5)
    os.kill(emu.pid, signal.SIGUSR1)
    out, err = run.communicate(timeout=60)
    s = json.loads((tmp_path / "run.json").read_text())
    assert run.returncode == 3 and s["stop_reason"] == "robot_error" and "robot emergency stop" in s["message"], (out, err)
    assert "Traceback" not in err
    r = run_ur(host, timeout=60)
    assert r.returncode == 3 and "the robot's safety is not normal (Safetystatus: ROBOT_EMERGENCY_STOP)" in r.stderr
    os.kill(emu.pid, signal.SIGUSR2)
    time.sleep(0.1)
    r = run_ur(host, timeout=60)
    assert r.returncode == 3 and "the robot is not running (Robotmode: POWER_OFF)" in r.stderr, r.stderr


@needs_ur_rtde
def test_the_link_in_lockstep_with_an_ati_box_beside_the_arm_inserts(ur_emulator, tmp_path):
    """The emulated controller in lockstep (a cycle per speedJ) and the F/T from an ATI Net F/T box beside the arm
    (--ft rdt) instead of the wrist sensor: inserted, the box's samples read, the controller's cycles the commands'."""
    from gac_runtime.apps.procs import free_udp_port

    box = free_udp_port()
    host, emu = ur_emulator("--mode", "lockstep", "--ft", "rdt", "--ft-port", str(box), "--sessions", "1",
                            "--summary-json", str(tmp_path / "emu.json"))
    r = run_ur(host, "--ft", "rdt", "--ft-host", host, "--ft-port", str(box), "--summary-json",
               str(tmp_path / "run.json"), timeout=90)
    assert r.returncode == 0, (r.stdout, r.stderr)
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["success"] and s["link"]["commands"] > 1000 and s["link"]["commands_refused"] == 0
    emu.wait(timeout=20)
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["netft"].get("start_realtime", 0) >= 1 and e["ur"]["rt_commands"] >= s["link"]["commands"] - 5
    assert e["controller"]["protective_stops"] == 0


@needs_ur_rtde
def test_a_stalled_runtime_is_stopped_by_the_scripts_watchdog_and_says_so(ur_emulator, tmp_path):
    """The runtime frozen 100 ms mid-motion (SIGSTOP, SIGCONT): the control script's RTDE watchdog (50 Hz: 20 ms) stops
    the program on the controller; the runtime, thawed, ends in the robot's named watchdog stop, one line, exit 3."""
    host, emu = ur_emulator(log_level="info")
    run = start_streaming(host, emu, tmp_path)
    time.sleep(0.4)
    os.kill(run.pid, signal.SIGSTOP)
    time.sleep(0.1)
    os.kill(run.pid, signal.SIGCONT)
    out, err = run.communicate(timeout=60)
    s = json.loads((tmp_path / "run.json").read_text())
    assert run.returncode == 3 and s["stop_reason"] == "robot_watchdog_stop", (s["stop_reason"], err)
    assert "the control script stopped" in s["message"] and "Traceback" not in err
    stop(emu)
    assert "ur_watchdog_stop" in emu.stderr.read()


@pytest.mark.slow
@pytest.mark.long(25)
@needs_ur_rtde
def test_ft_calibrate_over_the_wrist_sensor_finds_the_tool(ur_emulator, tmp_path):
    """`gac ft-calibrate` over the UR link with the e-Series' own wrist sensor (--ft robot: actual_TCP_force moved to the
    F/T frame, the tool's weight put back): the poses within the UR's limits, and the tool the model carries found,
    0.5 kg at 30 mm along the sensor's axis."""
    host, _ = ur_emulator("--mode", "lockstep")
    r = gac("ft-calibrate", "--robot", "ur5e", "--link", "ur", "--host", host, "--speed-scale", "0.8", "--samples", "10",
            "--out", str(tmp_path / "cal.yaml"), log_level="warning", timeout=120)
    assert r.returncode == 0, r.stderr
    line = r.stdout.strip().splitlines()[-1]
    mass = float(line.split("tool mass ")[1].split(" kg")[0])
    com = [float(v) for v in line.split("centre of mass [")[1].split("]")[0].split(",")]
    assert mass == pytest.approx(0.5, abs=0.005) and com == pytest.approx([0.0, 0.0, 0.030], abs=0.002), line
