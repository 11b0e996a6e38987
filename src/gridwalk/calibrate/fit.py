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
                "forward_yaw_correction_deg": self.yaw_correction[1], "capped": self.yaw_capped}}),
        }


def yaw_correction(yaw_per_call: float, before: float) -> tuple[float, bool]:
    """The gait set's new forward-yaw correction (deg per call): the one it was measured with, less the yaw it
    still showed, capped at +-YAW_CORRECTION_MAX_DEG (a bigger yaw wants trimmed servos); and whether capped."""
    from gridwalk.robot.profile import YAW_CORRECTION_MAX_DEG as cap

    want = before - yaw_per_call
    new = max(-cap, min(cap, want))
    return round(new, 4) + 0.0, new != want


def fit(m: Measurements, cell_mm: float, route=PAPER_ROUTE, heading: str = "Down", cells=None,
        yaw_correction_deg: float = 0.0) -> Fit:
    """The whole call counts the measurements give, and what rounding leaves (pure). `yaw_correction_deg`: the
    forward-yaw correction of the gait set the run was walked with (what a measured forward yaw adds to)."""
    m = m.checked()
    if not (math.isfinite(cell_mm) and cell_mm > 0):
        raise UserError(f"--cell-cm: {cell_mm / 10!r} is not a positive number")
    pc = m.per_call
    per_cell = cell_mm / pc.forward_mm
    per_90 = (90.0 / pc.left_deg, 90.0 / pc.right_deg)
    mult = whole_calls(per_cell)
    turns = (whole_calls(per_90[0]), whole_calls(per_90[1]))
    plan = plan_end_points(route, mult, turns, pc, cell_mm, heading, cells)
    yaw = corr = None
    capped = False
    if m.forward_yaw_deg is not None:
        yaw = m.forward_yaw_deg / m.forward_calls
        after, capped = yaw_correction(yaw, yaw_correction_deg)
        corr = (yaw_correction_deg, after)
    return Fit(m, pc, cell_mm, per_cell, mult, per_90, turns, mult * pc.forward_mm - cell_mm,
               (turns[0] * pc.left_deg - 90.0, turns[1] * pc.right_deg - 90.0), plan, yaw, corr, capped)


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
        lines.append(f"forward yaw: {f.yaw_per_call:+.3f} deg per call ({m.forward_calls} calls turned "
                     f"{m.forward_yaw_deg:+g} deg, + = left) -> forward_yaw_correction_deg {after:+.3f} "
                     f"(was {before:+.3f}): each forward call turns back by that much"
                     + (" -- CAPPED: the robot yaws more than a correction should cure; trim its hip-roll "
                        "servos (gridwalk robot trim) and measure again" if f.yaw_capped else ""))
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
    return {"value": after, "range": [-cap, cap], "source": (
        f"gridwalk calibrate fit {on}: {before:+g} deg per call less the {f.yaw_per_call:+.3f} deg per forward "
        f"call measured" + (f", capped at +-{cap:g}" if f.yaw_capped else ""))}


def calibration_table(f: Fit, old: dict, source_name: str, gait_set: str = "") -> str:
    """The new [calibration] table as TOML text, every value with its source (and the range its reading
    allows, for the measured ones). Keys of the old table this module does not write are kept. Measured with
    another gait set than the default (`gait_set`), the counts go to that set's table and these keep theirs."""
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
                      f"{f.yaw_correction[0]:+g}"}}),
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


def _set_counts(text: str, section: str, values: dict) -> str | None:
    """`text` with keys of `values` set in the table [section] (lines replaced, or added after its header);
    None if there is no such table."""
    from gridwalk.robot.profile import _toml_value

    lines = text.split("\n")
    start = next((i for i, ln in enumerate(lines) if (m := _HEADER.match(ln)) and m.group(1).strip() == section), None)
    if start is None:
        return None
    end = next((i for i in range(start + 1, len(lines)) if _HEADER.match(lines[i])), len(lines))
    todo = dict(values)
    for i in range(start + 1, end):
        key = lines[i].split("=", 1)[0].strip()
        if key in todo:
            lines[i] = f"{key} = {_toml_value(todo.pop(key))}"
    lines[start + 1:start + 1] = [f"{k} = {_toml_value(v)}" for k, v in todo.items()]
    return "\n".join(lines)


def calibrated_profile_text(text: str, f: Fit, source_name: str, gait_set: str = "") -> str:
    """The input profile's text with [calibration] replaced (comments and layout elsewhere kept), and, for a
    fit of a named gait set other than the default, its counts in [gait.sets.NAME]. Checked by parsing:
    everything else must read back equal, else the whole document is re-serialised."""
    import copy
    import tomllib

    data = tomllib.loads(text)
    original = text
    old = data.get("calibration", {})
    table = calibration_table(f, old if isinstance(old, dict) else {}, source_name, gait_set)
    if gait_set:
        counted = _set_counts(text, f"gait.sets.{gait_set}", count_values(f))
        if counted is None:
            raise UserError(f"--gait-set {gait_set}: the profile has no [gait.sets.{gait_set}] table")
        want_sets = copy.deepcopy(data)
        want_sets["gait"]["sets"][gait_set].update(count_values(f))
        data, text = want_sets, counted
    if f.yaw_correction is not None:
        vals = {"forward_yaw_correction_deg": yaw_value(f)}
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
