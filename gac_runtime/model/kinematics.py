"""Arm kinematics on pinocchio: tool pose g, body Jacobian J_b, world-axes Jacobian J_s, gravity, IK.

Model/data split as in pinocchio: one ``Kinematics`` owns a ``pin.Model`` and its ``pin.Data``;
``update(q)`` runs forward kinematics and the joint Jacobians once, the getters read the result.
``fast=True`` (the runtime's ``controller.fast_kinematics``): for a serial chain of revolute joints, ``update``
computes g and J_b in one compiled pass (``core.kernels.chain_pose_jacobian``) from the placements and axes pinocchio
built, in pinocchio's own order of operations (Eigen's for its 3x3 products): the same bits as pinocchio 4.1's
(tests/test_fast_path.py), which stays the reference and computes everything else. The bits matter: contact in the
emulator is chaotic in round-off (a 1e-16 change in the pose moved an insertion's deepest penetration by 40 %).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from gac_runtime.common.errors import IKError, ModelError
from gac_runtime.core import geometry as G
from gac_runtime.core import kernels as K
from gac_runtime.model.description import RobotDescription

TOOL_FRAME = "gac_tool"

__all__ = ["Kinematics", "IKError", "TOOL_FRAME"]


class Kinematics:
    """Tool-frame kinematics of one arm; the tool frame is given in the flange frame."""

    def __init__(self, robot: RobotDescription, flange_T_tool=None, fast: bool = False):
        self.robot = robot
        self.model = pin.buildModelFromMJCF(str(robot.model_path))
        if self.model.nq != robot.dof:
            raise ModelError(
                f"{robot.model_path}: pinocchio built {self.model.nq} DoF, description says {robot.dof}"
            )
        if not self.model.existFrame(robot.flange_site):
            raise ModelError(f"{robot.model_path}: no frame {robot.flange_site!r} for the flange")
        flange_T_tool = G.check_se3(
            robot.flange_T_tool if flange_T_tool is None else flange_T_tool, "flange_T_tool"
        )
        self.flange_T_tool = flange_T_tool
        flange = self.model.frames[self.model.getFrameId(robot.flange_site)]
        # The flange site sits directly in the last link's body, where pinocchio's MJCF import
        # places sites correctly (it drops the rotation of intermediate welded bodies).
        placement = flange.placement * pin.SE3(flange_T_tool)
        self.tool_id = self.model.addFrame(
            pin.Frame(TOOL_FRAME, flange.parentJoint, placement, pin.FrameType.OP_FRAME)
        )
        self.data = self.model.createData()
        self.q_min, self.q_max, self.qdot_max = robot.limits()
        self._q = np.full(robot.dof, np.nan)
        self._chain = self._revolute_chain() if fast and K.AVAILABLE else None
        self.fast = self._chain is not None
        self._g, self._J_b = np.eye(4), np.zeros((6, robot.dof))
        self._pin_q: np.ndarray | None = None  # the q pinocchio's data was last computed at (fast path: on demand)

    def _revolute_chain(self) -> tuple | None:
        """The compiled path's inputs: each joint's placement (n,4,4), axis (n,3) and whether it turns about its own x,
        y or z (pinocchio's RX/RY/RZ, 0/1/2; else -1), the tool frame in the last joint, scratch; None when the model
        is not a serial chain of one-DoF revolute joints ending at the tool."""
        m, n = self.model, self.model.nq
        if m.njoints != n + 1 or m.nv != n or m.frames[self.tool_id].parentJoint != n:
            return None
        data = m.createData()
        pin.computeJointJacobians(m, data, np.zeros(n))
        placements, axes, aligned = np.zeros((n, 4, 4)), np.zeros((n, 3)), np.full(n, -1, dtype=np.int64)
        for j in range(1, n + 1):
            aligned[j - 1] = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}.get(m.joints[j].shortname(), -1)
            if m.parents[j] != j - 1 or m.nqs[j] != 1 or m.idx_qs[j] != j - 1 or m.idx_vs[j] != j - 1:
                return None
            S = pin.getJointJacobian(m, data, j, pin.LOCAL)[:, j - 1]  # the joint's unit twist in its own frame
            if np.linalg.norm(S[:3]) > 1e-12 or abs(np.linalg.norm(S[3:]) - 1.0) > 1e-12:
                return None  # prismatic or helical: pinocchio only
            placements[j - 1], axes[j - 1] = m.jointPlacements[j].homogeneous, S[3:]
        tool = np.ascontiguousarray(m.frames[self.tool_id].placement.homogeneous)
        return placements, axes, aligned, tool, np.zeros((n, 3, 3)), np.zeros((n, 3)), np.zeros(n)

    def computed(self, q: np.ndarray, g: np.ndarray, J_b: np.ndarray) -> None:
        """``update(q)``'s result, computed by a compiled tick (core.tick) on this chain: the getters return it."""
        self._q, self._g, self._J_b = q, g, J_b

    def chain_inertial(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """G(q)'s inputs for the compiled path (core.tick.chain_gravity_into): each joint's body mass (n) and centre of
        mass in its frame (n,3), the gravity vector; None off the compiled path."""
        if self._chain is None:
            return None
        n, m = self.model.nq, self.model
        mass = np.array([m.inertias[j].mass for j in range(1, n + 1)])
        lever = np.array([m.inertias[j].lever for j in range(1, n + 1)])
        return mass, lever, np.array(m.gravity.linear)

    # ------------------------------------------------------------------ forward
    def update(self, q) -> None:
        """Forward kinematics and Jacobians at q (rad)."""
        q = np.asarray(q, dtype=float)
        if self.fast:
            placements, axes, aligned, tool, R_w, p_w, q_c = self._chain
            q_c[:] = q  # one array type for the kernel, whatever the link decoded into (views, read-only buffers)
            self._g, self._J_b = np.empty((4, 4)), np.empty((6, q_c.shape[0]))  # new arrays: earlier ticks' stay
            K.chain_pose_jacobian(q_c, placements, axes, aligned, tool, R_w, p_w, self._g, self._J_b)
            self._q = q
            return
        self._pin_update(q)
        self._q = q

    def _pin_update(self, q: np.ndarray) -> None:
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacement(self.model, self.data, self.tool_id)
        self._pin_q = q

    def _pin_data(self) -> pin.Data:
        """pinocchio's data at the last update's q (on the fast path computed when first asked for)."""
        if self._pin_q is not self._q:
            self._pin_update(self._q)
        return self.data

    def pose(self) -> np.ndarray:
        """Tool pose g in the world (base) frame, 4x4."""
        if self.fast:
            return self._g
        return self.data.oMf[self.tool_id].homogeneous

    def jacobian_body(self) -> np.ndarray:
        """Body Jacobian J_b (6xn): V^b = J_b qdot, twist [v; w] in the tool frame."""
        if self.fast:
            return self._J_b
        return pin.getFrameJacobian(self.model, self.data, self.tool_id, pin.LOCAL)

    def jacobian_world(self) -> np.ndarray:
        """World-axes Jacobian J_s (6xn): tool-point velocity and angular velocity in world axes."""
        return pin.getFrameJacobian(self.model, self._pin_data(), self.tool_id, pin.LOCAL_WORLD_ALIGNED)

    def forward(self, q) -> np.ndarray:
        """Tool pose g at q."""
        q = np.asarray(q, dtype=float)
        pin.framesForwardKinematics(self.model, self.data, q)
        self._pin_q = None  # the data now holds another q's placements
        return self.data.oMf[self.tool_id].homogeneous

    def gravity(self, q) -> np.ndarray:
        """Joint torques that hold the arm still against gravity, N m."""
        self._pin_q = None
        return pin.computeGeneralizedGravity(self.model, self.data, np.asarray(q, dtype=float)).copy()

    def inertia_diagonal(self, q) -> np.ndarray:
        """The joint-space inertia matrix's diagonal M_ii(q) (rotor armature included where the model has it), kg m^2."""
        self._pin_q = None
        return np.diag(pin.crba(self.model, self.data, np.asarray(q, dtype=float))).copy()

    def within_limits(self, q, margin: float = 0.0) -> bool:
        q = np.asarray(q, dtype=float)
        return bool(np.all(q >= self.q_min + margin) and np.all(q <= self.q_max - margin))

    # ------------------------------------------------------------------ inverse
    def inverse(
        self,
        g_target,
        q0,
        *,
        tol_p: float = 1e-6,
        tol_r: float = 1e-6,
        max_iter: int = 200,
        damping: float = 1e-4,
    ) -> np.ndarray:
        """Joint angles that put the tool at g_target, by damped Newton steps from q0.

        Raises IKError when it does not converge or the solution leaves the joint limits.
        """
        g_target = G.check_se3(g_target, "g_target")
        q = np.array(q0, dtype=float)
        for _ in range(max_iter):
            self.update(q)
            # body-frame error twist of the target seen from the tool
            err = G.log_se3(G.se3_inverse(self.pose(), check=False) @ g_target, check=False)
            if np.linalg.norm(err[:3]) < tol_p and np.linalg.norm(err[3:]) < tol_r:
                if not self.within_limits(q):
                    raise IKError(f"IK solution {np.rad2deg(q).round(1).tolist()} deg is outside joint limits")
                return q
            J = self.jacobian_body()
            dq = J.T @ np.linalg.solve(J @ J.T + damping * np.eye(6), err)
            step = np.abs(dq).max()
            if step > 0.2:
                dq *= 0.2 / step
            q = q + dq
        raise IKError(
            f"IK did not converge in {max_iter} iterations "
            f"(position error {np.linalg.norm(err[:3]):.3g} m, rotation error {np.linalg.norm(err[3:]):.3g} rad)"
        )
