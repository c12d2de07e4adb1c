"""MuJoCo physics of the arm: the model from the shared MJCF, velocity-servoed or torque-driven joints, F/T sensor.

``actuation="velocity"`` (the MJCF as shipped): the servo of each joint is what an industrial drive does with a
streamed velocity: a stiff position loop on the integral of the command (MuJoCo ``intvelocity``: q_ref = integral of
qdot_cmd) plus velocity feedback on the command itself (``velocity``). Both actuators of a joint take the same
control, qdot_cmd in rad/s. The bodies' weight is compensated (``gravcomp``), as the drive's own loop would.

``actuation="torque"``: one motor per joint takes the joint torque in N m, clipped to ``TorqueDriveConfig.tau_max``;
armature and joint damping are those of a torque-driven arm (``TorqueDriveConfig``) instead of the values that stand
in for a stiff velocity servo. Gravity is compensated only where the robot's own controller does it in torque mode
(``RobotDescription.torque.gravity_compensated``: a Franka's FCI); otherwise the law adds G(q).
"""

from __future__ import annotations

from collections.abc import Callable

import mujoco
import numpy as np

from gac_runtime.common.errors import ModelError
from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.emulator.config import ACTUATIONS, TorqueDriveConfig
from gac_runtime.model.description import RobotDescription

SceneEditor = Callable[[mujoco.MjSpec], None]

def torque_drive(robot: RobotDescription, dyn: TorqueDriveConfig) -> SceneEditor:
    """Turn the MJCF's velocity servos into joint motors; gravity no longer compensated unless the robot does it."""
    dyn = dyn.for_robot(robot)

    def edit(spec: mujoco.MjSpec) -> None:
        if not robot.torque.gravity_compensated:
            for b in spec.bodies:
                b.gravcomp = 0.0
        for name, arm, damp in zip(robot.joint_names, dyn.armature, dyn.damping):
            j = spec.joint(name)
            j.armature = arm
            j.damping = [damp, 0.0, 0.0]  # MuJoCo 4: linear, then higher-order terms
        acts = list(spec.actuators)
        for a in acts[robot.dof:]:
            spec.delete(a)
        for a, tau in zip(acts[: robot.dof], dyn.tau_max):
            a.set_to_motor()
            a.ctrllimited, a.ctrlrange = 1, [-tau, tau]
            a.actlimited = 0

    return edit


def _pose_from(pos, mat) -> np.ndarray:
    g = np.eye(4)
    g[:3, :3] = np.asarray(mat).reshape(3, 3)
    g[:3, 3] = pos
    return g


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    return q


def add_floor(spec: mujoco.MjSpec) -> None:
    """A collision floor at z = 0 (the arm base stands on it)."""
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[2.0, 2.0, 0.05],
        contype=1,
        conaffinity=1,
        rgba=[0.8, 0.8, 0.8, 1.0],
    )


class ArmPhysics:
    """One MuJoCo world holding the arm; advance it with ``step(qdot_cmd, duration)``."""

    def __init__(
        self,
        robot: RobotDescription,
        flange_T_tool=None,
        *,
        timestep: float = 0.001,
        scene: SceneEditor | None = add_floor,
        actuation: str = "velocity",
        torque: TorqueDriveConfig = TorqueDriveConfig(),
    ):
        if actuation not in ACTUATIONS:
            raise ModelError(f"actuation: expected one of {ACTUATIONS}, got {actuation!r}")
        self.robot = robot
        self.actuation = actuation
        self.kernels = K.AVAILABLE  # ``penetration`` compiled; False: its numpy reference lines
        spec = mujoco.MjSpec.from_file(str(robot.model_path))
        spec.option.timestep = timestep
        if actuation == "torque":
            torque_drive(robot, torque)(spec)
        if scene is not None:
            scene(spec)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        n = robot.dof
        self.joint_ids = np.array([m.joint(j).id for j in robot.joint_names])
        self.qpos_adr = m.jnt_qposadr[self.joint_ids]
        self.dof_adr = m.jnt_dofadr[self.joint_ids]
        # the arm's joints are consecutive in qpos and qvel (one hinge each): slices read them without fancy indexing
        self._qpos_sl = _as_slice(self.qpos_adr)
        self._qvel_sl = _as_slice(self.dof_adr)
        if actuation == "torque":
            if m.nu != n or m.na != 0:
                raise ModelError(f"{robot.model_path}: torque drive expected {n} motors, found nu={m.nu}, na={m.na}")
        elif m.nu != 2 * n or m.na != n:
            raise ModelError(
                f"{robot.model_path}: expected {n} intvelocity + {n} velocity actuators, "
                f"found nu={m.nu}, na={m.na}"
            )
        self.tool_site = m.site(robot.tool_site).id
        self.flange_site = m.site(robot.flange_site).id
        self.ft_site = m.site(robot.ft_site).id
        self.tool_body = m.site_bodyid[self.ft_site]  # body below the sensor: holder + peg
        self._ft_force_adr = m.sensor_adr[m.sensor("ft_force").id]
        self._ft_torque_adr = m.sensor_adr[m.sensor("ft_torque").id]
        a = int(self._ft_force_adr)  # the 6-axis reading as one slice where the torque follows the force in sensordata
        self._ft_six = slice(a, a + 6) if self._ft_torque_adr == a + 3 else None
        self.set_tool(robot.flange_T_tool if flange_T_tool is None else flange_T_tool)
        self._wrench_world = None  # external (F, tau) at the tool point, world axes
        hole = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "hole")
        self._hole_body = hole if hole >= 0 else None
        # views into the model's and data's own buffers (MuJoCo never moves them), taken once: each attribute read of an
        # MjData array builds a new numpy wrapper, a cost a 500 Hz loop pays a dozen times a cycle
        self._geom_bodyid = m.geom_bodyid
        self._ctrl_arm = self.data.ctrl[:n]
        self._ctrl_servo = self.data.ctrl[n:] if actuation == "velocity" else None
        self._ft_xmat = self.data.site_xmat[self.ft_site]
        self._steps = {}  # duration (s) -> physics substeps
        self.reset(robot.q_home)

    # ------------------------------------------------------------------ set-up
    def set_tool(self, flange_T_tool) -> None:
        """Place the tool site at flange_T_tool (4x4, in the flange frame)."""
        flange_T_tool = G.check_se3(flange_T_tool, "flange_T_tool")
        m = self.model
        if m.site_bodyid[self.tool_site] != m.site_bodyid[self.flange_site]:
            raise ModelError("the tool and flange sites must sit in the same body")
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.site_quat[self.flange_site])
        body_T_flange = _pose_from(m.site_pos[self.flange_site], R)
        body_T_tool = body_T_flange @ flange_T_tool
        m.site_pos[self.tool_site] = body_T_tool[:3, 3]
        m.site_quat[self.tool_site] = _quat_from_matrix(body_T_tool[:3, :3])
        # a site compiled in its body's orientation (the FR3's) is flagged so and its quat skipped: not any more
        m.site_sameframe[self.tool_site] = mujoco.mjtSameFrame.mjSAMEFRAME_NONE

    def reset(self, q, qdot=None) -> None:
        """Put the arm at q (rad) at rest, with the servo references at q."""
        d = self.data
        mujoco.mj_resetData(self.model, d)
        d.qpos[self.qpos_adr] = q
        if qdot is not None:
            d.qvel[self.dof_adr] = qdot
        if self.actuation == "velocity":
            d.act[:] = q
        d.ctrl[:] = 0.0
        mujoco.mj_forward(self.model, d)

    # ------------------------------------------------------------------ stepping
    def set_tool_wrench(self, force_world=None, torque_world=None) -> None:
        """Hold an external wrench on the tool, applied at the tool point, world axes (None clears it)."""
        if force_world is None and torque_world is None:
            self._wrench_world = None
            self.data.xfrc_applied[self.tool_body] = 0.0
            return
        F = np.zeros(3) if force_world is None else np.asarray(force_world, dtype=float)
        tau = np.zeros(3) if torque_world is None else np.asarray(torque_world, dtype=float)
        self._wrench_world = (F.copy(), tau.copy())
        self._apply_wrench()

    def _apply_wrench(self) -> None:
        if self._wrench_world is None:
            return
        F, tau = self._wrench_world
        d = self.data
        lever = d.site_xpos[self.tool_site] - d.xipos[self.tool_body]  # tool point relative to the COM
        d.xfrc_applied[self.tool_body, :3] = F
        d.xfrc_applied[self.tool_body, 3:] = tau + np.cross(lever, F)

    def step(self, cmd, duration: float) -> None:
        """Hold the command for ``duration`` seconds of physics: qdot_cmd (rad/s), or the joint torques (N m) when
        torque-driven (MuJoCo clips them to the motors' range)."""
        d = self.data
        self._ctrl_arm[:] = cmd
        if self._ctrl_servo is not None:
            self._ctrl_servo[:] = cmd
        n = self._steps.get(duration)
        if n is None:
            n = self._steps[duration] = max(1, int(round(duration / self.model.opt.timestep)))
        if self._wrench_world is None:
            mujoco.mj_step(self.model, d, nstep=n)
        else:
            for _ in range(n):  # the lever arm moves with the tool
                self._apply_wrench()
                mujoco.mj_step(self.model, d)

    # ------------------------------------------------------------------ state
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        return self.data.qpos[self._qpos_sl].copy()

    @property
    def qdot(self) -> np.ndarray:
        return self.data.qvel[self._qvel_sl].copy()

    @property
    def q_view(self) -> np.ndarray:
        """``q`` without the copy (a view when the joints' addresses are consecutive): read it, do not keep it."""
        return self.data.qpos[self._qpos_sl]

    @property
    def qdot_view(self) -> np.ndarray:
        """``qdot`` without the copy: read it, do not keep it."""
        return self.data.qvel[self._qvel_sl]

    def tool_pose(self) -> np.ndarray:
        d = self.data
        return _pose_from(d.site_xpos[self.tool_site], d.site_xmat[self.tool_site])

    def site_pose(self, site_id: int) -> np.ndarray:
        d = self.data
        return _pose_from(d.site_xpos[site_id], d.site_xmat[site_id])

    def ft_force(self) -> np.ndarray:
        """The force part of ``ft_reading`` (a view: read it, do not keep it)."""
        return self.data.sensordata[self._ft_force_adr : self._ft_force_adr + 3]

    def ft_reading(self) -> np.ndarray:
        """Raw 6-axis reading [force; torque] in the sensor frame: what the tool side exerts on the sensor."""
        s = self.data.sensordata
        return np.concatenate((s[self._ft_force_adr : self._ft_force_adr + 3], s[self._ft_torque_adr : self._ft_torque_adr + 3]))

    def ft_reading_view(self) -> np.ndarray:
        """``ft_reading`` without the copy where the torque follows the force in sensordata (a view: read it only)."""
        return self.data.sensordata[self._ft_six] if self._ft_six is not None else self.ft_reading()

    def penetration(self) -> float:
        """How deep the peg is in the hole's walls or bottom right now, m (0 when apart): the deepest of their contacts."""
        d, m = self.data, self.model
        n = d.ncon
        if n == 0 or self._hole_body is None:
            return 0.0
        if self.kernels:  # the lines below compiled (contiguous copies: one kernel signature for any contact count)
            c = d.contact
            return K.deepest_penetration(np.ascontiguousarray(c.geom[:n]), np.ascontiguousarray(c.dist[:n]),
                                         self._geom_bodyid, self.tool_body, self._hole_body)
        bodies = m.geom_bodyid[d.contact.geom[:n]]
        mine = ((bodies == self.tool_body).any(axis=1)) & ((bodies == self._hole_body).any(axis=1))
        return float(max(0.0, -d.contact.dist[:n][mine].min())) if mine.any() else 0.0

    def jacobians(self) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's (jacp, jacr) at the tool site, joint columns only: world-axes velocity of the tool point."""
        jacp = np.zeros((3, self.model.nv))
        jacr = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jacp, jacr, self.tool_site)
        return jacp[:, self.dof_adr], jacr[:, self.dof_adr]


def _as_slice(adr: np.ndarray):
    """A slice for consecutive addresses (the same elements, read without fancy indexing), else the addresses."""
    a = [int(x) for x in adr]
    return slice(a[0], a[-1] + 1) if a == list(range(a[0], a[0] + len(a))) else adr
