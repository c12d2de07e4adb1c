"""Every bound a user can set is sane (issue 24, items 2 and 12): gain bounds against the law's discrete stability and
a hard ceiling, safety limits, the stale limit, periods and task numbers against theirs; each a one-line refusal
naming the key, what was wrong and what is accepted, before anything moves."""

import subprocess
import sys

import numpy as np
import pytest

from gac_runtime.common.errors import GacError
from gac_runtime.control.ceilings import CEILINGS, max_stable_stiffness
from gac_runtime.control.task import load_task
from gac_runtime.runtime import load_run_config


@pytest.mark.parametrize("key,value,words", [
    ("gain_channel.bounds.kp_max", [1e6, 1e6, 1e6], ["kp_max", "hard ceiling 20000 N/m"]),
    ("gain_channel.bounds.kr_max", [1500, 1500, 1500], ["kr_max", "947", "stable", "hard ceiling is 2000"]),
    ("gain_channel.bounds.kd_max", [1000, 1000, 1000, 300, 300, 300], ["kd_max", "unstable"]),
    ("safety.max_force_n", 1e308, ["max_force_n", "hard ceiling 1000 N"]),
    ("safety.max_tool_speed_m_s", 1e308, ["max_tool_speed_m_s", "0.25 m/s"]),
    ("safety.workspace.max", [1e308, 1e308, 1e308], ["workspace.max", "2 m"]),
    ("safety.workspace.min", [-1e308, -1e308, -1e308], ["workspace.min", "2 m"]),
    ("loop.stale_ticks", 100_000_000_000, ["stale_ticks", "10 s"]),
    ("controller.period_s", 1e308, ["period_s", "0.05 s"]),
    ("ft.bias_duration_s", 1e308, ["bias_duration_s", "[0, 10] s"]),
    ("gain_channel.timeout_s", 1e6, ["timeout_s", "10 s"]),
])
def test_a_bound_beyond_reason_is_refused_naming_the_key_and_the_limit(key, value, words):
    with pytest.raises(GacError) as e:
        load_run_config(overrides={key: value})
    msg = str(e.value)
    assert "\n" not in msg and all(w in msg for w in words), msg


def test_the_shipped_config_passes_and_its_bounds_are_inside_stability():
    cfg = load_run_config()
    b, c = cfg.gain_channel.bounds, cfg.controller
    for i, m in enumerate(c.inertia):
        assert b.k_max()[i] < max_stable_stiffness(m, c.period_s, 8.0)
    assert CEILINGS["stiffness_translation"].limit > max(b.kp_max) and CEILINGS["force"].limit > cfg.safety.max_force_n


def test_an_in_process_study_may_drop_the_force_stop_a_robot_link_may_not():
    """The paper's study had no force stop (gac reproduce sets 1e6 N, in-process only)."""
    assert load_run_config(overrides={"link.kind": "sim", "safety.max_force_n": 1e6}).safety.max_force_n == 1e6
    with pytest.raises(GacError, match="hard ceiling 1000 N"):
        load_run_config(overrides={"link.kind": "gac", "safety.max_force_n": 1e6})


def test_with_a_torque_law_the_ceilings_hold_and_the_admittance_stability_does_not_apply():
    load_run_config(overrides={"controller.law": "gic", "gain_channel.bounds.kp_max": [1e4, 1e4, 1e4]})
    with pytest.raises(GacError, match="hard ceiling"):
        load_run_config(overrides={"controller.law": "gic", "gain_channel.bounds.kp_max": [1e6, 1e6, 1e6]})


@pytest.mark.parametrize("text,words", [
    ("time_limit_s: 1.0e+308", ["time_limit_s", "3600 s"]),
    ("time_limit_s: 1.0e308", ["time_limit_s", "3600 s"]),  # YAML 1.1 reads it as text: taken as the number it is
    ("  rpy_noise_deg: [.nan, 15.0, 15.0]", ["rpy_noise_deg", "[0, 180]"]),
    ("  position_noise_m: [0.05, 1.0e+308, 0.0]", ["position_noise_m", "[0, 0.5]"]),
])
def test_a_task_number_beyond_reason_is_one_line(tmp_path, text, words):
    src = (load_task.__globals__["resources"].task_path("default")).read_text()
    key = text.strip().split(":")[0]
    lines = [ln for ln in src.splitlines() if not ln.strip().startswith(key + ":")]
    at = next(i for i, ln in enumerate(lines) if ln.startswith("start:" if text.startswith("  ") else "success:"))
    lines.insert(at + (2 if text.startswith("  ") else 0), text)
    if text.startswith("  "):  # inside start:, after its offset block
        at = next(i for i, ln in enumerate(lines) if ln.strip().startswith("rpy_deg") and i > at)
        lines.remove(text)
        lines.insert(at + 1, text)
    path = tmp_path / "t.yaml"
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(GacError) as e:
        load_task(str(path))
    assert "\n" not in str(e.value) and all(w in str(e.value) for w in words), str(e.value)


@pytest.mark.parametrize("args,words", [
    (("run", "--set", "gain_channel.bounds.kp_max=[1e6,1e6,1e6]"), ["kp_max", "ceiling"]),
    (("run", "--set", "safety.max_force_n=1.0e308"), ["max_force_n", "ceiling"]),
    (("run", "--stale-ticks", "100000000000"), ["stale", "10 s"]),
    (("emulator", "--set", "controller.cycle_s=1e308"), ["cycle_s"]),
])
def test_the_cli_refuses_them_in_one_line_with_exit_2(args, words):
    r = subprocess.run([sys.executable, "-m", "gac_runtime", *args], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    err = r.stderr.strip()
    assert len(err.splitlines()) == 1 and all(w in err for w in words), err


@pytest.mark.parametrize("command", ["run", "emulator"])
def test_a_task_whose_hole_is_turned_1e308_degrees_is_one_line(tmp_path, command):
    src = load_task.__globals__["resources"].task_path("default").read_text()
    path = tmp_path / "t.yaml"
    path.write_text(src.replace("rpy_deg: [0.0, 0.0, 0.0]                   # roll", "rpy_deg: [1.0e+308, 0.0, 0.0]  # roll"))
    r = subprocess.run([sys.executable, "-m", "gac_runtime", command, "--task", str(path), "--link" if command == "run" else
                        "--mode", "sim" if command == "run" else "lockstep"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "Traceback" not in r.stderr, r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "rpy_deg" in r.stderr and "360" in r.stderr, r.stderr


def test_the_damping_boxs_grid_finds_the_first_unstable_pair_each_axis_would():
    """``unstable_pair`` (all 256 matrices in one eigvals call) against the grid walked pair by pair with
    ``discrete_spectral_radius``: the same pair and radius, or None alike, on random boxes, periods and inertias."""
    from gac_runtime.control.ceilings import unstable_pair
    from gac_runtime.core.laws import discrete_spectral_radius

    def walked(m, dt, k_range, d_range):
        for k in np.geomspace(k_range[0], k_range[1], 16):
            for d in np.geomspace(d_range[0], d_range[1], 16):
                rho = discrete_spectral_radius(m, float(k), float(d), dt)
                if rho >= 1.0:
                    return float(k), float(d), rho
        return None

    rng = np.random.default_rng(0)
    found = 0
    for _ in range(200):
        m, dt = float(np.exp(rng.uniform(-2, 2))), float(rng.choice([0.001, 0.002, 0.008]))
        k0, d0 = float(np.exp(rng.uniform(0, 8))), float(np.exp(rng.uniform(-1, 6)))
        box = (k0, k0 * np.exp(rng.uniform(0, 4))), (d0, d0 * np.exp(rng.uniform(0, 4)))
        want = walked(m, dt, *box)
        assert unstable_pair(m, dt, *box) == want
        found += want is not None
    assert 20 < found < 180  # both verdicts were tried
