"""The runtime's Franka link (issue 26 items 4-5): `gac run --link franka` over FCI through pylibfranka against the
emulated FR3 in another process; its pre-flight refusals in one line; a stalled runtime ends in the robot's named
communication reflex, nothing moving after it; the dry run sends nothing."""

import json
import os
import signal
import subprocess
import time

import pytest

from gac_runtime.apps.procs import free_loopback_host

from conftest import ENV, gac, gac_argv, gac_here, stop

pytest.importorskip("pylibfranka", reason="the 'franka' extra (pip install -e .[franka]) brings it")


@pytest.fixture
def fr3(arm_emulator):
    """``fr3(*args)``: a realtime emulated FR3 serving FCI on a loopback address of its own; returns (host, process)."""
    return lambda *args, log_level="warning": arm_emulator("fr3", "fci", 1337, *args, log_level=log_level)


def quick_stall_task(tmp_path) -> str:
    """The default task whose stall check fires after 0.5 s still (a dry run ends there: the arm never moves)."""
    import yaml

    from gac_runtime.common import resources

    d = yaml.safe_load(resources.config_path("tasks/default.yaml").read_text())
    d["stuck"]["duration_s"] = 0.5
    p = tmp_path / "default_quick_stall.yaml"
    p.write_text(yaml.safe_dump(d))
    return str(p)


def run_franka(host, *args, timeout=90):
    return gac("run", "--robot", "fr3", "--link", "franka", "--host", host, "--period", "0.001", "--no-gain-channel",
               "--quiet", *args, timeout=timeout)


@pytest.mark.serial  # two processes at 1 kHz: the timing-sensitive pass
def test_gac_demo_on_the_fr3_inserts_over_fci_in_velocity_mode(tmp_path):
    """`gac demo --robot fr3`: the emulator and the runtime as two processes, FCI on a loopback address, GAC through
    the joint-velocity generator at 1 kHz: inserted, no reflex, no command beyond the FR3's limits. (How many commands
    come in time is the 1 kHz benchmark's figure, not a test's: it depends on the host's load.)"""
    out = tmp_path / "demo.json"
    r = gac("demo", "--robot", "fr3", "--summary-json", str(out), timeout=120)
    if not (r.returncode == 0 and "RESULT: INSERTED" in r.stdout):
        pytest.fail(f"rc {r.returncode}\n{r.stdout}\n{r.stderr}")  # whole: the runtime's and the robot's words
    s = json.loads(out.read_text())
    emu = s["emulator"]
    assert emu["protocol"] == "franka" and emu["reflexes_by_error"] == {} and emu["controller"]["limit_violations"] == 0
    assert emu["fci"]["commands_valid"] > 1000 and emu["fci"]["moves"] == 1
    assert s["run"]["link"]["reflexes"] == 0 and s["run"]["success"]


@pytest.mark.slow
def test_gic_over_fci_inserts_on_a_tilted_hole_with_the_fr3s_schedule(tmp_path):
    """`gac demo --robot fr3 --law gic` in torque mode, lockstep: the FR3's own schedule (robot_schedules.fr3) inserts
    on case1's tilted hole without touching the collision thresholds (with the LR Mate's, the peg met the rim at
    160-380 N and the robot's cartesian reflex ended the run)."""
    out = tmp_path / "demo.json"
    r = gac("demo", "--robot", "fr3", "--law", "gic", "--task", "case1", "--mode", "lockstep", "--summary-json", str(out),
            timeout=120)
    if not (r.returncode == 0 and "RESULT: INSERTED" in r.stdout):
        pytest.fail(f"rc {r.returncode}\n{r.stdout}\n{r.stderr}")
    s = json.loads(out.read_text())
    assert s["run"]["law"] == "gic" and s["run"]["success"] and s["run"]["link"]["reflexes"] == 0
    emu = s["emulator"]
    assert emu["reflexes_by_error"] == {} and emu["controller"]["limit_violations"] == 0
    assert emu["controller"]["peak_force_n"] < 20.0  # far below the 60 N thresholds link.franka sets
    assert "gains from schedule (fr3's)" in r.stdout


@pytest.mark.slow
def test_a_stalled_runtime_ends_in_the_robots_named_communication_reflex_and_nothing_moves_after(fr3, tmp_path):
    """GIC over FCI (torque mode); the runtime frozen 80 ms (SIGSTOP, SIGCONT): more than 20 commands missed in a
    row, the robot's communication reflex; the runtime ends in a named fault with the robot's error in one line, and
    the arm stands after it. The next connection finds the robot in reflex: refused in one line; with
    link.franka.recover it is recovered and runs."""
    host, emu = fr3("--sessions", "3", "--summary-json", str(tmp_path / "emu.json"), log_level="info")
    run = subprocess.Popen(gac_argv("run", "--robot", "fr3", "--link", "franka", "--host", host, "--period", "0.001",
                                    "--law", "gic", "--no-gain-channel", "--quiet", "--summary-json",
                                    str(tmp_path / "run.json")), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                           text=True, env=ENV)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and "fci_move" not in emu.stderr.readline():
        pass  # the robot's log says when the runtime's torque motion started
    time.sleep(0.3)
    os.kill(run.pid, signal.SIGSTOP)
    time.sleep(0.08)
    os.kill(run.pid, signal.SIGCONT)
    out, err = run.communicate(timeout=60)
    s = json.loads((tmp_path / "run.json").read_text())
    assert s["stop_reason"] == "robot_watchdog_stop" and "communication_constraints_violation" in s["message"], (out, err)
    assert run.returncode == 3 and "Traceback" not in err
    assert "robot watchdog stop" in err and "reflex: communication_constraints_violation" in err
    r = run_franka(host, "--law", "gic", timeout=60)
    assert r.returncode == 3 and "the robot is in reflex (communication_constraints_violation)" in r.stderr, r.stderr
    assert "link.franka.recover: true" in r.stderr and "Traceback" not in r.stderr
    r = run_franka(host, "--law", "gic", "--dry-run", "--task", quick_stall_task(tmp_path), "--set",
                   "link.franka.recover=true", timeout=60)
    assert r.returncode == 0 and "franka_recovering" in r.stderr and "DRY RUN ENDED" in r.stdout, (r.stdout, r.stderr)
    emu.wait(timeout=20)
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["reflexes_by_error"].get("communication_constraints_violation", 0) >= 1 and e["fci"]["recoveries"] == 1
    # the 20 in a row were missed 0.3 s into the motion, not in its first 100 cycles: counted apart from a start's
    assert e["fci"]["cycles_missed"] - e["fci"]["cycles_missed_at_start"] >= 20
    stood = e["arms"]["velocity"]  # after the reflex the joint impedance holds the arm where it stopped
    assert stood["limit_violations"] == 0


def test_pre_flight_mistakes_are_one_line(fr3, tmp_path):
    """No robot at the host; a wrong period (none given: the link's own); --port on a link whose robot listens on 1337;
    pylibfranka missing."""
    host = free_loopback_host(1337)
    r = run_franka(host, "--set", "link.franka.connect_timeout_s=0.5", timeout=30)
    assert r.returncode == 3 and f"no FCI at {host}:" in r.stderr and "is the robot on" in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    r = gac_here("run", "--robot", "fr3", "--link", "franka", "--host", host, "--port", "1400", "--no-gain-channel")
    assert r.returncode == 2 and "--port: link franka's robot listens on port 1337 always; give --host" in r.stderr
    r = gac_here("run", "--robot", "fr3", "--link", "franka", "--host", host, "--period", "0.008",  # before any Robot
                 "--no-gain-channel")
    assert r.returncode == 3 and "FCI cycles every 1 ms; controller.period_s is 0.008 s (set --period 0.001)" in r.stderr
    # without --period the link's own cycle is the period (the shipped 8 ms is J519's): on to the connect
    r = gac_here("run", "--robot", "fr3", "--link", "franka", "--host", host, "--no-gain-channel", "--set",
                 "link.franka.connect_timeout_s=0.5")
    assert r.returncode == 3 and f"no FCI at {host}:" in r.stderr and "period_from_link" in r.stderr, r.stderr
    fake = tmp_path / "site"
    (fake / "pylibfranka").mkdir(parents=True)
    (fake / "pylibfranka" / "__init__.py").write_text("raise ImportError('no libfranka here')\n")
    env = {**ENV, "PYTHONPATH": f"{fake}{os.pathsep}{ENV.get('PYTHONPATH', '')}"}
    r = subprocess.run(gac_argv("run", "--robot", "fr3", "--link", "franka", "--host", host, "--period", "0.001",
                                "--no-gain-channel"), capture_output=True, text=True, env=env, timeout=30)
    assert r.returncode == 3 and "--link franka needs Franka's own library: pip install 'gac_runtime[franka]'" in r.stderr
    assert "Traceback" not in r.stderr


def test_a_dry_run_reads_the_robot_runs_the_law_and_sends_nothing(fr3, tmp_path):
    host, emu = fr3("--sessions", "1", "--summary-json", str(tmp_path / "emu.json"))
    r = run_franka(host, "--dry-run", "--task", quick_stall_task(tmp_path), "--summary-json", str(tmp_path / "run.json"),
                   timeout=60)
    lines = r.stdout.splitlines()
    assert lines[0].startswith("gac run: DRY RUN (no motion started: nothing is sent) GAC"), r.stdout
    dry = [x for x in lines if x.startswith("DRY RUN: nothing moved.")]
    assert dry and "of the robot's limits" in dry[0] and "within them" in dry[0], r.stdout
    emu.wait(timeout=20)
    e = json.loads((tmp_path / "emu.json").read_text())
    assert e["fci"]["moves"] == 0 and e["fci"]["commands"] == 0 and e["fci"]["cycles"] > 400
    assert json.loads((tmp_path / "run.json").read_text())["ticks"] > 400  # the law ran on the robot's states


@pytest.mark.slow
def test_ft_calibrate_and_teach_set_up_the_fr3_over_fci(fr3, tmp_path):
    """`gac ft-calibrate` and `gac teach` on the FR3 through pylibfranka (the lockstep emulator, with its Net F/T box):
    the wrist poses are the FR3's last three joints within its limits, the first command follows the first state at
    once (the kernels loaded before the link connects: their first load was a communication reflex), the tool's mass
    and centre of mass come out of the box's readings, and the taught task is one the runtime reads."""
    import numpy as np
    import yaml

    from gac_runtime.control.task import load_task
    from gac_runtime.emulator.controller import EmulatedController
    from gac_runtime.model.registry import get_robot
    from gac_runtime.apps.procs import free_udp_port

    box = free_udp_port()
    host, emu = fr3("--mode", "lockstep", "--ft", "rdt", "--ft-port", str(box))
    link = ("--robot", "fr3", "--link", "franka", "--host", host, "--period", "0.001")
    r = gac("ft-calibrate", *link, "--ft", "rdt", "--ft-host", host, "--ft-port", str(box), "--out",
            str(tmp_path / "cell.yaml"), "--summary-json", str(tmp_path / "calib.json"), "--spread-deg", "25",
            "--speed-scale", "0.5", "--samples", "10", log_level="warning")
    assert r.returncode == 0, r.stderr
    res = json.loads((tmp_path / "calib.json").read_text())
    ph = EmulatedController(get_robot("fr3")).physics  # what MuJoCo's model hangs on the sensor
    assert res["tool_mass_kg"] == pytest.approx(float(ph.model.body_subtreemass[ph.tool_body]), rel=0.01), res
    np.testing.assert_allclose(res["tool_com_m"], [0.0, 0.0, 0.030], atol=1e-3)
    assert res["poses"] == 7 and "franka_reflex" not in r.stderr
    r = gac("teach", *link, "--from", "default", "--out", str(tmp_path / "taught.yaml"), log_level="warning")
    assert r.returncode == 0 and "franka_reflex" not in r.stderr, r.stderr
    assert load_task(str(tmp_path / "taught.yaml")).name == "taught"
    assert yaml.safe_load((tmp_path / "cell.yaml").read_text())["ft"]["tool_mass_kg"] == pytest.approx(res["tool_mass_kg"], abs=1e-5)


def test_calibration_poses_turn_the_wrist_of_any_arm_and_refuse_a_spread_beyond_its_limits():
    import numpy as np

    from gac_runtime.apps.setup import calibration_poses
    from gac_runtime.common.errors import UsageError
    from gac_runtime.model.registry import get_robot

    for name, wrist in (("lrmate200id7l", [3, 4, 5]), ("fr3", [4, 5, 6])):
        d = get_robot(name)
        poses = calibration_poses(d.q_home, 40.0, d.q_min, d.q_max)
        moved = {int(j) for q in poses for j in np.flatnonzero(np.abs(q - np.array(d.q_home)) > 1e-12)}
        assert len(poses) == 7 and moved == set(wrist), (name, moved)
    d = get_robot("fr3")
    with pytest.raises(UsageError, match=r"--spread-deg 150: a calibration pose puts J\d at .* beyond its limits .* at "
                                         r"most \d+ fits this arm's home"):
        calibration_poses(d.q_home, 150.0, d.q_min, d.q_max)


def test_the_emulated_cells_net_ft_box_binds_the_cells_address():
    """`gac emulator --protocol fci --host H --ft rdt`: the arm on TCP 1337 of H and its Net F/T box on UDP of H too (it
    bound 127.0.0.1 whatever --host said); --ft-host puts the box elsewhere."""
    host = free_loopback_host(1337)
    for extra, box in (((), host), (("--ft-host", "127.0.0.1"), "127.0.0.1")):
        p = subprocess.Popen(gac_argv("--log-level", "error", "emulator", "--robot", "fr3", "--protocol", "fci", "--host",
                                      host, "--ft", "rdt", "--ft-port", "0", "--duration", "30", *extra),
                             stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True, env=ENV)
        try:
            line = p.stdout.readline()
        finally:
            stop(p)
        assert f"fci://{host}:1337" in line and f"Net F/T box on udp://{box}:" in line, line



def test_the_force_stop_sits_below_the_fr3s_collision_reflex():
    """The FR3's own Cartesian collision reflex (link.franka.collision_force, set at every connect) ends a motion in a
    reflex that needs a recovery: the runtime's force stop is kept at 90 % of its lowest force threshold, so that the
    runtime stops first, named; a tighter configured stop stays, and a link without such a reflex keeps the config's."""
    import numpy as np

    from gac_runtime.core import tick as T
    from gac_runtime.model.registry import get_robot
    from gac_runtime.robots.franka.config import FrankaConfig
    from gac_runtime.robots.franka.robot import FrankaRobot
    from gac_runtime.robots.replay import ReplayRobot
    from gac_runtime.runtime import Runtime, load_run_config

    desc = get_robot("fr3")
    ov = {"robot.model": "fr3", "controller.law": "gic", "controller.period_s": 0.001, "gain_channel.enabled": False}
    for collision, configured, want in (((60.0, 70.0, 80.0, 20.0, 20.0, 20.0), 150.0, 54.0),
                                        ((60.0,) * 3 + (20.0,) * 3, 40.0, 40.0)):
        cfg = load_run_config(overrides={**ov, "link.kind": "franka", "safety.max_force_n": configured})
        robot = FrankaRobot(FrankaConfig(collision_force=collision), desc)  # (pylibfranka is imported at connect)
        rt = Runtime(cfg, robot)
        assert rt.step.safety.cfg.max_force_n == pytest.approx(want)
        assert rt.step.safety.stop_for(0, 55.0, np.zeros(3), 0.0)[1] == f"contact force 55.0 N over the limit {want:g} N"
        c = rt.step.compiled  # the compiled tick packs the same stop
        assert c is not None and c.P[c.I[T.O_SAFETY] + 6] == pytest.approx(want)
    zeros = {k: np.zeros((1, m)) for k, m in (("q", 7), ("qdot", 7), ("wrench", 6))}
    other = ReplayRobot(desc.qdot_max, {"seq": np.zeros(1), "bits": np.zeros(1), **zeros})
    assert Runtime(load_run_config(overrides={**ov, "link.kind": "sim"}), other).step.safety.cfg.max_force_n == 150.0
