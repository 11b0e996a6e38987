"""Measured distances and angles of a calibration run -> per-call figures, whole call counts and residuals,
and the calibrated copy of the robot profile that carries them.

The counts are the nearest whole calls (halves up): calls per cell = cell / (distance per call), calls per
90 deg = 90 / (yaw per call), each way. With the paper's figures (about 5 cm and 10 deg per call, 45.5 cm
cells) that is 9 calls per cell and 9 per 90 deg; a left turn of 9 deg per call needs 10 (the authors'
firmware had 10 left, 9 right). What rounding leaves is the residual: per cell, per turn, and at the end of a
plan (dead reckoning with the measured figures, fixed and error-diffused counts).
"""

from __future__ import annotations

import math
import os
import re
from dataclasses import dataclass
from datetime import date
from pathlib import Path

from gridwalk.errors import UserError
from gridwalk.grid import ACTIONS
from gridwalk.motion import PerCall, end_point_error, plan_motion, whole_calls

# The paper's learned route on its 4x4 map (robot.md): from the top-left cell, facing Down.
PAPER_ROUTE = (1, 1, 2, 1, 2, 2)  # Down Down Right Down Right Right
MARK = "# gridwalk calibrated profile:"  # first line of every profile `calibrate fit|twin` and `robot trim` write
MARK_HISTORY = 8  # mark lines kept at the top of a profile: what made it, then what made its inputs, newest first


@dataclass(frozen=True)
class Measurements:
    """One calibration run as measured: distance (cm) and yaw magnitudes (deg) over whole numbers of calls."""

    forward_cm: float
    forward_calls: int
    left_deg: float
    left_calls: int
    right_deg: float
    right_calls: int
    lateral_cm: float = 0.0  # sideways drift over the forward calls, + = to the robot's left
    resolution_cm: float = 0.5  # how finely the distances were read (tape)
    resolution_deg: float = 2.0  # how finely the angles were read (protractor, marks)
    on: str = ""  # ISO date of the measurement (default today)
    forward_yaw_deg: float | None = None  # heading change over the forward calls, + = left (None: not measured)

    def checked(self) -> "Measurements":
        """Refuses zero, negative, non-finite and fractional input, naming the flag."""
        def pos(name, v):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or v <= 0:
                raise UserError(f"--{name}: {v!r} is not a positive number")

        def calls(name, v):
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise UserError(f"--{name}: {v!r} is not a whole number of calls >= 1")

        pos("forward-cm", self.forward_cm)
        calls("forward-calls", self.forward_calls)
        pos("left-deg", self.left_deg)
        calls("left-calls", self.left_calls)
        pos("right-deg", self.right_deg)
        calls("right-calls", self.right_calls)
        pos("resolution-cm", self.resolution_cm)
        pos("resolution-deg", self.resolution_deg)
        if not isinstance(self.lateral_cm, (int, float)) or not math.isfinite(self.lateral_cm):
            raise UserError(f"--lateral-cm: {self.lateral_cm!r} is not a number")
        if abs(self.lateral_cm) >= self.forward_cm:
            raise UserError(f"--lateral-cm: {self.lateral_cm} drifts as far as the robot walked "
                            f"({self.forward_cm} cm): measure the forward distance along the start heading")
        a = self.forward_yaw_deg
        if a is not None and (isinstance(a, bool) or not isinstance(a, (int, float)) or not math.isfinite(a)
                              or abs(a) >= 180):
            raise UserError(f"--forward-yaw-deg: {a!r} is not a heading change in degrees (-180 < A < 180, "
                            "+ = left)")
        if self.on and not re.fullmatch(r"\d{4}-\d{2}-\d{2}", self.on):
            raise UserError(f"--date: {self.on!r} is not a date YYYY-MM-DD")
        return self

    @property
    def per_call(self) -> PerCall:
        return PerCall(10.0 * self.forward_cm / self.forward_calls, self.left_deg / self.left_calls,
                       self.right_deg / self.right_calls, 10.0 * self.lateral_cm / self.forward_calls)


@dataclass(frozen=True)
class Fit:
    m: Measurements
    per_call: PerCall
    cell_mm: float
    calls_per_cell: float  # exact, before rounding
    multiplier: int
    calls_per_90: tuple[float, float]  # (left, right), exact
    turn_calls: tuple[int, int]  # (left, right), whole
    cell_residual_mm: float  # multiplier * travel per call - cell
    turn_residual_deg: tuple[float, float]  # calls * yaw per call - 90, (left, right)
    plan: dict  # end-point errors of a plan: {"route": names, "fixed": {...}, "diffused": {...}}
    # The forward yaw cure (None: not measured): measured deg per call, the gait set's correction before and
    # after (deg per call, + = left), and whether it had to be capped at YAW_CORRECTION_MAX_DEG.
    yaw_per_call: float | None = None
    yaw_correction: tuple[float, float] | None = None  # (before, after)
    yaw_capped: bool = False
    yaw_update: "YawUpdate | None" = None  # how `after` was found (the runs it used, the response gain)
    # The turn angles a coarse turn's fit writes (fit_profile): {"turn_angle_deg": {value, range, source},
    # "turn_angle_right_deg": ...}, the run's row for [calibration] turn_angle_runs, and per direction whether
    # the whole calls already make 90 deg within TURN_CONVERGED_DEG (angle kept). None: not a coarse turn.
    turn_angle: dict | None = None
    turn_row: dict | None = None
    turn_converged: tuple[bool, bool] = (True, True)

    def as_dict(self) -> dict:
        pc = self.per_call
        return {
            "per_call": {"forward_mm": pc.forward_mm, "lateral_mm": pc.lateral_mm,
                         "turn_left_deg": pc.left_deg, "turn_right_deg": pc.right_deg},
            "cell_mm": self.cell_mm,
            "calls_per_cell": self.calls_per_cell, "forward_multiplier": self.multiplier,
            "calls_per_90": {"left": self.calls_per_90[0], "right": self.calls_per_90[1]},
            "turn_calls_per_90": {"left": self.turn_calls[0], "right": self.turn_calls[1]},
            "residuals": {"per_cell_mm": self.cell_residual_mm,
                          "per_turn_deg": {"left": self.turn_residual_deg[0], "right": self.turn_residual_deg[1]},
                          "plan_end_point": self.plan},
            **({} if self.yaw_per_call is None else {"forward_yaw": {
                "deg_per_call": self.yaw_per_call, "correction_before_deg": self.yaw_correction[0],
                "forward_yaw_correction_deg": self.yaw_correction[1], "capped": self.yaw_capped,
                "runs_used": self.yaw_update.runs, "response_gain": self.yaw_update.gain,
                "secant_gain": self.yaw_update.secant, "converged": self.yaw_update.converged,
                "best_of_runs": self.yaw_update.best}}),
            **({} if self.turn_angle is None else {"turn_angle": {
                k: v["value"] for k, v in self.turn_angle.items()} | {"kept": list(self.turn_converged)}}),
        }


# The forward-yaw update. What a commanded correction c does to the walked yaw y (bench/bench_forward_yaw.py
# --response, docs/benchmarks.md "Why one round left robot 3 at +0.83"): over -3..+3 deg, every one of ten
# trimmed twin robots walks y = g c + b + j(c) with g 1.01..1.21 and a deterministic staircase j(c) of
# 0.20..0.45 deg/call rms (up to 1.0): the PCA9685's whole counts (0.4 deg per count) move in steps as c moves the
# feet by fractions of a count, and the walked yaw follows the counts (with unrounded counts j is 0.04..0.09).
# So the slope between two measured runs (1.5 deg apart: 0.14..2.1) says little about g; a line through every
# measured run with a prior on g (a least-squares line whose slope is shrunk toward YAW_GAIN by how far apart the
# runs are, against the staircase's scatter and the readings) does, and its zero is the next correction.
YAW_GAIN = 1.0  # prior response gain: one run gives today's update, c - y
YAW_GAIN_SIGMA = 0.15  # how far a robot's gain may plausibly be from it (twin, ten robots: 1.01..1.21)
YAW_GAIN_RANGE = (0.5, 2.0)  # the gain used is clamped to this
YAW_SCATTER = 0.3  # deg per call: rms of the staircase about the line (twin, ten robots: 0.20..0.45)
YAW_CONVERGED = 0.3  # deg per call: a run yawing less is kept as it is (README "Calibrating": when to stop)
YAW_MAX_RUNS = 5  # after this many runs none of which converged, the best measured correction is kept


@dataclass(frozen=True)
class YawUpdate:
    new: float  # the correction to walk next (deg per call), capped
    capped: bool
    gain: float  # the response gain used
    secant: float | None  # the least-squares slope of the runs alone (None: a single correction walked)
    runs: int  # measured runs used
    converged: bool  # the last run yawed less than YAW_CONVERGED: its correction kept
    best: bool = False  # max_runs runs, none converged: the measured correction of the smallest yaw kept


def yaw_update(runs, reading: float = 0.0, scatter: float = YAW_SCATTER, gain: float = YAW_GAIN,
               gain_sigma: float = YAW_GAIN_SIGMA, gain_range=YAW_GAIN_RANGE,
               converged: float = YAW_CONVERGED, max_runs: int = YAW_MAX_RUNS) -> YawUpdate:
    """The next forward-yaw correction from measured runs [(walked correction c_i, yaw per call y_i), ...],
    oldest first (pure). The last run within +-`converged` keeps its correction; `max_runs` runs or more and none
    within: the run of the smallest |yaw| keeps its correction (`best`). Else a line y = g c + b through
    the runs: g = (gain / gs^2 + Sxy / s^2) / (1 / gs^2 + Sxx / s^2) (the least-squares slope, shrunk toward the
    prior `gain` with weight 1 / gs^2 against the runs' spread Sxx over their noise s^2 = scatter^2 +
    reading^2), clamped to `gain_range`; its zero c = mean(c) - mean(y) / g, capped at +-YAW_CORRECTION_MAX_DEG.
    One run: c - y / gain (today's update); no noise (s = 0) and two runs: the secant, exactly."""
    from gridwalk.robot.profile import YAW_CORRECTION_MAX_DEG as cap

    pts = [(float(c), float(y)) for c, y in runs]
    if not pts or not all(math.isfinite(c) and math.isfinite(y) for c, y in pts):
        raise UserError("forward yaw: no finite measured run to update the correction from")
    c_last, y_last = pts[-1]
    n = len(pts)
    cm, ym = sum(c for c, _ in pts) / n, sum(y for _, y in pts) / n
    sxx = sum((c - cm) ** 2 for c, _ in pts)
    sxy = sum((c - cm) * (y - ym) for c, y in pts)
    secant = sxy / sxx if sxx > 1e-12 else None
    noise2 = scatter ** 2 + reading ** 2
    if secant is None:
        g = gain
    elif noise2 <= 0.0:
        g = secant
    else:
        g = (gain / gain_sigma ** 2 + sxy / noise2) / (1.0 / gain_sigma ** 2 + sxx / noise2)
    g = min(max(g, gain_range[0]), gain_range[1])
    if abs(y_last) < converged:
        return YawUpdate(round(c_last, 4) + 0.0, False, g, secant, n, True)
    if n >= max_runs:
        c_best = min(pts, key=lambda p: abs(p[1]))[0]
        return YawUpdate(round(c_best, 4) + 0.0, False, g, secant, n, False, True)
    want = cm - ym / g
    new = max(-cap, min(cap, want))
    return YawUpdate(round(new, 4) + 0.0, new != want, g, secant, n, False)


def yaw_record(profile, gait_set_name: str, restart: bool = False) -> list:
    """The forward-yaw runs recorded in the profile's [calibration] for gait set `gait_set_name` (the selected
    set's name), oldest first, checked against the correction the set carries now: the last run's fit must have
    written it (else the record describes another correction: one `error:`). `restart`: none."""
    m = profile.measured
    runs = [] if restart or m is None else [r for r in m.yaw_runs if r.gait_set == gait_set_name]
    if runs:
        now = profile.gait.forward_yaw_correction_deg or 0.0
        last = runs[-1]
        if abs(now - last.wrote_deg) > 1e-6:
            raise UserError(f"robot profile {profile.source}: gait set {gait_set_name!r} has "
                            f"forward_yaw_correction_deg {now:+g}, but its last recorded run ({last.on}) wrote "
                            f"{last.wrote_deg:+g}: the record is not this correction's (edited by hand?); give the "
                            "profile the fit wrote, or --forward-yaw-restart to start a new record")
    return runs


def fit(m: Measurements, cell_mm: float, route=PAPER_ROUTE, heading: str = "Down", cells=None,
        yaw_correction_deg: float = 0.0, yaw_runs=()) -> Fit:
    """The whole call counts the measurements give, and what rounding leaves (pure). `yaw_correction_deg`: the
    forward-yaw correction of the gait set the run was walked with; `yaw_runs`: the earlier measured runs
    [(walked correction, yaw per call), ...] of that set (`yaw_record`), which the update uses with this one."""
    m = m.checked()
    if not (math.isfinite(cell_mm) and cell_mm > 0):
        raise UserError(f"--cell-cm: {cell_mm / 10!r} is not a positive number")
    pc = m.per_call
    per_cell = cell_mm / pc.forward_mm
    per_90 = (90.0 / pc.left_deg, 90.0 / pc.right_deg)
    mult = whole_calls(per_cell)
    turns = (whole_calls(per_90[0]), whole_calls(per_90[1]))
    plan = plan_end_points(route, mult, turns, pc, cell_mm, heading, cells)
    yaw = corr = up = None
    capped = False
    if m.forward_yaw_deg is not None:
        yaw = m.forward_yaw_deg / m.forward_calls
        # The reading's error per call (uniform over the resolution), for the runs' weight against the prior.
        up = yaw_update([*yaw_runs, (yaw_correction_deg, yaw)],
                        reading=m.resolution_deg / m.forward_calls / math.sqrt(12.0))
        corr, capped = (yaw_correction_deg, up.new), up.capped
    return Fit(m, pc, cell_mm, per_cell, mult, per_90, turns, mult * pc.forward_mm - cell_mm,
               (turns[0] * pc.left_deg - 90.0, turns[1] * pc.right_deg - 90.0), plan, yaw, corr, capped, up)


def route_cells(route, start=(0, 0)) -> list[tuple[int, int]]:
    """Cells [row, col] visited by a route of action ids from `start` (no grid needed: only geometry)."""
    step = {0: (0, -1), 1: (1, 0), 2: (0, 1), 3: (-1, 0)}
    cells = [tuple(start)]
    for a in route:
        dr, dc = step[a]
        cells.append((cells[-1][0] + dr, cells[-1][1] + dc))
    return cells


def plan_end_points(route, multiplier, turn_calls, pc: PerCall, cell_mm, heading="Down", cells=None) -> dict:
    """End-point error of the route's heading-mode plan with fixed and with error-diffused counts."""
    cells = cells or route_cells(route)
    out = {"route": [ACTIONS[a] for a in route], "heading": heading}
    for counts in ("fixed", "diffused"):
        steps = plan_motion(list(route), forward_multiplier=multiplier, turn_calls=turn_calls, heading=heading,
                            counts=counts, per_call=pc, cell_mm=cell_mm)
        err = end_point_error(steps, cells, pc, cell_mm, heading)
        out[counts] = {**err, "counts": [[s.primitive, s.count] for s in steps]}
    return out


def describe(f: Fit) -> list[str]:
    """The fit as the lines `calibrate fit` prints."""
    pc, m = f.per_call, f.m
    cell_cm = f.cell_mm / 10.0
    lines = [
        f"forward: {pc.forward_mm:.2f} mm per call ({m.forward_calls} calls went {m.forward_cm:g} cm) -> "
        f"{f.calls_per_cell:.3f} calls per {cell_cm:g} cm cell -> multiplier {f.multiplier} "
        f"(leaves {f.cell_residual_mm / 10:+.2f} cm per cell)",
        f"turn left: {pc.left_deg:.3f} deg per call ({m.left_calls} calls turned {m.left_deg:g} deg) -> "
        f"{f.calls_per_90[0]:.3f} calls per 90 deg -> {f.turn_calls[0]} (leaves {f.turn_residual_deg[0]:+.2f} deg "
        f"per turn)",
        f"turn right: {pc.right_deg:.3f} deg per call ({m.right_calls} calls turned {m.right_deg:g} deg) -> "
        f"{f.calls_per_90[1]:.3f} calls per 90 deg -> {f.turn_calls[1]} (leaves {f.turn_residual_deg[1]:+.2f} "
        f"deg per turn)",
    ]
    if pc.lateral_mm:
        lines.append(f"sideways drift: {pc.lateral_mm:+.2f} mm per forward call (+ = left); no call count "
                     "corrects it, so it stays in the end-point error")
    if f.yaw_per_call is not None:
        before, after = f.yaw_correction
        up = f.yaw_update
        if up.converged:
            how = (f"within +-{YAW_CONVERGED:g} deg per call: forward_yaw_correction_deg kept at {after:+.3f}; "
                   "converged, no further run needed")
        elif up.best:
            how = (f"{up.runs} recorded runs, none within +-{YAW_CONVERGED:g} deg per call: forward_yaw_correction_deg "
                   f"{after:+.3f}, the one of the smallest measured yaw; stop here (more runs do not help: "
                   "trim the hip-roll servos, gridwalk robot trim, and start a new record)")
        else:
            how = (f"forward_yaw_correction_deg {after:+.3f} (was {before:+.3f}): each forward call turns back "
                   "by that much")
            if up.runs > 1:
                sec = "one correction walked" if up.secant is None else f"the runs alone say {up.secant:.2f}"
                how += (f"; from the {up.runs} recorded runs of this gait set: a line with response gain "
                        f"{up.gain:.2f} ({sec}; shrunk toward {YAW_GAIN:g}, clamped to {YAW_GAIN_RANGE[0]:g}.."
                        f"{YAW_GAIN_RANGE[1]:g})")
            how += (f"; next: walk the calibration run again with the profile written (calibrate plan --profile) "
                    f"and fit that run with it as --profile (run {up.runs + 1} of at most {YAW_MAX_RUNS}), until a "
                    f"run's forward yaw is within +-{YAW_CONVERGED:g} deg per call")
        lines.append(f"forward yaw: {f.yaw_per_call:+.3f} deg per call ({m.forward_calls} calls turned "
                     f"{m.forward_yaw_deg:+g} deg, + = left) -> " + how
                     + (" -- CAPPED: the robot yaws more than a correction should cure; trim its hip-roll "
                        "servos (gridwalk robot trim) and measure again" if f.yaw_capped else ""))
    if f.turn_angle is not None:
        for (key, v), side, ok, k in zip(f.turn_angle.items(), ("left", "right"), f.turn_converged, f.turn_calls):
            lines.append(f"turn angle {side} ({key}): " + (
                f"kept at {v['value']:g} deg: {k} calls make 90 within +-{TURN_CONVERGED_DEG:g} deg" if ok else
                f"{v['value']:g} deg commanded, so that {k} calls make 90 (one call turns about "
                f"{90.0 / k:.1f} deg; the counts cannot): walk the calibration run again with the profile written"))
    p = f.plan
    for counts in ("fixed", "diffused"):
        e = p[counts]
        lines.append(f"end point of {' '.join(p['route'])} ({counts} counts): {e['cm']:.1f} cm from the goal's "
                     f"centre, heading off by {e['heading_deg']:+.1f} deg, worst cell {e['worst_cell_cm']:.1f} cm "
                     f"(a cell is {cell_cm:g} cm)")
    return lines


# ---------------------------------------------------------------------------------------------------------
# The calibrated profile: a copy of the input with its [calibration] table rewritten, comments kept.

def _num(x: float) -> float:
    return round(float(x), 6) + 0.0


def count_values(f: Fit) -> dict:
    """The three whole call counts of a fit, each with its source."""
    pc, on = f.per_call, f.m.on or date.today().isoformat()
    fit_src = f"gridwalk calibrate fit {on}"
    return {
        "turn_calls_per_90_left": {"value": f.turn_calls[0], "source": (
            f"{fit_src}: 90 / {pc.left_deg:.3f} deg per call = {f.calls_per_90[0]:.3f}, nearest whole")},
        "turn_calls_per_90_right": {"value": f.turn_calls[1], "source": (
            f"{fit_src}: 90 / {pc.right_deg:.3f} deg per call = {f.calls_per_90[1]:.3f}, nearest whole")},
        "forward_multiplier": {"value": f.multiplier, "source": (
            f"{fit_src}: {f.cell_mm:g} mm cell / {pc.forward_mm:.3f} mm per call = {f.calls_per_cell:.3f}, "
            "nearest whole")},
    }


def yaw_value(f: Fit) -> dict:
    """The gait set's forward_yaw_correction_deg with its range and source."""
    from gridwalk.robot.profile import YAW_CORRECTION_MAX_DEG as cap

    before, after = f.yaw_correction
    on = f.m.on or date.today().isoformat()
    up = f.yaw_update
    if up.converged:
        how = f"kept: the {f.yaw_per_call:+.3f} deg per forward call measured with it is within +-{YAW_CONVERGED:g}"
    elif up.best:
        how = (f"the correction of the smallest yaw of the {up.runs} runs in [calibration] forward_yaw_runs, none "
               f"within +-{YAW_CONVERGED:g} deg per forward call")
    elif up.runs == 1:
        how = f"{before:+g} deg per call less the {f.yaw_per_call:+.3f} deg per forward call measured"
    else:
        how = (f"zero of a line through the {up.runs} runs in [calibration] forward_yaw_runs (response gain "
               f"{up.gain:.3f}), the last {f.yaw_per_call:+.3f} deg per forward call with {before:+g}")
    return {"value": after, "range": [-cap, cap], "source": (
        f"gridwalk calibrate fit {on}: {how}" + (f", capped at +-{cap:g}" if f.yaw_capped else ""))}


def yaw_runs_value(f: Fit, old_runs, gait_set_name: str) -> dict:
    """[calibration] forward_yaw_runs: the recorded runs (every gait set's, `old_runs` of the profile) and this
    fit's, oldest first."""
    on = f.m.on or date.today().isoformat()
    rows = [{"on": r.on, "gait_set": r.gait_set, "calls": r.calls, "walked_deg": r.walked_deg,
             "yaw_deg_per_call": r.yaw_deg_per_call, "wrote_deg": r.wrote_deg} for r in old_runs]
    rows.append({"on": on, "gait_set": gait_set_name, "calls": f.m.forward_calls,
                 "walked_deg": _num(f.yaw_correction[0]), "yaw_deg_per_call": _num(f.yaw_per_call),
                 "wrote_deg": _num(f.yaw_correction[1])})
    return {"value": rows[-100:], "source": (
        "gridwalk calibrate fit: every measured forward-yaw run, oldest first: the gait set's "
        "forward_yaw_correction_deg walked, the yaw per forward call measured (+ = left) and the correction the "
        "fit wrote; the next fit of that set uses them all")}


def calibration_table(f: Fit, old: dict, source_name: str, gait_set: str = "", yaw_runs=(),
                      set_name: str = "", turn_runs=()) -> str:
    """The new [calibration] table as TOML text, every value with its source (and the range its reading
    allows, for the measured ones). Keys of the old table this module does not write are kept. Measured with
    another gait set than the default (`gait_set`), the counts go to that set's table and these keep theirs.
    A measured forward yaw appends its run to `yaw_runs` (the record kept) as gait set `set_name`'s."""
    from gridwalk.robot.profile import _toml_key, _toml_value

    m, pc, on = f.m, f.per_call, f.m.on or date.today().isoformat()
    rc, rd = m.resolution_cm, m.resolution_deg
    n_f, n_l, n_r = m.forward_calls, m.left_calls, m.right_calls
    fit_src = f"gridwalk calibrate fit {on}"
    values = {
        **({} if gait_set else count_values(f)),
        "cell_size_mm": {"value": _num(f.cell_mm), "source": f"{fit_src}: the floor's cell"},
        "forward_mm_per_call": {
            "value": _num(pc.forward_mm),
            "range": [_num(10 * max(m.forward_cm - rc, 0) / n_f), _num(10 * (m.forward_cm + rc) / n_f)],
            "source": f"measured {on}: {n_f} forward calls went {m.forward_cm:g} cm (read to {rc:g} cm)"},
        "turn_left_deg_per_call": {
            "value": _num(pc.left_deg),
            "range": [_num(max(m.left_deg - rd, 0) / n_l), _num((m.left_deg + rd) / n_l)],
            "source": f"measured {on}: {n_l} left-turn calls turned {m.left_deg:g} deg (read to {rd:g} deg)"},
        "turn_right_deg_per_call": {
            "value": _num(pc.right_deg),
            "range": [_num(max(m.right_deg - rd, 0) / n_r), _num((m.right_deg + rd) / n_r)],
            "source": f"measured {on}: {n_r} right-turn calls turned {m.right_deg:g} deg (read to {rd:g} deg)"},
        "lateral_mm_per_call": {
            "value": _num(pc.lateral_mm),
            "range": [_num(10 * (m.lateral_cm - rc) / n_f), _num(10 * (m.lateral_cm + rc) / n_f)],
            "source": f"measured {on}: {m.lateral_cm:+g} cm sideways over {n_f} forward calls (+ = left)"},
        **({} if m.forward_yaw_deg is None else {"forward_yaw_deg_per_call": {
            "value": _num(m.forward_yaw_deg / n_f),
            "range": [_num((m.forward_yaw_deg - rd) / n_f), _num((m.forward_yaw_deg + rd) / n_f)],
            "source": f"measured {on}: {n_f} forward calls turned the heading {m.forward_yaw_deg:+g} deg "
                      f"(+ = left, read to {rd:g} deg), with a forward_yaw_correction_deg of "
                      f"{f.yaw_correction[0]:+g}"},
            "forward_yaw_runs": yaw_runs_value(f, yaw_runs, set_name or gait_set)}),
        **({} if f.turn_row is None else {"turn_angle_runs": {"value": [
            *({"on": r.on, "gait_set": r.gait_set, "left_angle_deg": r.walked_angles[0],
               "right_angle_deg": r.walked_angles[1], "left_deg_per_call": r.deg_per_call[0],
               "right_deg_per_call": r.deg_per_call[1], "wrote_left_deg": r.wrote_angles[0],
               "wrote_right_deg": r.wrote_angles[1]} for r in turn_runs), f.turn_row][-100:], "source": (
            "gridwalk calibrate fit: every measured run of a coarse turn (whole calls of more than 22.5 deg), "
            "oldest first: the commanded angles walked, the turn per call measured and the angles the fit wrote "
            "(deg); the next fit of that set uses them all")}}),
        "measured_on": on,
        "measured_calls": {"value": [n_f, n_l, n_r], "source": "forward, left and right calls of the run measured"},
        **({"measured_gait_set": gait_set} if gait_set else {}),
    }
    lines = [
        "[calibration]",
        f"# Calibrated by `gridwalk calibrate fit` on {on} from {source_name}: the call counts are the nearest",
        "# whole calls for the measured per-call figures (each with the range its reading allows).",
    ]
    lines += [f"{k} = {_toml_value(v)}" for k, v in values.items()]
    lines += [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in old.items() if k not in values]
    return "\n".join(lines) + "\n"


_HEADER = re.compile(r"^[ \t]*\[([^\[\]]+)\][ \t]*(#.*)?$", re.M)


def _table_span(lines: list[str], section: str) -> tuple[int, int] | None:
    """(header line, end) of the table [section] in a profile's lines; None if there is none."""
    start = next((i for i, ln in enumerate(lines) if (m := _HEADER.match(ln)) and m.group(1).strip() == section), None)
    if start is None:
        return None
    return start, next((i for i in range(start + 1, len(lines)) if _HEADER.match(lines[i])), len(lines))


def _drop_keys(text: str, section: str, keys) -> str:
    """`text` without the one-line `key = ...` entries of `keys` in the table [section]."""
    lines = text.split("\n")
    span = _table_span(lines, section)
    if span is None:
        return text
    start, end = span
    lines[start + 1:end] = [ln for ln in lines[start + 1:end] if ln.split("=", 1)[0].strip() not in keys]
    return "\n".join(lines)


def _set_counts(text: str, section: str, values: dict) -> str | None:
    """`text` with keys of `values` set in the table [section] (lines replaced, or added after its header);
    None if there is no such table."""
    from gridwalk.robot.profile import _toml_value

    lines = text.split("\n")
    span = _table_span(lines, section)
    if span is None:
        return None
    start, end = span
    todo = dict(values)
    for i in range(start + 1, end):
        key = lines[i].split("=", 1)[0].strip()
        if key in todo:
            lines[i] = f"{key} = {_toml_value(todo.pop(key))}"
    lines[start + 1:start + 1] = [f"{k} = {_toml_value(v)}" for k, v in todo.items()]
    return "\n".join(lines)


def calibrated_profile_text(text: str, f: Fit, source_name: str, gait_set: str = "", yaw_runs=(),
                            set_name: str = "", turn_runs=()) -> str:
    """The input profile's text with [calibration] replaced (comments and layout elsewhere kept), and, for a
    fit of a named gait set other than the default, its counts in [gait.sets.NAME]. Checked by parsing:
    everything else must read back equal, else the whole document is re-serialised."""
    import copy
    import tomllib

    data = tomllib.loads(text)
    original = text
    old = data.get("calibration", {})
    table = calibration_table(f, old if isinstance(old, dict) else {}, source_name, gait_set, yaw_runs, set_name,
                              turn_runs)
    if gait_set:
        counted = _set_counts(text, f"gait.sets.{gait_set}", count_values(f))
        if counted is None:
            raise UserError(f"--gait-set {gait_set}: the profile has no [gait.sets.{gait_set}] table")
        want_sets = copy.deepcopy(data)
        want_sets["gait"]["sets"][gait_set].update(count_values(f))
        data, text = want_sets, counted
    if f.yaw_correction is not None or f.turn_angle is not None:
        vals = {**({} if f.yaw_correction is None else {"forward_yaw_correction_deg": yaw_value(f)}),
                **(f.turn_angle or {})}
        section = f"gait.sets.{gait_set}" if gait_set else "gait"
        corrected = _set_counts(text, section, vals)
        if corrected is None:
            raise UserError(f"the profile has no [{section}] table for forward_yaw_correction_deg")
        data = copy.deepcopy(data)
        (data["gait"]["sets"][gait_set] if gait_set else data["gait"]).update(vals)
        text = corrected
    headers = list(_HEADER.finditer(text))
    new = None
    for i, h in enumerate(headers):
        if h.group(1).strip() == "calibration":
            end = headers[i + 1].start() if i + 1 < len(headers) else len(text)
            body = text[:h.start()] + table + ("\n" + text[end:] if end < len(text) else "")
            new = body
            break
    if new is None:
        new = text.rstrip("\n") + "\n\n" + table
    try:
        back = tomllib.loads(new)
    except tomllib.TOMLDecodeError:
        back = None
    want = {k: v for k, v in data.items() if k != "calibration"}
    if back is None or {k: v for k, v in back.items() if k != "calibration"} != want:
        # A layout this text surgery does not understand (dotted keys, odd headers): write the document
        # anew (values, sources and ranges kept; comments lost).
        from gridwalk.robot.profile import profile_toml

        new = profile_toml(want) + "\n" + table
    on = f.m.on or date.today().isoformat()
    return stamped(original, new, f"{source_name} calibrated on {on} by `gridwalk calibrate fit`")


def _marks(text: str) -> tuple[list[str], str]:
    """(gridwalk's mark lines at the top of a profile's text, the rest)."""
    lines = text.split("\n")
    n = 0
    while n < len(lines) and lines[n].startswith(MARK):
        n += 1
    return lines[:n], "\n".join(lines[n:])


def stamped(before: str, after: str, entry: str) -> str:
    """`after` (a profile gridwalk made from the text `before`) under gridwalk's marks: `entry` (what made it,
    from which file, when) on the first line, then the marks `before` carried, newest first, MARK_HISTORY lines
    at most (the oldest go). The one writer of the marks: `calibrate fit`, `calibrate twin`, `robot trim`."""
    history, _ = _marks(before)
    _, body = _marks(after)
    return "\n".join([f"{MARK} {entry}", *history][:MARK_HISTORY]) + "\n" + body


def fit_profile(profile, text: str, m: Measurements, cell_mm: float, source_name: str, gait_set: str = "",
                route=PAPER_ROUTE, heading: str = "Down", cells=None, restart: bool = False) -> tuple[Fit, str]:
    """`gridwalk calibrate fit` on a loaded profile (the gait set walked selected) and its TOML text: the fit
    (with the forward-yaw runs the profile records for that set, unless `restart`) and the calibrated text.
    The one code path of the CLI and of a calibration walked in the twin (calibrate.twin_robot)."""
    import dataclasses

    name = profile.gait_set
    runs = yaw_record(profile, name, restart) if m.forward_yaw_deg is not None else []
    f = fit(m, cell_mm, route, heading, cells, profile.gait.forward_yaw_correction_deg or 0.0,
            [(r.walked_deg, r.yaw_deg_per_call) for r in runs])
    measured = profile.measured
    old = measured.yaw_runs if measured is not None else ()
    keep = [r for r in old if not (restart and r.gait_set == name)]
    turns = [r for r in (measured.turn_runs if measured is not None else ()) if not (restart and r.gait_set == name)]
    if max(f.turn_calls) <= TURN_ANGLE_MAX_CALLS:
        f = dataclasses.replace(f, **turn_angles(profile, f, [r for r in turns if r.gait_set == name]))
    return f, calibrated_profile_text(text, f, source_name, gait_set, keep, name, turns)


TURN_ANGLE_MAX_CALLS = 4  # whole turn calls per 90 deg at most for which the fit sets the turn angle (> 22.5 deg a call)
TURN_CONVERGED_DEG = 2.0  # a direction whose whole calls make 90 within this (deg per turn) keeps its angle


def turn_angles(profile, f: Fit, runs) -> dict:
    """The coarse turn's angles (calibrate.turn_angle.turn_angle_values: keep the whole calls, scale the commanded
    angle so they make 90 deg, from every recorded run of the set and this one), a direction within
    TURN_CONVERGED_DEG keeping its angle; the Fit fields turn_angle, turn_row, turn_converged. The record must
    describe the set's angles now (else one `error:`)."""
    from gridwalk.calibrate.turn_angle import turn_angle_values

    g = profile.gait
    walked = (g.turn_angle_deg, g.turn_angle_right_deg or g.turn_angle_deg)
    if runs and any(abs(a - b) > 1e-6 for a, b in zip(walked, runs[-1].wrote_angles)):
        raise UserError(f"robot profile {profile.source}: gait set {g.name!r} turns {walked[0]:g} / {walked[1]:g} "
                        f"deg per call commanded, but its last recorded turn run ({runs[-1].on}) wrote "
                        f"{runs[-1].wrote_angles[0]:g} / {runs[-1].wrote_angles[1]:g}: the record is not this "
                        "profile's (edited by hand?); give the profile the fit wrote, or --forward-yaw-restart")
    pc = f.per_call
    per_call = (pc.left_deg, pc.right_deg)
    hist = [[(r.walked_angles[i], r.deg_per_call[i]) for r in runs] + [(walked[i], per_call[i])] for i in (0, 1)]
    section = f"gait.sets.{g.name}" if g.name != profile.gait_set_names[0] else "gait"
    about = profile.about(f"{section}.turn_angle_deg")
    on = f.m.on or date.today().isoformat()
    vals = turn_angle_values(hist[0], hist[1], f.turn_calls, on, about.range if about and about.range else None)
    ok = tuple(abs(k * w - 90.0) <= TURN_CONVERGED_DEG for k, w in zip(f.turn_calls, per_call))
    for (key, v), keep, a in zip(list(vals.items()), ok, walked):
        if keep:
            vals[key] = {**v, "value": _num(a), "source": f"gridwalk calibrate fit {on}: kept, {v['source'].split(': ', 1)[1]}"}
    row = {"on": on, "gait_set": g.name, "left_angle_deg": _num(walked[0]), "right_angle_deg": _num(walked[1]),
           "left_deg_per_call": _num(per_call[0]), "right_deg_per_call": _num(per_call[1]),
           "wrote_left_deg": vals["turn_angle_deg"]["value"], "wrote_right_deg": vals["turn_angle_right_deg"]["value"]}
    return {"turn_angle": vals, "turn_row": row, "turn_converged": ok}


def check_out(profile_in: Path, out: Path, tool: str = "calibrate fit") -> None:
    """Never over the input, never over a file gridwalk did not write; refuses before any work is done."""
    if out.exists() or out.is_symlink():
        if out.is_dir():
            raise UserError(f"--out {out}: is a folder; give a file name for the calibrated profile")
        try:
            same = out.resolve() == profile_in.resolve() or os.path.samefile(out, profile_in)
        except OSError:
            same = False
        if same:
            raise UserError(f"--out {out}: is the input profile; {tool} writes a calibrated copy, never "
                            "over its input")
        if out.is_symlink():
            raise UserError(f"--out {out}: is a symbolic link; give a new file name")
        from gridwalk.files import read_bytes

        try:  # bounded and non-blocking: a FIFO or a device at --out is refused, not read forever
            first = read_bytes(out, f"--out {out}", limit=1 << 20).decode("utf-8", "replace").split("\n", 1)[0]
        except UserError:
            first = ""
        if not first.startswith(MARK):
            raise UserError(f"--out {out}: exists and was not written by gridwalk; give a new name")
    parent = out.resolve().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise UserError(f"--out {out}: cannot write in {probe}")


def write_text_atomic(out: Path, text: str) -> None:
    """One file, complete or not at all: a temporary sibling renamed over it."""
    import tempfile

    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.tmp-", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
