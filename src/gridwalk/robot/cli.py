"""The `gridwalk robot` command: show a profile, print a gait's timed poses, export the firmware tables.

The main CLI calls `register(subparsers)`; each handler returns an exit code and raises UserError on bad input.
"""

from __future__ import annotations

import argparse
import math
import sys

from gridwalk.errors import UserError


def register(subparsers) -> argparse.ArgumentParser:
    robot = subparsers.add_parser("robot", help="the robot profile: summary, gait poses, firmware tables")
    sub = robot.add_subparsers(dest="robot_command", metavar="{show,poses,export,status,do,trim}")
    robot.set_defaults(func=_usage)

    show = sub.add_parser("show", help="a readable summary of a robot profile")
    show.add_argument("profile", nargs="?", default=None, help="profile TOML (default: the paper robot)")
    show.add_argument("--gait-set", default=None, help="gait set to show (default: the profile's)")
    show.set_defaults(func=cmd_show)

    poses = sub.add_parser("poses", help="the timed pose table of one gait call")
    poses.add_argument("gait", help="forward, reverse, turn_left, turn_right or stand")
    poses.add_argument("--profile", default=None, help="profile TOML (default: the paper robot)")
    poses.add_argument("--count", type=_positive, default=1, help=f"calls of the gait, 1..{POSES_MAX_COUNT} (default 1)")
    poses.add_argument("--csv", action="store_true", help="CSV: t_ms, 12 servo degrees, 12 counts")
    poses.add_argument("--gait-set", default=None, help="gait set (default: the profile's)")
    poses.set_defaults(func=cmd_poses)

    export = sub.add_parser("export", help="write gw_profile.h and golden/*.json for the firmware")
    export.add_argument("profile", nargs="?", default=None, help="profile TOML (default: the paper robot)")
    export.add_argument("--out", required=True, help="output folder (replaced only if gridwalk wrote it)")
    export.add_argument("--force", action="store_true", help="replace --out even if it holds other files")
    export.add_argument("--gait-set", default=None, help="gait set (default: the profile's)")
    export.set_defaults(func=cmd_export)

    from gridwalk.link import cli as link_cli  # the robot on a serial port: status, line-mode commands

    link_cli.register_robot(sub)
    from gridwalk.link import trim as trim_cli  # jog one servo at a time, write the trims to a new profile

    trim_cli.register(sub)
    return robot


POSES_MAX_COUNT = 1000  # about 80 minutes of creeping, 245 000 poses: longer streams are plan_poses' job


def _positive(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number, got {text[:40]!r}") from None
    if not 1 <= n <= POSES_MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be 1..{POSES_MAX_COUNT}, got {n if len(str(n)) <= 20 else text[:20] + '...'}")
    return n


def _usage(args) -> int:
    raise UserError("robot: choose a command: show, poses, export, status or do (see gridwalk robot --help)")


def _load(path, gait_set=None):
    from gridwalk.robot import load_profile

    return load_profile(path).with_gait_set(gait_set)


def cmd_show(args) -> int:
    import numpy as np

    from gridwalk.robot.checks import servo_limit_violations
    from gridwalk.robot.gaits import GAIT_NAMES, all_gaits, move_speeds, nominal_motion
    from gridwalk.robot.kinematics import _ik
    from gridwalk.robot.stability import gait_stability
    from gridwalk.robot.profile import JOINT_NAMES, LEG_NAMES, TURN_KEYS

    p = _load(args.profile, args.gait_set)
    g, s, w, gp = p.geometry, p.servos, p.pwm, p.gait
    lines = [
        f"robot {p.name}  ({p.source})",
        f"  {p.description}" if p.description else None,
        "geometry (mm, deg)",
        f"  segment d {g.segment_mm:g}  hip offset {g.hip_offset_mm:g}  toe-out {g.toe_out_mm:g}  "
        f"feet spacing {g.feet_spacing_x_mm:g} x {g.feet_spacing_y_mm:g}",
        f"  alpha0 {g.alpha0_deg:g}  beta0 {g.beta0_deg:g}  gamma0 {math.degrees(g.gamma0_rad):.2f}  "
        f"L0 {g.L0_mm:.2f}  height0 {g.height0_mm:.2f}  leg length max {g.leg_length_max_mm:g}",
        f"  body radius {g.body_radius_mm:.2f}  phi0 {math.degrees(g.phi0_rad):.2f}",
        "servos (joint = channel  sign  neutral  trim  limits)",
    ]
    for j in range(12):
        leg, joint = divmod(j, 3)
        lines.append(f"  {j:2d} {LEG_NAMES[leg]:>11} {JOINT_NAMES[joint]:<5} = ch {s.channel[j]:2d}  "
                     f"{s.sign[j]:+d}  {s.neutral_deg[j]:6.2f}  {s.trim_deg[j]:+6.2f}  "
                     f"{s.min_deg[j]:g}..{s.max_deg[j]:g}")
    lines += [
        f"PCA9685 0x{w.i2c_address:02X} at {w.frequency_hz:g} Hz (oscillator {w.oscillator_hz / 1e6:g} MHz), "
        f"0 deg = {w.count_0deg} counts, "
        f"180 deg = {w.count_180deg} counts",
        f"servo speed limit {s.speed_limit_deg_s:g} deg/s ({s.max_speed_deg_s:g} deg/s no-load x "
        f"{s.load_derating:g} load derating)",
        f"gait set {p.gait_set!r} of {', '.join(p.gait_set_names)}: ik {p.ik}, "
        + ("servo limits kept (moves lengthened to the speed limit, exact reach checked)" if gp.servo_limits
           else "servo limits NOT kept (for comparison; firmware build refuses it)")
        + (f"; {gp.about}" if gp.about else ""),
        f"  step {gp.step_length_mm:g} mm, lift {gp.lift_height_mm:g} mm, lean {gp.lean_mm:g} mm, "
        f"turn {gp.turn_angle_deg:g} deg (lean {gp.turn_lean:g} mm); body moves {gp.body_move_ms} ms"
        + (f" (forward: {gp.body_move_segments} eased pieces)" if gp.body_move_segments > 1 else "")
        + (" for the longest, the others by length" if gp.body_move_by_distance else "") + ", foot sub-moves "
        f"{gp.foot_sub_move_ms} ms, touchdown hold {gp.touchdown_hold_ms} ms, tick {gp.tick_ms} ms",
        *([f"  turn: pre-rotate {gp.turn_pre_rotate or 0:g}, "
           + (f"margin {gp.turn_margin_mm:g} mm" if gp.turn_margin_mm is not None else f"lean {gp.turn_lean:g} mm")
           + f", lift {gp.turn_lift:g} mm, body moves {gp.turn_body_ms} ms, settle {gp.turn_settle_ms or 0} ms"
           + (f", right turn {gp.turn_angle_right_deg:g} deg" if gp.turn_angle_right_deg is not None else "")]
          if any(getattr(gp, k) is not None for k in TURN_KEYS) else []),
        "gaits (one call: duration, nominal motion, worst static margin, longest leg of the exact linkage, "
        "fastest servo)",
    ]
    limit = s.speed_limit_deg_s
    for name in GAIT_NAMES:
        ga = all_gaits(p)[name]
        m = nominal_motion(p, ga)
        st = gait_stability(p, name)
        v = move_speeds(p, ga)
        with np.errstate(all="ignore"):
            reach = float(np.nanmax(_ik(p.geometry, ga.feet, True)[3]))
        dx, dy, yaw = (round(x, 2) + 0.0 for x in (m.dx_mm, m.dy_mm, m.yaw_deg))  # no "-0.00"
        lines.append(f"  {name:<10} {ga.duration_s:5.2f} s  {len(ga.ms):2d} moves  dx {dx:+7.2f} mm  "
                     f"dy {dy:+6.2f} mm  yaw {yaw:+6.2f} deg  margin {st.tick_margin_mm:5.1f} mm  "
                     f"leg {reach:5.1f} mm  peak {v.max():3.0f} deg/s ({100 * (1 - v.max() / limit):+.0f}% margin)")
        if ga.lengthened:
            moves = ", ".join(f"{ga.labels[i]} {ga.base_ms[i]}->{ga.ms[i]}" for i in ga.lengthened)
            lines.append(f"             lengthened {len(ga.lengthened)} of {len(ga.ms)} moves (ms): {moves}")
    for problem in servo_limit_violations(p):
        lines.append(f"  NOT FOR THE ROBOT: {problem}")
    lines += [
        f"calibration: turn calls per 90 deg left {p.turn_calls_per_90[0]}, right {p.turn_calls_per_90[1]}; "
        f"forward multiplier {p.forward_multiplier}; cell {p.cell_size_mm:g} mm",
    ]
    print("\n".join(x for x in lines if x is not None))
    return 0


def cmd_poses(args) -> int:
    from gridwalk.export.robot_tables import stream_csv
    from gridwalk.robot.poses import gait_poses

    p = _load(args.profile, args.gait_set)
    st = gait_poses(p, args.gait, args.count)
    out = sys.stdout
    if args.csv:
        out.write(stream_csv(st.t_ms, st.deg, st.counts))
        return 0
    out.write(f"# {args.gait} x{args.count} on {p.name}: {len(st)} poses, {st.duration_s:.3f} s "
              f"(servo degrees then PCA9685 counts, joints 0..11 = 3*leg + joint)\n")
    out.write(f"{'t_ms':>8} " + " ".join(f"{'d' + str(j):>6}" for j in range(12)) + "  "
              + " ".join(f"{'c' + str(j):>4}" for j in range(12)) + "\n")
    for t, d, c in zip(st.t_ms, st.deg, st.counts):
        out.write(f"{t:8.1f} " + " ".join(f"{v:6.2f}" for v in d) + "  " + " ".join(f"{v:4d}" for v in c) + "\n")
    return 0


def cmd_export(args) -> int:
    from gridwalk.export.robot_tables import export
    from gridwalk.runs import atomic_dir, check_out_dir

    check_out_dir(args.out, force=args.force, inputs=[args.profile], kind="robot-export")
    p = _load(args.profile, args.gait_set)
    # Like a run folder: complete or not at all, and it replaces only a folder of its own kind.
    with atomic_dir(args.out, kind="robot-export", force=args.force, inputs=[args.profile]) as tmp:
        written = export(p, tmp)
    print(f"wrote {len(written)} files to {args.out} (gw_profile.h, golden/)")
    return 0
