"""The peg-in-hole scene: a square hole (four walls and a bottom) at a given pose, added to the arm's MJCF.

Hole frame: origin at the centre of the hole's entrance, z along the hole axis pointing *out* of the
hole (up for an upright hole). The hole occupies -depth <= z <= 0.
"""

from __future__ import annotations

import mujoco
import numpy as np

from gac_runtime.control.task import HoleGeometry, MountConfig
from gac_runtime.core import geometry as G
from gac_runtime.emulator.physics import add_floor

PEG_GEOM = "peg"  # the arm model's peg (its contact takes the hole's parameters)


def _quat(R: np.ndarray) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(9))
    return q


def add_hole(spec: mujoco.MjSpec, hole_pose: np.ndarray, geom: HoleGeometry = HoleGeometry()) -> None:
    """Add a fixed hole block at hole_pose (4x4, world) to the spec."""
    hole_pose = G.check_se3(hole_pose, "hole_pose")
    body = spec.worldbody.add_body(name="hole", pos=hole_pose[:3, 3], quat=_quat(hole_pose[:3, :3]))
    body.add_site(name="hole_entrance", pos=[0, 0, 0])
    half = geom.side / 2.0
    w = geom.wall
    hz = geom.depth / 2.0
    solref, solimp = list(geom.contact.solref), list(geom.contact.solimp)
    common = dict(
        type=mujoco.mjtGeom.mjGEOM_BOX,
        contype=1,
        conaffinity=1,
        condim=3,
        friction=[geom.friction, 0.005, 0.0001],
        solref=solref,
        solimp=solimp,
        rgba=[0.35, 0.45, 0.75, 1.0],
    )
    peg = spec.geom(PEG_GEOM)
    if peg is not None:  # MuJoCo mixes the two geoms' parameters: the peg takes the hole's, so the task's are in force
        peg.solref, peg.solimp = solref, solimp
    # two long walls along x, two short walls along y, so the corners are closed
    body.add_geom(name="hole_wall_px", size=[w / 2, half + w, hz], pos=[half + w / 2, 0, -hz], **common)
    body.add_geom(name="hole_wall_nx", size=[w / 2, half + w, hz], pos=[-half - w / 2, 0, -hz], **common)
    body.add_geom(name="hole_wall_py", size=[half, w / 2, hz], pos=[0, half + w / 2, -hz], **common)
    body.add_geom(name="hole_wall_ny", size=[half, w / 2, hz], pos=[0, -half - w / 2, -hz], **common)
    body.add_geom(
        name="hole_bottom",
        size=[half + w, half + w, geom.bottom / 2],
        pos=[0, 0, -geom.depth - geom.bottom / 2],
        **common,
    )
    add_mount(body, geom.mount, geom.depth)
    if geom.mount.compliant:  # a moving block is no longer welded to the world: keep it from colliding with the floor
        spec.add_exclude(bodyname1="world", bodyname2="hole")


def add_mount(body: mujoco.MjsBody, mount: MountConfig, depth: float) -> None:
    """Make the hole's fixture compliant: a slide joint per axis of the hole frame with a stiffness, each a spring at
    rest where the task puts the hole, damped at mount.damping_ratio of critical for mount.mass_kg; gravity on the
    block is compensated, so it rests there. Rigid axes get no joint (a rigid mount adds nothing to the model)."""
    if not mount.compliant:
        return
    m = mount.mass_kg
    body.explicitinertial = True
    body.mass = m
    body.ipos = [0.0, 0.0, -depth / 2]
    body.inertia = [m * 1e-3] * 3  # the block cannot turn, so this plays no part (MuJoCo wants one > 0)
    body.gravcomp = 1.0
    for axis, k in zip("xyz", mount.stiffness_n_m):
        if k > 0:
            body.add_joint(name=f"hole_mount_{axis}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=np.eye(3)["xyz".index(axis)],
                           stiffness=[k, 0.0, 0.0], damping=[2.0 * mount.damping_ratio * np.sqrt(k * m), 0.0, 0.0])


def peg_in_hole_scene(hole_pose: np.ndarray, geom: HoleGeometry = HoleGeometry(), floor: bool = True):
    """A scene editor for ArmPhysics: floor (optional) and the hole at hole_pose."""

    def edit(spec: mujoco.MjSpec) -> None:
        if floor:
            add_floor(spec)
        add_hole(spec, hole_pose, geom)

    return edit
