"""Pictures of the scene: a recorded episode replayed through the emulator's MuJoCo scene, offscreen (EGL).

``render_episode`` puts the arm at each recorded q (the episode's own task and hole), draws the contact points and
forces MuJoCo finds there, and writes a PNG strip of ``frames`` evenly spaced ticks and, with imageio-ffmpeg (the
``[render]`` extra), an MP4 of the whole episode. ``gac dataset render EPISODE`` is the command.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # headless: before mujoco is imported

import mujoco  # noqa: E402

from gac_runtime.emulator.physics import ArmPhysics  # noqa: E402
from gac_runtime.emulator.scene import peg_in_hole_scene  # noqa: E402


def _camera(target: np.ndarray) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = target
    cam.distance, cam.azimuth, cam.elevation = 0.55, 135.0, -20.0
    return cam


def render_episode(ep, task, robot, png: str | Path, mp4: str | Path | None = None, frames: int = 6,
                   size: tuple[int, int] = (480, 360), fps: int = 25) -> dict:
    """The PNG strip (and the MP4) of a recorded episode; returns what was written and how many contact frames."""
    phys = ArmPhysics(robot, scene=peg_in_hole_scene(task.hole_pose, task.hole_geometry))
    m, d = phys.model, phys.data
    m.vis.map.force = 0.004  # m of arrow per N: 50 N draws 20 cm
    opt = mujoco.MjvOption()
    opt.flags[mujoco.mjtVisFlag.mjVIS_CONTACTPOINT] = True
    opt.flags[mujoco.mjtVisFlag.mjVIS_CONTACTFORCE] = True
    w, h = size
    m.vis.global_.offwidth, m.vis.global_.offheight = max(w, m.vis.global_.offwidth), max(h, m.vis.global_.offheight)
    cam = _camera(task.hole_pose[:3, 3] + np.array([0.0, 0.0, 0.05]))
    q = ep.records["q"]
    renderer = mujoco.Renderer(m, h, w)

    def frame(i: int) -> tuple[np.ndarray, int]:
        phys.reset(q[i])
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera=cam, scene_option=opt)
        return renderer.render().copy(), int(d.ncon)

    picks = np.linspace(0, len(q) - 1, max(1, frames)).round().astype(int)
    shots = [frame(int(i)) for i in picks]
    strip = np.concatenate([img for img, _ in shots], axis=1)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = ep.records["t"] - ep.records["t"][0]
    fig, ax = plt.subplots(figsize=(strip.shape[1] / 100, strip.shape[0] / 100 + 0.5), dpi=100)
    ax.imshow(strip)
    ax.set_axis_off()
    for k, i in enumerate(picks):
        ax.text(k * w + 8, 20, f"t = {t[i]:.2f} s", color="white", fontsize=9, bbox=dict(facecolor="black", alpha=0.5))
    ax.set_title(f"{ep.meta.get('task')} · {str(ep.meta.get('law', '')).upper()} · seed {ep.meta.get('seed')}: "
                 f"{'success' if ep.success else (ep.outcome or {}).get('stop_reason', 'incomplete')} "
                 "(contact points and forces drawn)", fontsize=9)
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)
    out = {"png": str(png), "frames": len(picks), "contact_frames": sum(1 for _, n in shots if n > 0)}
    if mp4 is not None:
        import imageio.v2 as imageio  # ImportError: the caller says which extra to install

        step = max(1, int(round(1.0 / (fps * float(ep.meta.get("period_s", 0.008))))))
        with imageio.get_writer(mp4, fps=fps, codec="libx264", quality=7, macro_block_size=8) as wr:
            for i in range(0, len(q), step):
                wr.append_data(frame(i)[0])
        out["mp4"] = str(mp4)
    renderer.close()
    return out
