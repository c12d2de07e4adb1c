"""Contact that means something at the paper's scales: how deep the peg sinks into the hole's walls in the emulator
(measured, per cycle, over expert insertions), and a hole-pose error the controller is not told of."""

from dataclasses import replace

import numpy as np
import pytest

from gac_runtime.apps.expert import ExpertSchedule, ScriptedExpert
from gac_runtime.common import log
from gac_runtime.control.stop import StopReason
from gac_runtime.control.task import ContactConfig, MountConfig, PoseErrorConfig, Task, load_task
from gac_runtime.core import geometry as G
from gac_runtime.core.mapping import PAPER_MAPPING
from gac_runtime.data.dataset import Dataset
from gac_runtime.runtime import Runtime, load_run_config, make_robot


def _expert(task: Task, seed: int, **overrides):
    """One expert insertion on the in-process arm (8 ms admittance, the shipped stops); (summary, peak penetration m)."""
    log.configure("error")
    ov = {"gain_channel.enabled": False, "loop.pacing": "robot", "link.kind": "sim", "link.sim.seed": seed,
          "episode.seed": seed, **overrides}
    cfg = load_run_config(overrides=ov)
    robot = make_robot(cfg, task)
    s = Runtime(cfg, robot, task, source=ExpertSchedule(ScriptedExpert(seed=seed), PAPER_MAPPING)).run()
    return s, robot.controller.session_peak_penetration_m


def _with(task_name: str, **hole) -> Task:
    base = load_task(task_name)
    return Task(replace(base.cfg, hole=replace(base.cfg.hole, **hole)))


def _mujoco_default(task_name: str, **hole) -> Task:
    """The task on MuJoCo's default contact, a rigid fixture and the emulator's own step: where the project started."""
    return _with(task_name, contact=ContactConfig(), mount=MountConfig(), **hole)


@pytest.mark.slow
def test_at_005_mm_the_paper_tasks_contact_keeps_the_peg_within_half_the_clearance_where_mujocos_default_does_not():
    """paper_hw_default (0.05 mm per side): six expert insertions touch the walls; with the shipped contact (1 ms on a
    0.25 ms step, 1 kg mount) the peg sinks less than half the clearance (issue 11's bound; measured 0.0097 mm at most),
    with MuJoCo's default more than twice it (0.21 mm). The 2 ms contact before held 0.0205 mm on one CPU and 0.027 on
    another (an AMD EPYC's round-off sent seed 1 on another path): no margin; this one stays under half the bound."""
    shipped = load_task("paper_hw_default")
    clearance = shipped.hole_geometry.clearance
    ours = [_expert(shipped, seed) for seed in range(6)]
    theirs = [_expert(_mujoco_default("paper_hw_default"), seed) for seed in range(6)]
    assert all(s.success for s, _ in ours)
    assert sum(p > 0 for _, p in ours) >= 3  # contact happened: the bound below is not vacuous
    assert max(p for _, p in ours) < 0.5 * clearance
    assert max(p for _, p in theirs) > 2 * clearance


@pytest.mark.slow
def test_at_05_mm_a_hole_pose_error_beyond_the_clearance_forces_contact_and_the_peg_sinks_under_a_tenth_of_it():
    """paper_default (0.5 mm) with the hole within +-1 mm of where the controller is told: on seeds 1, 2, 4 the error
    exceeds the clearance and the peg lands on the rim and presses there. The shipped contact holds it to 0.0006-0.0065
    mm (issue 11's bound: 10 % of the clearance, 0.05 mm), MuJoCo's default to 0.24-0.31 mm."""
    err = PoseErrorConfig((0.001, 0.001, 0.0))
    task = _with("paper_default", pose_error=err)
    ours = [_expert(task, seed)[1] for seed in (1, 2, 4)]
    theirs = [_expert(_mujoco_default("paper_default", pose_error=err), seed)[1] for seed in (1, 2, 4)]
    assert all(p > 0 for p in ours)
    assert max(ours) < 0.1 * task.hole_geometry.clearance
    assert max(ours) < 0.25 * min(theirs)


@pytest.mark.slow
def test_the_torque_driven_arms_impacts_stay_within_a_tenth_of_the_clearance():
    """The paper's GIC on the torque-driven arm, force stops dropped as in Table I: on paper_train it meets the rim at
    up to 0.25 m/s. Seeds 0, 1, 5: the shipped contact holds the peg to 0.004-0.008 mm, the previous one (5 ms on a
    rigid fixture at 1 ms) let it sink 0.063-0.089 mm, past the bound on every one."""
    from gac_runtime.apps.reproduce import TABLE1, table_overrides
    from gac_runtime.runtime.config import torque_overrides

    torque = {**torque_overrides(), "controller.law": "gic", **table_overrides(TABLE1)}
    task = load_task("paper_train")
    previous = _with("paper_train", contact=ContactConfig(solref=(0.005, 1.0), solimp=task.hole_geometry.contact.solimp),
                     mount=MountConfig())
    ours = [_expert(task, seed, **torque) for seed in (0, 1, 5)]
    theirs = [_expert(previous, seed, **torque)[1] for seed in (0, 1, 5)]
    assert all(s.success for s, _ in ours)
    assert all(0 < p < 0.1 * task.hole_geometry.clearance for _, p in ours)
    assert min(theirs) > 0.1 * task.hole_geometry.clearance


@pytest.mark.slow
def test_the_compliant_mount_is_what_lets_the_stiff_contact_insert():
    """The same stiff contact on a rigid fixture: the impacts of the stiff servo's tool-point inertia reach the force
    stops (150 N in the runtime, 200 N in the emulated controller), and most insertions on the 0.05 mm hole end there."""
    rigid = _with("paper_hw_default", mount=MountConfig())
    runs = [_expert(rigid, seed)[0] for seed in range(6)]
    stopped = [s for s in runs if s.stop_reason in (StopReason.FORCE_LIMIT, StopReason.ROBOT_PROTECTIVE_STOP)]
    assert len(stopped) >= 3, [str(s.stop_reason) for s in runs]


def test_the_mount_gives_along_its_axis_by_force_over_stiffness_and_holds_the_other_axes(robot):
    """A static push of 50 N on the hole block along the tilted hole's axis: it gives F/k along it, nothing across."""
    from gac_runtime.emulator.physics import ArmPhysics
    from gac_runtime.emulator.scene import peg_in_hole_scene

    task = load_task("paper_case1")  # a tilted hole: the mount's axis is the hole's, not the world's
    k = task.hole_geometry.mount.stiffness_n_m[2]
    phys = ArmPhysics(robot, scene=peg_in_hole_scene(task.hole_pose, task.hole_geometry),
                      timestep=0.0005)
    m, d = phys.model, phys.data
    hole = m.body("hole").id
    assert [m.joint(j).name for j in range(m.njnt) if m.jnt_bodyid[j] == hole] == ["hole_mount_z"]
    z_hole = task.hole_pose[:3, 2]
    d.xfrc_applied[hole, :3] = -50.0 * z_hole  # pushed into the hole, as a peg on its bottom would
    phys.step(np.zeros(6), 1.0)
    moved = d.xpos[hole] - task.hole_pose[:3, 3]  # the block's origin is the entrance
    along = float(moved @ z_hole)
    assert along == pytest.approx(-50.0 / k, rel=0.02)
    assert np.linalg.norm(moved - along * z_hole) < 1e-9


def test_the_papers_plate_surrounds_the_hole_and_its_mounted_block_passes_through_the_floor_untouched(robot):
    """paper_case3's hole stands upright at 0.35 m, so its 0.8 m plate reaches 5 cm below the floor: on its mount the
    block would be pushed out along the hole axis by the floor, were the pair not excluded. The top face is the plate's
    (a start beside the hole lands on it, as in the paper's scene), the admittance study's block stays 80 mm."""
    from gac_runtime.emulator.physics import ArmPhysics
    from gac_runtime.emulator.scene import peg_in_hole_scene

    task = load_task("paper_case3")
    phys = ArmPhysics(robot, scene=peg_in_hole_scene(task.hole_pose, task.hole_geometry), timestep=0.000125)
    m, d = phys.model, phys.data
    hole = m.body("hole").id
    wall = m.geom("hole_wall_px")
    assert 2 * (m.geom_size[wall.id][1]) == pytest.approx(0.8)  # the long wall spans the plate
    corners = [task.hole_pose @ np.array([sx * 0.4, sy * 0.4, 0.0, 1.0]) for sx in (-1, 1) for sy in (-1, 1)]
    assert min(c[2] for c in corners) < 0.0  # the plate does reach below the floor
    phys.step(np.zeros(6), 0.2)
    floor = m.geom("floor").id
    touching = [(d.contact.geom[i][0], d.contact.geom[i][1]) for i in range(d.ncon)]
    assert not any(floor in pair and hole in (m.geom_bodyid[pair[0]], m.geom_bodyid[pair[1]]) for pair in touching)
    assert np.linalg.norm(d.xpos[hole] - task.hole_pose[:3, 3]) < 1e-6
    assert load_task("default").hole_geometry.block_side == pytest.approx(0.080)


def test_the_contact_steps_the_emulator_at_its_own_physics_step_and_refuses_one_that_does_not_divide_the_cycle():
    from gac_runtime.common.errors import ConfigError
    from gac_runtime.emulator.config import EmulatorConfig
    from gac_runtime.emulator.controller import physics_step

    task = load_task("paper_hw_default")
    assert physics_step(EmulatorConfig(), task) == 0.00025  # the emulator's 1 ms refined for this contact
    assert physics_step(EmulatorConfig(physics_timestep_s=0.000125), task) == 0.000125  # a finer one stays
    assert physics_step(EmulatorConfig(), load_task("paper_default")) == 0.000125  # the torque-driven arm's tasks
    assert physics_step(EmulatorConfig(), load_task("default")) == 0.001
    odd = _with("paper_hw_default", contact=replace(task.hole_geometry.contact, physics_step_s=0.0003))
    with pytest.raises(ConfigError, match="does not divide the emulator's cycle"):
        physics_step(EmulatorConfig(), odd)


def test_without_an_error_the_paper_default_inserts_without_touching():
    """The observation the hole-pose error exists for: the expert's goal is exact and 0.5 mm is wide."""
    runs = [_expert(load_task("paper_default"), seed) for seed in range(3)]
    assert all(s.success for s, _ in runs) and all(p == 0.0 for _, p in runs)


def test_the_controller_gets_the_erroneous_goal_and_the_recording_keeps_it(tmp_path):
    """g_d in the recording is the given goal, drawn per episode within the bounds; success is judged on the true hole;
    evaluation draws another stream than training."""
    task = _with("paper_default", pose_error=PoseErrorConfig((0.0003, 0.0003, 0.0)))
    goals = {}
    for stream in ("train", "test"):
        out = tmp_path / stream
        s, _ = _expert(task, 4, **{"record.dir": str(out), "record.auto": True, "episode.seed_stream": stream})
        assert s.success
        ep = next(Dataset(out).episodes())
        g_d = ep.records["g_d"]
        assert np.allclose(g_d, g_d[0])  # one draw for the whole episode
        E = G.se3_inverse(task.g_d) @ g_d[0]
        assert 0 < np.abs(E[:2, 3]).max() <= 0.0003 and abs(E[2, 3]) < 1e-12 and np.allclose(E[:3, :3], np.eye(3))
        goals[stream] = g_d[0]
        assert task.inside(s.final_depth_m, s.final_lateral_m)  # judged in the true hole, not the one it was told of
    assert not np.allclose(goals["train"], goals["test"])
    s, _ = _expert(task, 4, **{"episode.seed_stream": "train"})
    assert s.success


@pytest.mark.parametrize("field, value, says", [("solref", (0.0, 1.0), "must be > 0"),
                                                ("solimp", (1.2, 0.95, 0.001, 0.5, 2.0), "0 < d0 < 1"),
                                                ("physics_step_s", -0.001, "finite number > 0")])
def test_a_bad_contact_says_what_is_accepted(field, value, says):
    from gac_runtime.common.errors import ConfigValueError

    with pytest.raises(ConfigValueError, match=says):
        ContactConfig(**{field: value})


@pytest.mark.parametrize("field, value, says", [("stiffness_n_m", (0.0, -1.0, 1e5), ">= 0 per axis"),
                                                ("mass_kg", 0.0, "finite number > 0"),
                                                ("damping_ratio", float("nan"), "finite number > 0")])
def test_a_bad_mount_says_what_is_accepted(field, value, says):
    from gac_runtime.common.errors import ConfigValueError

    with pytest.raises(ConfigValueError, match=says):
        MountConfig(**{field: value})


def test_a_block_too_small_for_its_hole_says_what_is_accepted():
    from gac_runtime.common.errors import ConfigValueError

    hole = load_task("paper_default").cfg.hole
    with pytest.raises(ConfigValueError, match=r"walls of at least 1 mm around the 20 mm hole \(>= 22 mm\), got 15 mm"):
        replace(hole, block_side_m=0.015)


def test_a_contact_stiffer_than_the_physics_step_allows_is_one_line(tmp_path):
    from gac_runtime.common.errors import ConfigError

    task = _with("paper_default", contact=ContactConfig(solref=(0.001, 1.0)))
    with pytest.raises(ConfigError, match="below 2 physics steps"):
        _expert(task, 0)
