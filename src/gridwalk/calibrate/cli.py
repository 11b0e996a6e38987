"""`gridwalk calibrate neutral|plan|fit|twin|trials`: one measured run on the real floor -> a calibrated robot profile."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

from gridwalk.errors import UserError


def _profile_path(arg: str | None) -> Path:
    from gridwalk.robot import DEFAULT_PROFILE

    return Path(arg) if arg else Path(DEFAULT_PROFILE)


def _gait_set(profile, name: str | None):
    """(the profile walking with gait set `name`, the name to record: "" for the default set)."""
    if not name:
        return profile, ""
    names = profile.gait_set_names
    if name not in names:
        raise UserError(f"--gait-set: {name!r} is not a gait set of robot profile {profile.source} "
                        f"(known: {', '.join(names)})")
    return profile.with_gait_set(name), ("" if name == names[0] else name)


def _cmd_plan(args) -> int:
    from gridwalk.calibrate.runplan import calibration_plan, write_calibration_run
    from gridwalk.robot import load_profile
    from gridwalk.runs import check_out_dir

    check_out_dir(args.out)
    prof_path = _profile_path(args.profile)
    profile, gait_set = _gait_set(load_profile(prof_path), args.gait_set)
    plan = calibration_plan(profile, args.forward, args.turns, args.stand_s)
    write_calibration_run(args.out, prof_path, plan, gait_set)
    c = plan["calibration"]
    print(f"calibration plan: forward x{c['forward_calls']}, stand {c['stand_seconds']:g} s, turn left "
          f"x{c['turn_calls']}, stand {c['stand_seconds']:g} s, turn right x{c['turn_calls']} "
          f"({plan['estimated_robot_seconds']:.1f} s of robot time)")
    for i, line in enumerate(c["measure"], 1):
        print(f"  {i}. {line}")
    print(f"wrote {args.out}/ (plan.json, dataArray.h, robot.toml, config.toml); next: "
          f"gridwalk firmware build {args.out} && gridwalk firmware flash {args.out} --port PORT")
    return 0


def _cmd_neutral(args) -> int:
    from gridwalk import firmware
    from gridwalk.calibrate.runplan import neutral_plan, write_calibration_run
    from gridwalk.robot import load_profile
    from gridwalk.runs import check_out_dir

    check_out_dir(args.out)
    prof_path = _profile_path(args.profile)
    plan = neutral_plan(load_profile(prof_path))
    write_calibration_run(args.out, prof_path, plan)
    print(f"wrote {args.out}/ (plan.json, dataArray.h, robot.toml, config.toml): stand in neutral and hold it")
    if not args.no_build:
        firmware.build(args.out, start_delay_ms=0)
    for i, line in enumerate(plan["calibration"]["measure"], 1):
        print(f"  {i}. {line}")
    print(f"flash it: gridwalk firmware flash {args.out} --port PORT")
    return 0


def _route_of(plan_arg: str | None):
    """(actions, cells, heading, label) of --plan (a run folder or its plan.json), or the paper route."""
    from gridwalk.calibrate.fit import PAPER_ROUTE, route_cells

    if plan_arg is None:
        return list(PAPER_ROUTE), route_cells(PAPER_ROUTE), "Down"
    from gridwalk.files import read_text

    p = Path(plan_arg)
    if p.is_dir():
        p = p / "plan.json"
    try:
        plan = json.loads(read_text(p, f"plan {p}"))
    except json.JSONDecodeError as e:
        raise UserError(f"plan {p}: not valid JSON ({e.msg}, line {e.lineno})") from None
    if not isinstance(plan, dict):
        raise UserError(f"plan {p}: not a gridwalk plan.json")
    if plan.get("kind") == "calibration":
        raise UserError(f"plan {p}: a calibration plan has no route to predict; give a run's plan")
    ids, cells, heading = plan.get("action_ids"), plan.get("cells"), plan.get("heading", "Down")
    ok = (isinstance(ids, list) and ids and all(isinstance(a, int) and 0 <= a <= 3 for a in ids)
          and isinstance(cells, list) and len(cells) == len(ids) + 1
          and all(isinstance(c, list) and len(c) == 2 and all(isinstance(x, int) for x in c) for c in cells)
          and heading in ("Up", "Down", "Left", "Right"))
    if not ok:
        raise UserError(f"plan {p}: no route (action_ids, cells, heading) in it")
    return ids, [tuple(c) for c in cells], heading


def _cmd_fit(args) -> int:
    from gridwalk.calibrate import fit as fitmod
    from gridwalk.files import read_text
    from gridwalk.robot import check_profile, load_profile, parse_profile

    prof_path = _profile_path(args.profile)
    out = Path(args.out)
    fitmod.check_out(prof_path, out)
    profile, gait_set = _gait_set(load_profile(prof_path), args.gait_set)
    m = fitmod.Measurements(args.forward_cm, args.forward_calls, args.left_deg, args.left_calls, args.right_deg,
                            args.right_calls, args.lateral_cm, args.resolution_cm, args.resolution_deg,
                            args.date or "", args.forward_yaw_deg).checked()
    if args.cell_cm is not None and not (math.isfinite(args.cell_cm) and args.cell_cm > 0):
        raise UserError(f"--cell-cm: {args.cell_cm!r} is not a positive number")
    cell_mm = profile.cell_size_mm if args.cell_cm is None else 10.0 * args.cell_cm
    actions, cells, heading = _route_of(args.plan)
    f, text = fitmod.fit_profile(profile, read_text(prof_path, f"robot profile {prof_path}"), m, cell_mm,
                                 prof_path.name, gait_set, actions, heading, cells, args.forward_yaw_restart)
    check_profile(parse_profile(tomllib.loads(text), str(out)))  # the copy must load as a robot profile
    for line in fitmod.describe(f):
        print(line)
    fitmod.write_text_atomic(out, text)
    where = f"[gait.sets.{gait_set}]" if gait_set else "[calibration]"
    if f.yaw_correction is not None:
        where += f", forward_yaw_correction_deg {f.yaw_correction[1]:+g} in " + (
            f"[gait.sets.{gait_set}]" if gait_set else "[gait]")
    print(f"wrote {out} (forward_multiplier {f.multiplier}, turn calls per 90 deg {f.turn_calls[0]} left / "
          f"{f.turn_calls[1]} right in {where}, measured per-call figures in [calibration]); use it with "
          f"gridwalk run ... --profile {out}" + (f" --gait-set {gait_set}" if gait_set else ""))
    if args.json:
        print(json.dumps(f.as_dict(), indent=2))
    return 0


def _progress():
    import sys

    if not sys.stderr.isatty():
        return None

    def show(what, i, n, detail):
        name = detail if isinstance(detail, str) else ""
        print(f"\r  {what} {i}/{n} {name}".ljust(60), end="", file=sys.stderr, flush=True)
    return show


def _sensitivity_lines(sens: dict, target) -> list[str]:
    from gridwalk.calibrate.twinfit import FIGURES

    head = "  parameter (low..high)                 " + "".join(f"{f:>12}" for f in FIGURES)
    lines = ["sensitivity (each figure from the low to the high end of the range, in measurement tolerances):",
             head]
    rows = sorted(sens["rows"], key=lambda r: -max(abs(v) for v in r["effect"].values()))
    for r in rows:
        lo, hi = r["range"]
        lines.append(f"  {r['name'] + f' ({lo:g}..{hi:g})':<38}" + "".join(f"{r['effect'][f]:>+12.1f}" for f in FIGURES)
                     + ("  fell" if r["fell"] else ""))
    return lines


def _cmd_twin(args) -> int:
    from datetime import date

    from gridwalk.calibrate import fig6, twinfit
    from gridwalk.calibrate.fit import check_out, write_text_atomic
    from gridwalk.files import read_text
    from gridwalk.robot import check_profile, load_profile, parse_profile
    from gridwalk.runs import atomic_dir, check_out_dir

    prof_path, out = Path(args.profile), Path(args.out)
    check_out(prof_path, out)
    report = Path(args.report) if args.report else out.with_name(out.stem + "-twin")
    check_out_dir(str(report))
    for name, v, lo in (("--calls", args.calls, 1), ("--fig6-trials", args.fig6_trials, 0), ("--jobs", args.jobs, 1),
                        ("--max-evals", args.max_evals, 1)):
        if v < lo:
            raise UserError(f"{name}: {v} is out of range (want >= {lo})")
    profile = load_profile(prof_path)
    if profile.twin is None:
        raise UserError(f"robot profile {prof_path}: has no [twin] table")
    twinfit.target_of(profile)  # refuses an uncalibrated profile before any simulation
    # The twin walks the gait set the measurements were made with.
    profile = profile.with_gait_set(profile.measured.gait_set or None)
    names = [n.strip() for n in args.params.split(",") if n.strip()] if args.params else None
    if names:
        known = twinfit.fit_parameters(profile)
        bad = [n for n in names if n not in known]
        if bad:
            raise UserError(f"--params: {bad[0]!r} is not a physical [twin] value with a range "
                            f"(known: {', '.join(known)})")
        if len(names) > twinfit.MAX_PARAMS:
            raise UserError(f"--params: at most {twinfit.MAX_PARAMS} parameters, got {len(names)}")
    res = twinfit.calibrate_twin(profile, names, args.calls, args.max_evals, progress=_progress())
    target = res["target"]
    for line in _sensitivity_lines(res["sensitivity"], target):
        print(line)
    print("reach of a plausible twin (one parameter at a time): " + ", ".join(
        f"{f} {lo:.1f}..{hi:.1f}" for f, (lo, hi) in res["reach"].items()))
    fit = res["fit"]
    if fit is None:
        raise UserError("no plausible twin reaches any measured figure (" + ", ".join(
            f"{f} measured {target.values[f]:.1f}, twin {lo:.1f}..{hi:.1f}" for f, (lo, hi) in res["reach"].items())
            + "): nothing fitted, nothing written")
    print("identifiable parameters: " + ", ".join(
        c["name"] + (f" (effect {c['remaining']:.1f} tolerances)" if "remaining" in c else " (given)")
        for c in res["chosen"]) + f"; fitted to {', '.join(fit.used)}")
    for line in twinfit.describe_fit(fit):
        print(line)
    on = args.date or date.today().isoformat()
    text = twinfit.fitted_profile_text(read_text(prof_path, f"robot profile {prof_path}"), fit, prof_path.name, on)
    fitted = check_profile(parse_profile(tomllib.loads(text), str(out))).with_gait_set(profile.gait_set)
    pred = None
    if args.fig6_trials:
        pred = fig6.predict(fitted, trials=args.fig6_trials, seed=args.seed, calls=args.calls, jobs=args.jobs,
                            progress=(lambda i, n: _progress()("fig6 trials", i, n, "")) if _progress() else None)
        for line in fig6.describe(pred):
            print(line)
    with atomic_dir(report) as tmp:
        (tmp / "sensitivity.json").write_text(json.dumps(res["sensitivity"], indent=1) + "\n", encoding="utf-8")
        (tmp / "fit.json").write_text(json.dumps({**fit.as_dict(), "chosen": res["chosen"],
                                                  "reach": res["reach"], "reachable": list(res["reachable"])},
                                                 indent=1) + "\n", encoding="utf-8")
        if pred is not None:
            (tmp / "fig6.json").write_text(json.dumps(pred, indent=1) + "\n", encoding="utf-8")
            fig6.plot(pred, tmp / "fig6.png")
    write_text_atomic(out, text)
    print(f"wrote {out} (fitted [twin] values) and {report}/ (sensitivity.json, fit.json"
          + (", fig6.json, fig6.png)" if pred is not None else ")"))
    return 0


def _cmd_trials(args) -> int:
    from gridwalk.calibrate.trials import describe, read_trials, summarise

    if not (math.isfinite(args.cell_cm) and args.cell_cm > 0):
        raise UserError(f"--cell-cm: {args.cell_cm!r} is not a positive number")
    s = summarise(read_trials(args.file), cell_cm=args.cell_cm)
    if args.json:
        print(json.dumps(s, indent=2))
    else:
        for line in describe(s):
            print(line)
    return 0


def register(subparsers) -> None:
    cal = subparsers.add_parser("calibrate", help="calibration: a measured run -> forward multiplier, turn calls")
    sub = cal.add_subparsers(dest="calibrate_command", metavar="SUBCOMMAND")

    n = sub.add_parser("neutral", help="build firmware that stands in neutral and holds it (mounting horns, trims)")
    n.add_argument("--out", required=True, metavar="RUN_DIR", help="the run folder to write (firmware/ inside)")
    n.add_argument("--profile", default=None, help="robot profile TOML (default: the paper's quadruped)")
    n.add_argument("--no-build", action="store_true", help="write the run folder only (build it later with "
                   "gridwalk firmware build RUN_DIR)")
    n.set_defaults(func=_cmd_neutral)

    p = sub.add_parser("plan", help="write a calibration run folder: forward xN, stand, left xK, stand, right xK")
    p.add_argument("--out", required=True, metavar="RUN_DIR", help="the run folder to write")
    p.add_argument("--forward", type=int, default=10, help="forward-creep calls (default 10)")
    p.add_argument("--turns", type=int, default=10, help="turn calls each way (default 10)")
    p.add_argument("--stand-s", type=float, default=5.0, help="seconds of standing after each part (default 5)")
    p.add_argument("--profile", default=None, help="robot profile TOML (default: the paper's quadruped)")
    p.add_argument("--gait-set", default=None, help="the profile's gait set to calibrate (default: its default set)")
    p.set_defaults(func=_cmd_plan)

    f = sub.add_parser("fit", help="measured distance and yaw -> a calibrated copy of the profile (--out)")
    f.add_argument("--forward-cm", type=float, required=True, help="distance walked by the forward calls, cm")
    f.add_argument("--forward-calls", type=int, required=True, help="number of forward calls measured")
    f.add_argument("--left-deg", type=float, required=True, help="yaw of the left-turn calls, deg")
    f.add_argument("--left-calls", type=int, required=True, help="number of left-turn calls measured")
    f.add_argument("--right-deg", type=float, required=True, help="yaw of the right-turn calls, deg")
    f.add_argument("--right-calls", type=int, required=True, help="number of right-turn calls measured")
    f.add_argument("--lateral-cm", type=float, default=0.0, help="sideways drift over the forward calls, cm "
                   "(+ = to the robot's left; default 0)")
    f.add_argument("--forward-yaw-deg", type=float, default=None, help="heading change after the forward calls, "
                   "deg (+ = left; two marks, as for the turns): the gait set gets a forward_yaw_correction_deg "
                   "that turns each forward call back by it (default: not measured)")
    f.add_argument("--forward-yaw-restart", action="store_true", help="start new records of forward-yaw (and "
                   "coarse turn-angle) runs for this gait set (a re-trimmed robot, another floor) instead of using "
                   "the runs the profile records (default: use them; see README, Calibrating)")
    f.add_argument("--cell-cm", type=float, default=None, help="cell size of the floor, cm (default: the profile's)")
    f.add_argument("--resolution-cm", type=float, default=0.5, help="reading resolution of distances (default 0.5)")
    f.add_argument("--resolution-deg", type=float, default=2.0, help="reading resolution of angles (default 2)")
    f.add_argument("--date", default=None, help="date of the measurement, YYYY-MM-DD (default today)")
    f.add_argument("--plan", default=None, metavar="RUN_DIR", help="predict the end-point error of this run's "
                   "route (a run folder or plan.json; default the paper's route)")
    f.add_argument("--profile", default=None, help="the robot profile to calibrate (default: the paper's)")
    f.add_argument("--gait-set", default=None, help="the gait set the run was walked with (default: the "
                   "profile's default set; another set's counts go into its [gait.sets.NAME] table)")
    f.add_argument("--out", required=True, help="the calibrated profile to write (never the input)")
    f.add_argument("--json", action="store_true", help="also print the fit as JSON")
    f.set_defaults(func=_cmd_fit)

    w = sub.add_parser("twin", help="fit the twin to a calibrated profile's measured per-call figures; predict "
                       "the paper's Fig. 6 with it")
    w.add_argument("--profile", required=True, help="a calibrated profile (gridwalk calibrate fit) with [twin]")
    w.add_argument("--out", required=True, help="the profile to write with the fitted [twin] values")
    w.add_argument("--params", default=None, help="comma-separated [twin] names to fit (default: chosen by the "
                   "sensitivity study, at most 3)")
    w.add_argument("--calls", type=int, default=3, help="simulated calls of each gait per evaluation (default 3)")
    w.add_argument("--max-evals", type=int, default=40, help="twin evaluations of the fit at most (default 40)")
    w.add_argument("--fig6-trials", type=int, default=20, help="randomised robots for the Fig. 6 prediction "
                   "(default 20; 0: skip it)")
    w.add_argument("--seed", type=int, default=0, help="seed of the randomised trials (default 0)")
    w.add_argument("--jobs", type=int, default=1, help="processes for the trials (default 1)")
    w.add_argument("--report", default=None, metavar="DIR", help="folder for sensitivity.json, fit.json, "
                   "fig6.json, fig6.png (default: beside --out, named after it with -twin); RUN_DIR/calibration of "
                   "the calibration run folder puts them where `gridwalk report RUN_DIR` draws them")
    w.add_argument("--date", default=None, help="date for the sources, YYYY-MM-DD (default today)")
    w.set_defaults(func=_cmd_twin)

    t = sub.add_parser("trials", help="a CSV of real trials (multiplier, trial, reached[, error_cm]) -> "
                       "the multiplier to use, with its confidence")
    t.add_argument("file", metavar="FILE.csv")
    t.add_argument("--cell-cm", type=float, default=45.5, help="cell size for the distance model (default 45.5)")
    t.add_argument("--json", action="store_true", help="print the summary as JSON")
    t.set_defaults(func=_cmd_trials)

    def _no_sub(args) -> int:
        raise UserError("calibrate: choose a command: neutral, plan, fit, twin or trials (see gridwalk calibrate --help)")

    cal.set_defaults(func=_no_sub)
