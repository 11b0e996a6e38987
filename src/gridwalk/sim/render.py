"""Pictures of a twin run: trajectory.png (matplotlib, headless) and a GIF rendered by MuJoCo (MUJOCO_GL=egl)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gridwalk.errors import UserError
from gridwalk.sim.model import MM, cell_centre


def trajectory_png(path: Path, profile, grid_rows, route_cells, path_xy_mm: np.ndarray, outcome: str,
                   trials: dict | None = None, title: str = "") -> None:
    """Grid (obstacles, start, goal), the planned route through cell centres, the simulated body path and,
    with trials, every trial's end point with the 90 % ellipse."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Ellipse, Rectangle

    rows, cols = len(grid_rows), len(grid_rows[0])
    c = profile.cell_size_mm
    fig, ax = plt.subplots(figsize=(max(4.0, 1.4 * cols), max(4.0, 1.4 * rows)), dpi=110)
    colours = {"H": "#8c3333", "S": "#dbe4f7", "G": "#d5efd5", "F": "#f4f1ea"}
    for r, row in enumerate(grid_rows):
        for k, ch in enumerate(row):
            ax.add_patch(Rectangle((k * c, (rows - r - 1) * c), c, c, facecolor=colours[ch], edgecolor="#333333",
                                   linewidth=0.8))
            if ch in "SG":
                ax.text((k + 0.5) * c, (rows - r - 0.5) * c, ch, ha="center", va="center", fontsize=14,
                        color="#555555")
    centres = np.array([cell_centre((rows, cols), tuple(cell), c) for cell in route_cells]) / MM
    ax.plot(centres[:, 0], centres[:, 1], "--", color="#2a6f2a", linewidth=1.5, label="planned route")
    if len(path_xy_mm):
        ax.plot(path_xy_mm[:, 0], path_xy_mm[:, 1], color="#1f4fb4", linewidth=1.6, label=f"body ({outcome})")
        ax.plot(*path_xy_mm[-1], "o", color="#1f4fb4")
    if trials:
        ends = np.array([t["end_xy_mm"] for t in trials["trials"]])
        ok = np.array([t["outcome"] == "reached_goal" for t in trials["trials"]])
        ax.scatter(ends[ok, 0], ends[ok, 1], s=14, color="#2a8f2a", label="trial end, reached goal", zorder=3)
        ax.scatter(ends[~ok, 0], ends[~ok, 1], s=14, color="#c03030", marker="x", label="trial end, other",
                   zorder=3)
        e = trials.get("end_point")
        if e and len(ends) >= 3:
            ax.add_patch(Ellipse(e["mean_mm"], 2 * e["semi_axes_mm"][0], 2 * e["semi_axes_mm"][1],
                                 angle=e["angle_deg"], fill=False, edgecolor="#c07000", linewidth=1.4,
                                 label="90 % ellipse"))
    # The grid plus whatever left it, up to 1.5 cells around (further points sit on the frame's edge).
    pts = [np.array([[0.0, 0.0], [cols * c, rows * c]])]
    if len(path_xy_mm):
        pts.append(path_xy_mm)
    if trials:
        pts.append(np.array([t["end_xy_mm"] for t in trials["trials"]]))
    lo = np.maximum(np.min(np.vstack(pts), axis=0), -1.5 * c) - 0.3 * c
    hi = np.minimum(np.max(np.vstack(pts), axis=0), [(cols + 1.5) * c, (rows + 1.5) * c]) + 0.3 * c
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_title(title, fontsize=9)
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def check_gl() -> None:
    """Refuse --video early (before any simulation) when no OpenGL context can be made."""
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import mujoco

        m = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
        with mujoco.Renderer(m, 32, 32) as r:
            r.update_scene(mujoco.MjData(m))
            r.render()
    except Exception as e:  # any failure to get a GL context: EGL missing, no display, bad MUJOCO_GL
        msg = " ".join(str(e).split()) or type(e).__name__
        raise UserError(f"--video: no OpenGL for headless rendering (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): "
                        f"{msg}") from None


def video_gif(path: Path, model, trace, fps: int = 12, speedup: float = 8.0, size=(320, 240)) -> int:
    """Render the recorded states (every 1 / fps of video = speedup / fps simulated seconds) into a GIF, with a
    camera that follows the torso. Returns the number of frames."""
    from gridwalk.sim import import_mujoco

    mujoco = import_mujoco()
    from PIL import Image

    data = mujoco.MjData(model)
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.elevation, cam.azimuth = 0.9, -35.0, 135.0
    step = speedup / fps
    t_s = trace.t_s
    frames = []
    t = max(0.0, float(t_s[0]))
    with mujoco.Renderer(model, size[1], size[0]) as r:
        while t <= t_s[-1] + 1e-9:
            i = int(np.clip(np.searchsorted(t_s, t), 0, len(t_s) - 1))
            data.qpos[:] = trace.qpos[i]
            mujoco.mj_forward(model, data)
            cam.lookat[:] = trace.pos[i]
            r.update_scene(data, cam)
            frames.append(Image.fromarray(r.render()).quantize(colors=128, method=Image.Quantize.MEDIANCUT))
            t += step
    if not frames:
        raise UserError("--video: nothing to render")
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=int(round(1000 / fps)), loop=0,
                   optimize=False)
    return len(frames)

