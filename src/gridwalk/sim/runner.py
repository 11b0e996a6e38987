"""One simulation: commands (either driver) through the servo model into the MuJoCo model, recorded per tick.

The servo model, in the order a real servo meets it:
1. PCA9685 counts -> pulse width (scaled by the trial's oscillator error) -> servo degrees (inverse mapping);
2. dead band: the servo ignores a command that differs from the one it holds by less than `servo_deadband_deg`;
3. the servo's zero error (per servo, drawn per trial) shifts the angle it turns to;
4. rate limit: the commanded angle moves at most `profile.servos.speed_limit_deg_s` (issue F's derated limit;
   the one number every check uses), so a gait faster than the servos shows up as lag, not as teleporting legs;
5. in MuJoCo: a position loop saturating at the stall torque, with back-EMF damping and rotor inertia on the
   joint (gridwalk.sim.model).
Control updates every CONTROL_MS (or every physics step if that is longer); records every profile tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gridwalk.robot.profile import RobotProfile
from gridwalk.robot.twin import Twin
from gridwalk.sim.drivers import Commands, counts_to_servo_deg, servo_deg_to_joint_rel
from gridwalk.sim.model import MM, NAMES, build_model

# Control period of the rate limiter: finer than the servo's own 60 Hz pulse frame; halving it to 2 ms changes
# per-call travel and yaw by < 0.5 % and costs a quarter of the speed.
CONTROL_MS = 4.0


def speed_limit_deg_s(profile: RobotProfile) -> float:
    return float(profile.servos.speed_limit_deg_s)


@dataclass(frozen=True)
class Trace:
    """Per-record arrays (T = records). World frame, metres and radians; t_s from the plan's t = 0 (the settle
    period before it is negative). feet (T, 4, 3) sphere centres; clearance (T, 4) m above the floor plane."""

    t_s: np.ndarray
    pos: np.ndarray  # (T, 3) torso origin (between the hip axes)
    com: np.ndarray  # (T, 3) whole-robot centre of mass
    rpy: np.ndarray  # (T, 3) roll, pitch, yaw
    feet: np.ndarray  # (T, 4, 3)
    clearance: np.ndarray  # (T, 4)
    foot_contact: np.ndarray  # (T, 4) bool, any contact
    torso_contact: np.ndarray  # (T,) bool
    obstacle_contact: np.ndarray  # (T,) bool, any robot geom on an obstacle block
    qpos: np.ndarray  # (T, nq) the model's state, for rendering afterwards
    fell_at: float | None  # plan time (s) the fall was detected; the run stops there
    wall_s: float
    sim_s: float


def joint_targets(profile: RobotProfile, twin: Twin, cmd: Commands, zero_deg: np.ndarray | None) -> np.ndarray:
    """Steps 1-3 of the servo model: (N, 12) joint targets (rad from neutral) the servos hold after each write."""
    deg = counts_to_servo_deg(profile, cmd.counts, 1.0 / (1.0 + twin.pwm_clock_error))
    db = twin.servo_deadband_deg
    if db > 0:
        held = deg.copy()
        cur = deg[0].copy()
        for k in range(1, len(deg)):
            change = np.abs(deg[k] - cur) > db
            cur = np.where(change, deg[k], cur)
            held[k] = cur
        deg = held
    if zero_deg is not None:
        deg = deg + zero_deg
    return servo_deg_to_joint_rel(profile, deg)


def rate_limited(t_ms: np.ndarray, q: np.ndarray, rate_rad_s: float, ctrl_t_ms: np.ndarray,
                 q_start: np.ndarray) -> np.ndarray:
    """Step 4: the command at each control instant, moving from q_start towards the held target at most
    rate_rad_s (exact for a zero-order-hold target: a ramp clipped at the target)."""
    out = np.empty((len(ctrl_t_ms), q.shape[1]))
    p = q_start.astype(float).copy()
    bounds = np.searchsorted(ctrl_t_ms, t_ms, side="left")
    bounds = np.append(bounds, len(ctrl_t_ms))
    r = rate_rad_s / 1000.0  # rad per ms
    for k in range(len(t_ms)):
        a, b = bounds[k], bounds[k + 1]
        if b <= a:
            # Writes closer together than a control period: the servo never acts on this one alone.
            continue
        dt = (ctrl_t_ms[a:b] - t_ms[k])[:, None]
        step = np.clip(q[k] - p, -r * dt, r * dt)
        out[a:b] = p + step
        t_end = (ctrl_t_ms[b] if b < len(ctrl_t_ms) else ctrl_t_ms[-1]) - t_ms[k]
        p = p + np.clip(q[k] - p, -r * t_end, r * t_end)
    return out


def _rpy(quat: np.ndarray) -> tuple[float, float, float]:
    w, x, y, z = quat
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


def simulate(profile: RobotProfile, twin: Twin, cmd: Commands, *, grid_rows=None,
             start_xy_yaw=(0.0, 0.0, 0.0), zero_deg=None, stop_on_fall: bool = True,
             stop_at_outcome: bool = False, until_ms: float | None = None) -> Trace:
    """Run the commands on the model (open floor when grid_rows is None) and record every profile tick. A fall
    ends the run; with `stop_at_outcome` so do the first obstacle contact and the body centre leaving the grid
    (the plan's outcome is decided then: trials need not walk on)."""
    import time

    from gridwalk.sim import import_mujoco

    mujoco = import_mujoco()

    t_wall = time.perf_counter()
    model, _ = build_model(profile, twin, grid_rows, start_xy_yaw)
    data = mujoco.MjData(model)
    dt_ms = model.opt.timestep * 1000.0
    sub = max(1, int(round(CONTROL_MS / dt_ms)))
    ctrl_ms = sub * dt_ms
    record_ms = float(profile.gait.tick_ms)
    per_record = max(1, int(round(record_ms / ctrl_ms)))
    end_ms = cmd.duration_ms if until_ms is None else min(until_ms, cmd.duration_ms)
    settle_ms = twin.settle_s * 1000.0
    n_ctrl = int(math.ceil((end_ms + settle_ms) / ctrl_ms)) + 1
    ctrl_t = -settle_ms + ctrl_ms * np.arange(n_ctrl)

    q = joint_targets(profile, twin, cmd, zero_deg)
    # Before t = 0 the servos hold the first write (neutral): the firmware's power-up pose.
    q0 = q[0]
    ctrl = np.empty((n_ctrl, 12))
    pre = ctrl_t < cmd.t_ms[0]
    ctrl[pre] = q0
    rate = math.radians(speed_limit_deg_s(profile))
    ctrl[~pre] = rate_limited(cmd.t_ms, q, rate, ctrl_t[~pre], q0)

    # Start at the commanded neutral, so the settle period only lets the robot sink onto its feet.
    qadr = np.array([model.jnt_qposadr[model.joint(n).id] for n in NAMES.joints])
    data.qpos[qadr] = q0
    mujoco.mj_forward(model, data)

    torso = model.body(NAMES.torso).id
    foot_geoms = np.array([model.geom(n).id for n in NAMES.feet])
    torso_geom = model.geom("torso_box").id
    robot_body = np.zeros(model.ngeom, dtype=bool)
    robot_body[model.body_rootid[model.geom_bodyid] == torso] = True
    obstacle = np.zeros(model.ngeom, dtype=bool)
    for g in range(model.ngeom):
        name = model.geom(g).name
        if name.startswith("obstacle_"):
            obstacle[g] = True
    foot_sites = [model.site(f"{n.split('_')[0]}_foot_site").id for n in NAMES.feet]
    foot_r = twin.foot_radius_mm * MM
    tilt = math.radians(twin.fall_tilt_deg)
    extent = None if grid_rows is None else (len(grid_rows[0]) * profile.cell_size_mm * MM,
                                             len(grid_rows) * profile.cell_size_mm * MM)

    n_rec = (n_ctrl - 1) // per_record + 1
    t_s = np.empty(n_rec)
    pos = np.empty((n_rec, 3))
    com = np.empty((n_rec, 3))
    rpy = np.empty((n_rec, 3))
    feet = np.empty((n_rec, 4, 3))
    fc = np.zeros((n_rec, 4), dtype=bool)
    tc = np.zeros(n_rec, dtype=bool)
    oc = np.zeros(n_rec, dtype=bool)
    qp = np.empty((n_rec, model.nq))
    fell_at = None
    r = 0
    for i in range(n_ctrl):
        if i % per_record == 0:
            t_s[r] = ctrl_t[i] / 1000.0
            pos[r] = data.xpos[torso]
            com[r] = data.subtree_com[torso]
            rpy[r] = _rpy(data.xquat[torso])
            feet[r] = data.site_xpos[foot_sites]
            qp[r] = data.qpos
            if data.ncon:
                geom = data.contact.geom[: data.ncon]
                a, b = geom[:, 0], geom[:, 1]
                for k in range(4):
                    fc[r, k] = bool(((a == foot_geoms[k]) | (b == foot_geoms[k])).any())
                tc[r] = bool(((a == torso_geom) | (b == torso_geom)).any())
                oc[r] = bool(((obstacle[a] & robot_body[b]) | (obstacle[b] & robot_body[a])).any())
            r += 1
            if ctrl_t[i] >= 0:
                if stop_on_fall and (abs(rpy[r - 1, 0]) > tilt or abs(rpy[r - 1, 1]) > tilt):
                    fell_at = ctrl_t[i] / 1000.0
                    break
                if stop_at_outcome and (oc[r - 1] or (extent is not None and not (
                        0 <= pos[r - 1, 0] <= extent[0] and 0 <= pos[r - 1, 1] <= extent[1]))):
                    break
        data.ctrl[:] = ctrl[i]
        mujoco.mj_step(model, data, sub)
    n = r
    clearance = feet[:n, :, 2] - foot_r
    return Trace(t_s[:n], pos[:n], com[:n], rpy[:n], feet[:n], clearance, fc[:n], tc[:n], oc[:n], qp[:n], fell_at,
                 time.perf_counter() - t_wall, float(t_s[n - 1] - t_s[0]))
