"""Config files load into typed dataclasses; every mistake names the file, the key path and the expectation."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from gac_runtime.common.config import ConfigError, load, to_dict
from gac_runtime.apps.freespace import DemoConfig

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def write(tmp_path, data, name="c.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data) if not isinstance(data, str) else data)
    return p


@pytest.fixture
def demo_dict():
    return yaml.safe_load((CONFIGS / "freespace.yaml").read_text())


def test_shipped_demo_config_loads():
    cfg = load(CONFIGS / "freespace.yaml", DemoConfig)
    assert cfg.controller.law == "gac"
    assert cfg.controller.period_s == 0.008
    assert isinstance(cfg.controller.inertia, tuple) and len(cfg.controller.inertia) == 6
    assert np.allclose(cfg.goal.matrix()[:3, :3].T @ cfg.goal.matrix()[:3, :3], np.eye(3))


def test_round_trip_through_to_dict(tmp_path):
    cfg = load(CONFIGS / "freespace.yaml", DemoConfig)
    again = load(write(tmp_path, to_dict(cfg)), DemoConfig)
    assert again == cfg


def test_unknown_key(tmp_path, demo_dict):
    demo_dict["controller"]["perod_s"] = 0.004
    p = write(tmp_path, demo_dict)
    with pytest.raises(ConfigError) as e:
        load(p, DemoConfig)
    assert e.value.file == str(p)
    assert e.value.key == "controller.perod_s"
    assert "unknown key" in str(e.value) and "period_s" in str(e.value)


def test_missing_key(tmp_path, demo_dict):
    del demo_dict["controller"]["inertia"]
    with pytest.raises(ConfigError, match=r"c\.yaml: controller\.inertia: missing key \(expected a list of 6 numbers\)"):
        load(write(tmp_path, demo_dict), DemoConfig)


@pytest.mark.parametrize(
    "mutate, key, words",
    [
        (lambda d: d["controller"].__setitem__("period_s", "fast"), "controller.period_s", "expected a number, got string 'fast'"),
        (lambda d: d["controller"].__setitem__("period_s", True), "controller.period_s", "got boolean"),
        (lambda d: d["controller"].__setitem__("law", "pid"), "controller.law", "one of 'gac', 'cac'"),
        (lambda d: d["controller"].__setitem__("inertia", [1, 2, 3]), "controller.inertia", "list of 6"),
        (lambda d: d["controller"]["inertia"].__setitem__(2, "x"), "controller.inertia[2]", "expected a number"),
        (lambda d: d["goal"].__setitem__("position", 3), "goal.position", "expected a list of 3"),
        (lambda d: d.__setitem__("robot", "lrmate"), "robot", "expected a mapping (RobotConfig)"),
        (lambda d: d["robot"].__setitem__("model", "ur5"), "robot.model", "unknown robot model 'ur5'"),
        (lambda d: d["controller"].__setitem__("period_s", -0.008), "controller.period_s", "> 0"),
        (lambda d: d["controller"].__setitem__("joint_speed_scale", 1.5), "controller.joint_speed_scale", "(0, 1]"),
        (lambda d: d["gains"].__setitem__("action", [2, 0, 0, 0, 0, 0]), "gains.action", "[-1, 1]"),
        (lambda d: d.__setitem__("gains", {"kp": [1, 1, 1]}), "gains.kr", "kp and kr go together"),
        (lambda d: d.__setitem__("physics_timestep_s", 0.003), "physics_timestep_s", "whole multiple"),
    ],
)
def test_wrong_values_name_the_key(tmp_path, demo_dict, mutate, key, words):
    mutate(demo_dict)
    with pytest.raises(ConfigError) as e:
        load(write(tmp_path, demo_dict), DemoConfig)
    assert e.value.key == key, str(e.value)
    assert words in str(e.value)


def test_unstable_inertia_is_refused_with_a_hint(tmp_path, demo_dict):
    demo_dict["controller"]["inertia"] = [0.3, 4, 4, 1, 1, 1]
    with pytest.raises(ConfigError, match=r"controller\.inertia: .*unstable on axis x \(translation\).*raise inertia\[0\]"):
        load(write(tmp_path, demo_dict), DemoConfig)
    # the same inertia is fine at a 1 ms period
    demo_dict["controller"]["period_s"] = 0.001
    load(write(tmp_path, demo_dict), DemoConfig)


def test_unreadable_and_malformed_files(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load(tmp_path / "nope.yaml", DemoConfig)
    with pytest.raises(ConfigError, match=r"invalid YAML: line \d+, column \d+"):
        load(write(tmp_path, "robot:\n  model: [unclosed\n"), DemoConfig)
    with pytest.raises(ConfigError, match="expected a mapping"):
        load(write(tmp_path, "- 1\n- 2\n"), DemoConfig)


def test_a_number_written_1e5_is_a_number_as_yaml_1_2_reads_it(tmp_path, demo_dict):
    """PyYAML (YAML 1.1) reads 1e5 as a string; a user writing it means the number. 1e5x stays a mistake."""
    text = yaml.safe_dump(demo_dict).replace("period_s: 0.008", "period_s: 8e-3")
    assert "period_s: 8e-3" in text and yaml.safe_load(text)["controller"]["period_s"] == "8e-3"
    assert load(write(tmp_path, text), DemoConfig).controller.period_s == 0.008
    with pytest.raises(ConfigError, match="expected a number, got string '8e-3x'"):
        load(write(tmp_path, text.replace("8e-3", "8e-3x")), DemoConfig)


def test_an_arm_named_under_robot_schedules_follows_its_own_phases():
    from gac_runtime.runtime.config import load_run_config

    lr = load_run_config()
    fr = load_run_config(overrides={"robot.model": "fr3", "link.kind": "sim"})
    assert lr.phase_schedule() == lr.schedule and lr.schedule[1].gains.action[2] == pytest.approx(0.67)
    assert fr.phase_schedule() == fr.robot_schedules["fr3"] != fr.schedule
    assert [p.name for p in fr.phase_schedule()] == ["orient", "approach", "insert"]  # the tilt out first
    assert all(a == -1.0 for p in fr.phase_schedule() for a in p.gains.action[3:])  # the FR3's soft rotation
    assert hash(lr) == hash(load_run_config())  # a run config stays hashable, as frozen configs are
    for value, words in (({"ur10": [{"name": "a", "gains": {"action": [0.0] * 6}}]}, "no arm of that name; the arms: fr3"),
                         ({"fr3": []}, "needs at least one phase")):
        with pytest.raises(ConfigError, match=words):
            load_run_config(overrides={"robot_schedules": value})
