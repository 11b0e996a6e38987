"""The report's figures, one function per picture: RunFolder -> Canvas (gridwalk.report.canvas, drawn with
Pillow; `.png()` gives the file, a notebook shows it as is).

Colours are Okabe & Ito's colour-blind-safe set, heat maps use cividis. Nothing loops over cells: maps up to
1024 x 1024 draw as images, and the per-cell marks (policy arrows, coordinate labels) appear only on maps
small enough to read them. Layouts are fixed, in inches at 100 dpi, so every picture has a known size.
"""

from __future__ import annotations

import math

import numpy as np

from gridwalk.report.canvas import DPI, PX_PER_PT, SS, Canvas, colour_map, font, nice_ticks, tick_label
from gridwalk.report.data import RunFolder

# Okabe & Ito (2008)
BLUE, ORANGE, GREEN, VERMILION, SKY, PURPLE, YELLOW, BLACK = (
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#56B4E9", "#CC79A7", "#F0E442", "#000000")
PRIM_COLOUR = {"forward": BLUE, "reverse": PURPLE, "turn_left": ORANGE, "turn_right": GREEN, "stand": "#999999"}
PRIM_SHORT = {"forward": "F", "reverse": "B", "turn_left": "L", "turn_right": "R", "stand": "S"}
HOLE, FREE, LIGHT = "#3a3a3a", "#f4f4f4", "#e6e6e6"
ARROW_MAX_SIDE = 32  # policy arrows up to 32 x 32 cells
LABEL_MAX_CELLS = 40  # a coordinate label on every route cell up to this route length
TEXT_MAX_STEPS = 40  # call counts written on the timeline bars up to this many plan steps
# Action ids 0 Left, 1 Down, 2 Right, 3 Up as (dx, dy) in Table I coordinates (y up)
ACTION_DXY = np.array([[-1, 0], [0, -1], [1, 0], [0, 1]], dtype=float)
SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")
HEADING_DXY = {"Left": (-1.0, 0.0), "Down": (0.0, -1.0), "Right": (1.0, 0.0), "Up": (0.0, 1.0)}


def _margin(lo: float, hi: float, frac: float = 0.05) -> tuple[float, float]:
    pad = (hi - lo) * frac if hi > lo else 0.5
    return lo - pad, hi + pad


def _upper(hi: float) -> float:
    """The top of an axis that starts at 0 and holds values up to hi: 5 % above them."""
    return hi * 1.05 if hi > 0 else 1.0


# ------------------------------------------------------------------------------------------------ training

def _moving_average(x: np.ndarray, w: int) -> np.ndarray:
    """Trailing mean over up to w episodes (shorter at the start), by cumulative sums."""
    c = np.cumsum(np.concatenate([[0.0], x]))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - w)
    return (c[idx] - c[lo]) / (idx - lo)


def _thin(n: int, most: int = 3000) -> np.ndarray:
    return np.arange(0, n, max(1, n // most))


def training(run: RunFolder) -> Canvas:
    t = run.training
    learning = run.plan.get("learning", {})
    attempts_meta = learning.get("attempts", [])
    block = learning.get("episodes", "block") == "block"
    steps = learning.get("steps_per_episode", 1000)
    ids = np.unique(t["attempt"]).astype(int) if len(t["attempt"]) else np.array([1])
    n = len(ids)
    pw = 8.0 if n == 1 else max(3.2, min(5.0, 16.0 / n))  # panel width (in)
    L, R, gap, B, H, top = 1.15, 0.25, 0.55, 0.55, 1.9, 0.95
    c = Canvas(L + n * pw + (n - 1) * gap + R, B + 2 * H + 0.35 + top)
    c.title("Training: how the Q-learner improved, episode by episode",
            (f"one episode = a block of {steps} steps; in it the learner starts again at S after each hole, goal or "
             f"{learning.get('time_limit', 100)} steps" if block
             else "one episode = one try from S, ended by a hole, the goal or the step limit")
            + (f"; {n} attempts of --episodes auto, the last one is kept" if n > 1 else ""))
    for j, k in enumerate(ids):
        sel = t["attempt"] == k
        ep, ret, eps, ok = t["episode"][sel], t["return"][sel], t["epsilon"][sel], t["success"][sel]
        w = max(5, len(ep) // 25)
        x0 = L + j * (pw + gap)
        xlim = _margin(float(ep.min()), float(ep.max())) if len(ep) else (0.0, 1.0)
        top_ax = c.panel(x0, B + H + 0.35, pw, H, xlim, (0.0, _upper(float(ret.max())) if len(ret) else 1.0))
        bottom = c.panel(x0, B, pw, H, xlim, (-0.03, 1.05))
        xt = nice_ticks(*xlim, integer=True)
        top_ax.frame(ylabel=("goals reached\nper episode" if block else "return per episode\n(1 = goal)")
                     if j == 0 else None, xticks=xt, grid="xy", xlabels_shown=False)
        bottom.frame(xlabel="episode", ylabel="fraction (0 to 1)" if j == 0 else None, xticks=xt,
                     yticks=[0, 0.2, 0.4, 0.6, 0.8, 1.0], grid="xy")
        th = _thin(len(ep))
        top_ax.line(ep[th], ret[th], SKY, 0.8)
        top_ax.line(ep[th], _moving_average(ret, w)[th], BLUE, 2.2)
        if not ok.any():
            top_ax.text(float(np.mean(xlim)), top_ax.ylim[1] * 0.55,
                        "no episode reached the goal:\nwithout a reward to follow, the learner only wanders",
                        size=9, colour="#444444")
        meta = attempts_meta[k - 1] if 0 < k <= len(attempts_meta) else {}
        verdict = "greedy route shortest and safe ✓" if meta.get("ok", True) else "route not shortest: retried"
        top_ax.title(f"attempt {k}: {len(ep)} episodes, {meta.get('init', '?')} start — {verdict}",
                     size=10 if n == 1 else 8.5)
        bottom.line(ep[th], _moving_average(ok, w)[th], GREEN, 2.2)
        bottom.line(ep[th], eps[th], VERMILION, 1.8, dash=True)
        if j == 0:
            top_ax.legend([("thin", SKY, "each episode"), ("line", BLUE, f"mean of the last {w}")],
                          "lower right" if block else "upper left")
            bottom.legend([("line", GREEN, f"success: episodes reaching G (last {w})"),
                           ("dash", VERMILION, "epsilon = chance of a random move")], "center right")
    return c


# ------------------------------------------------------------------------------------------------ the grid

def _letters(run: RunFolder) -> np.ndarray:
    rows = run.rows
    return np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(len(rows), len(rows[0]))


def _xy(cells, n_rows) -> np.ndarray:
    """(row, col) cells -> Table I coordinates: x = column, y = row counted from the bottom."""
    c = np.asarray(cells, dtype=float).reshape(-1, 2)
    return np.column_stack([c[:, 1], n_rows - 1 - c[:, 0]])


def _cell_borders(ax, shape) -> None:
    n_rows, n_cols = shape
    if max(n_rows, n_cols) <= 32:  # white lines between the cells
        w = max(1, round(1.2 * PX_PER_PT))
        for X in ax.X(np.arange(0.5, n_cols - 1, 1.0)):
            ax.draw.line([(X, ax.y0), (X, ax.y1)], fill="#ffffff", width=w)
        for Y in ax.Y(np.arange(0.5, n_rows - 1, 1.0)):
            ax.draw.line([(ax.x0, Y), (ax.x1, Y)], fill="#ffffff", width=w)


def _map_frame(ax, shape) -> None:
    n_rows, n_cols = shape
    ax.frame(xlabel="x = column", ylabel="y = row from the bottom", box=True,
             xticks=nice_ticks(0, n_cols - 1, most=11, integer=True),
             yticks=nice_ticks(0, n_rows - 1, most=11, integer=True))


def _start_goal(ax, run: RunFolder, big: int) -> None:
    """S and G written in their cells on small maps; a circle and a star on large ones."""
    (sx, sy), (gx, gy) = _xy([run.plan["start"], run.plan["goal"]], run.shape[0])
    if big <= 16:
        fs = 15 if big <= 6 else 10
        for x, y, ch in ((sx, sy, "S"), (gx, gy, "G")):
            ax.text(x - 0.42, y + 0.42, ch, size=fs, bold=True, anchor="la", box="#ffffff")
        return
    size = max(5.5, min(14.0, 55.0 / math.sqrt(big)))
    ax.marker(sx, sy, "o", size, "#ffffff", BLACK, 1.5)
    ax.marker(gx, gy, "*", size * 1.4, YELLOW, BLACK, 1.0)


def _turn_points(run: RunFolder):
    """(x, y, label) of every turn of the plan, at the cell where the robot turns."""
    xy = _xy(run.plan["cells"], run.shape[0])
    out = []
    for st in run.plan["motion"]:
        if not st["primitive"].startswith("turn"):
            continue
        k = st["move"] + (1 if "(back)" in st.get("why", "") else 0)
        side = "left" if st["primitive"] == "turn_left" else "right"
        deg = "180" if "180" in st.get("why", "") else "90"
        back = " back" if "(back)" in st.get("why", "") else ""
        out.append((xy[k][0], xy[k][1], f"turn{back} {side} {deg}°: {st['count']} calls"))
    return out


def _arrows(ax, x, y, d, length, shaft, head_w, head_l, fill, edge=None, edge_pt=0.0) -> None:
    """Axis-parallel arrows centred at (x, y) along unit vectors d (n, 2), sizes in data units."""
    for cx, cy, (ux, uy) in zip(x, y, d):
        nx, ny = -uy, ux
        tail, tip = -length / 2, length / 2
        base = tip - head_l
        along = np.array([tail, base, base, tip, base, base, tail])
        across = np.array([shaft, shaft, head_w, 0.0, -head_w, -shaft, -shaft])
        ax.polygon(cx + along * ux + across * nx, cy + along * uy + across * ny, fill, edge, edge_pt)


def _colour_bar(c: Canvas, box, lo, hi, log, label) -> None:
    bar = c.panel(*box, (0, 1), (0, 1))
    t = np.linspace(1.0, 0.0, 256)[:, None]
    bar.image(np.repeat(colour_map(t), 2, axis=1))
    if log:
        decades = list(range(math.ceil(math.log10(lo) - 1e-9), math.floor(math.log10(hi) + 1e-9) + 1))
        if len(decades) >= 2:  # powers of ten, every k-th so that at most 6 are written
            k = math.ceil(len(decades) / 6)
            exps = decades[::-1][::k][::-1]
            vals = [10.0 ** e for e in exps]
            labels = ["1" if e == 0 else f"10{str(e).translate(SUPERSCRIPT)}" for e in exps]
        else:
            vals = [m * 10.0 ** e for e in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1)
                    for m in (1, 2, 5) if lo <= m * 10.0 ** e <= hi]
            labels = [f"{v:g}" for v in vals]
        pos = [math.log(v / lo) / math.log(hi / lo) for v in vals]
    else:
        vals = nice_ticks(lo, hi, most=6)
        pos = [(v - lo) / (hi - lo) for v in vals]
        labels = [tick_label(v, vals) for v in vals]
    d, lw = bar.draw, max(1, round(0.8 * PX_PER_PT))
    d.rectangle([bar.x0, bar.y0, bar.x1, bar.y1], outline=BLACK, width=lw)
    for p, s in zip(pos, labels):
        Y = float(bar.Y(p))
        d.line([(bar.x1, Y), (bar.x1 + 3.5 * PX_PER_PT, Y)], fill=BLACK, width=lw)
        c.text(bar.x1 + 5.5 * PX_PER_PT, Y, s, size=10, anchor="lm", inches=False)
    widest = max((d.textlength(s, font=font(10)) for s in labels), default=0)
    c.text(bar.x1 + 5.5 * PX_PER_PT + widest + 0.1 * DPI * SS, (bar.y0 + bar.y1) / 2, label, size=9, anchor="ma",
           rotate=True, inches=False)


def grid(run: RunFolder) -> Canvas:
    """Two panels: what was learned (V = max Q, greedy arrows) and what the robot will do (route, turns)."""
    n_rows, n_cols = run.shape
    letters = _letters(run)
    hole = letters == ord("H")
    goal = letters == ord("G")
    big = max(n_rows, n_cols)
    side = 4.6  # inches of the longer map side
    pw, ph = side * n_cols / big, side * n_rows / big
    turns = _turn_points(run)
    numbered = len(turns) <= 9 and big <= 16
    L, gap, top = 0.75, 1.75 + (0.25 if big > 100 else 0.0), 1.0  # 4-digit tick labels need the room
    B = 1.2 + (0.17 * ((len(turns) + 1) // 2) if numbered else 0.0)
    c = Canvas(L + 2 * side + gap + 0.3, B + side + top)
    y0 = B + (side - ph) / 2
    lim = ((-0.5, n_cols - 0.5), (-0.5, n_rows - 0.5))
    left = c.panel(L + (side - pw) / 2, y0, pw, ph, *lim)
    right = c.panel(L + side + gap + (side - pw) / 2, y0, pw, ph, *lim)
    c.title("The grid: what the learner found, and the route the robot will walk",
            "coordinates as in the paper's Table I: x = column, y = row counted from the bottom row")
    cell_pt = 72.0 * side / big  # one cell in points

    # Left: the values and the greedy policy.
    picture = np.empty((n_rows, n_cols, 3), dtype=np.uint8)
    picture[:] = (255, 255, 255)
    arrows = None
    if run.q is not None:
        q = run.q.reshape(n_rows, n_cols, 4)
        v = q.max(axis=2)
        terminal = hole | goal
        live = v[~terminal]
        lo, hi = (float(live.min()), float(live.max())) if live.size else (0.0, 1.0)
        # The goal and the holes end an episode, so their value is 0 by definition: they are not coloured.
        # V is about gamma ** (moves to the goal): on a large map a log scale keeps the far cells apart.
        log = lo > 0 and hi / lo > 50
        if hi <= lo:
            hi = lo + 1e-9
        t = np.log(np.maximum(v, lo) / lo) / math.log(hi / lo) if log else (v - lo) / (hi - lo)
        picture[~terminal] = colour_map(t[~terminal])
        gamma = run.plan.get("learning", {}).get("gamma", 0.99)
        _colour_bar(c, (L + side + 0.12, B + 0.25 * side, 0.15, 0.5 * side), lo, hi, log,
                    f"value V = max Q: brighter = closer to the goal\n(discounted reward, γ = {gamma:g}"
                    + (", log scale)" if log else ")"))
        if big <= ARROW_MAX_SIDE:
            best = q.argmax(axis=2)
            flat = np.ptp(q, axis=2) == 0  # nothing learned there: no arrow
            rr, cc = np.nonzero(~(hole | flat | goal))
            arrows = (cc.astype(float), (n_rows - 1 - rr).astype(float), ACTION_DXY[best[rr, cc]])
    picture[hole] = (0x3a, 0x3a, 0x3a)
    left.image(picture)
    _cell_borders(left, run.shape)
    if arrows is not None:
        _arrows(left, *arrows, length=0.55, shaft=0.035, head_w=0.095, head_l=0.17, fill="#ffffff", edge=BLACK,
                edge_pt=0.5)
    _map_frame(left, run.shape)
    _start_goal(left, run, big)
    left.title("What was learned: the value of each cell" +
               ("\nand the greedy action (arrow); dark = obstacle H" if big <= ARROW_MAX_SIDE
                else "\n(dark = obstacle H)"))

    # Right: the route the robot walks.
    floor = np.empty((n_rows, n_cols, 3), dtype=np.uint8)
    floor[:] = (0xf4, 0xf4, 0xf4)
    floor[hole] = (0x3a, 0x3a, 0x3a)
    right.image(floor)
    _cell_borders(right, run.shape)
    _map_frame(right, run.shape)
    xy = _xy(run.plan["cells"], n_rows)
    lw = max(2.0, min(4.0, 0.12 * cell_pt))
    right.line(xy[:, 0], xy[:, 1], BLUE, lw, round_joints=True)
    if 1 < len(xy) <= 4 * LABEL_MAX_CELLS and right.cell_px() >= 24:
        mid = (xy[1:] + xy[:-1]) / 2
        d = xy[1:] - xy[:-1]
        _arrows(right, mid[:, 0], mid[:, 1], d, length=0.15, shaft=0.0, head_w=0.075, head_l=0.15, fill=BLUE)
    _start_goal(right, run, big)
    coords = run.plan["coords"]
    if len(coords) <= LABEL_MAX_CELLS and big <= 16:
        fs = 9 if big <= 6 else 7
        for (x, y) in coords:
            right.text(x + 0.45, y - 0.43, f"({x},{y})", size=fs, anchor="rd")
    turn_size = 0.26 * cell_pt if big <= 32 else 4.0
    legend = [("line", BLUE, f"route: {len(xy) - 1} moves")]
    notes = []
    if turns:
        seen: dict[tuple, int] = {}
        for i, (x, y, label) in enumerate(turns, 1):
            right.marker(x, y, "o", turn_size, ORANGE, BLACK, 0.8)
            if numbered:
                k = seen.get((x, y), 0)
                seen[(x, y)] = k + 1
                right.text(x + 0.16 * k, y, str(i), size=8 if big > 6 else 10, bold=True)
                notes.append(f"{i}: {label} at ({x:.0f},{y:.0f})")
        legend.append(("o", ORANGE, f"turns on the spot: {len(turns)}"))
    heading = run.plan.get("heading", "Down")
    sx, sy = xy[0]
    right.marker(sx, sy, "^", 0.3 * cell_pt if big <= 32 else 9.0, VERMILION, BLACK, 0.6,
                 direction=HEADING_DXY.get(heading, (0.0, -1.0)))
    legend.append(("^", VERMILION, f"the robot faces {heading} at the start", BLACK,
                   HEADING_DXY.get(heading, (0.0, -1.0))))
    mode = run.plan.get("motion_mode", "heading")
    what = "it turns where the route changes direction" if mode == "heading" else \
        "the authors' way: turn, walk, turn back"
    right.title(f"What the robot will do: the route, (x,y) per cell;\n{what}")
    # Legend and the list of turns below the right panel, in the figure's bottom margin.
    x_in = L + side + gap + (side - pw) / 2
    below = c.legend(x_in, B - 0.5, legend, columns=2, size=8.5)
    if notes:
        lines = ["   ".join(notes[i:i + 2]) for i in range(0, len(notes), 2)]
        c.text(x_in, below - 0.04, "turns:  " + "\n            ".join(lines), size=8.5)
    return c


# ------------------------------------------------------------------------------------------------ the plan

def duration(seconds: float) -> str:
    """Robot time for a reader: 342.9 s = 5.7 min, or hours on a large map."""
    if seconds >= 3 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds:.1f} s = {seconds / 60:.1f} min"


def mode_steps(run: RunFolder) -> dict[str, list[dict]]:
    """The plan's steps in both motion modes (the run's and the other, recomputed from the same route)."""
    from gridwalk.grid import ACTIONS
    from gridwalk.motion import MODES, plan_motion

    plan = run.plan
    if run.kind != "route":
        return {run.kind: plan["motion"]}
    mode = plan.get("motion_mode", "heading")
    out = {mode: plan["motion"]}
    turn = plan.get("turn_calls_per_90")
    if turn and "forward_multiplier" in plan:
        ids = [ACTIONS.index(a) for a in plan["actions"]]
        for m in MODES:
            if m not in out:
                out[m] = [s.as_dict() for s in plan_motion(
                    ids, forward_multiplier=int(plan["forward_multiplier"]),
                    turn_calls=(int(turn["left"]), int(turn["right"])), mode=m,
                    heading=plan.get("heading", "Down"))]
    return out


def step_times(steps: list[dict], gait_seconds: dict) -> tuple[np.ndarray, np.ndarray]:
    """(start, duration) in robot seconds of each step: its calls times the gait's duration."""
    dur = np.array([s["count"] * float(gait_seconds.get(s["primitive"], 0.0)) for s in steps])
    start = np.concatenate([[0.0], np.cumsum(dur)[:-1]]) if len(dur) else dur
    return start, dur


def _timeline_row(ax, y, prims: list[str], start, dur, counts=None, height=0.6) -> None:
    """One bar per step, coloured by primitive; white gaps between steps unless they would hide the bars; the
    call counts written on bars wide enough for them."""
    edge = "#ffffff" if len(prims) <= 200 else None
    for p, x0, w in zip(prims, start, dur):
        ax.rect(x0, y - height / 2, x0 + w, y + height / 2, PRIM_COLOUR.get(p, "#999999"), edge, 0.8)
    if counts is not None and len(prims) <= TEXT_MAX_STEPS:
        for p, n, x0, w in zip(prims, counts, start, dur):
            label = f"{PRIM_SHORT.get(p, '?')}×{n}"
            if ax.draw.textlength(label, font=font(8, True)) + 6 * PX_PER_PT < w * ax.cell_px():  # where it fits
                ax.text(x0 + w / 2, y, label, size=8, bold=True, colour="#ffffff")


def _prim_legend(c: Canvas, used, gait_seconds, y_in) -> None:
    entries = [("patch", PRIM_COLOUR[p], f"{PRIM_SHORT[p]} = {p.replace('_', ' ')}"
                + (f" ({gait_seconds[p]:.1f} s per call)" if p in gait_seconds else ""))
               for p in PRIM_COLOUR if p in used]
    c.legend(0.2, y_in + 0.24, entries, columns=len(entries), size=9)


def plan(run: RunFolder) -> Canvas:
    gait_seconds = run.plan.get("gait_seconds", {})
    by_mode = mode_steps(run)
    est = dict(run.plan.get("estimated_robot_seconds_by_mode", {}))
    mine = run.plan.get("motion_mode", "heading") if run.kind == "route" else run.kind
    est.setdefault(mine, run.plan.get("estimated_robot_seconds"))
    order = [mine] + [m for m in by_mode if m != mine]
    L, B, row, top = 1.75, 0.95, 0.9, 0.75
    c = Canvas(11.0, B + row * len(order) + 0.2 + top)
    times = {m: step_times(by_mode[m], gait_seconds) for m in order}
    longest = max((float(s[-1] + d[-1]) for s, d in times.values() if len(d)), default=1.0)
    ax = c.panel(L, B, 11.0 - L - 0.3, row * len(order) + 0.2, (0.0, _upper(longest)),
                 (-0.55, len(order) - 0.45))
    first = next((st for st in run.plan["motion"] if st["primitive"] == "forward"), None)
    example = (f": F×{first['count']} = {first['count']} forward-creep calls"
               + (" (one cell)" if run.kind == "route" and first["count"] == run.plan.get("forward_multiplier") else "")
               if first else "")
    c.title("Motion plan: what the robot does, call by call, over time",
            f"each bar is one primitive called several times in a row{example}")
    labels = []
    for i, m in enumerate(order):
        start, dur = times[m]
        total = est.get(m) or float(dur.sum())
        who = "this plan" if m == mine else ("the authors' way" if m == "paper" else "alternative")
        name = f"{m} mode" if run.kind == "route" else f"{m} run"
        labels.append(f"{name}\n({who})\n{duration(total)}")
    ax.frame(xlabel="robot time (s), from the gait timings in the robot profile", grid="x",
             yticks=list(range(len(order) - 1, -1, -1)), yticklabels=labels)
    for i, m in enumerate(order):
        start, dur = times[m]
        _timeline_row(ax, len(order) - 1 - i, [s["primitive"] for s in by_mode[m]], start, dur,
                      [s["count"] for s in by_mode[m]])
    _prim_legend(c, {s["primitive"] for st in by_mode.values() for s in st}, gait_seconds, 0.02)
    return c


# ------------------------------------------------------------------------------------------------ firmware

def _step_log(summary: dict) -> tuple[list[float], list[str], float | None]:
    """Start times (s) and primitives of the firmware's `step i/n <prim> x<count>` lines, and `done`'s time."""
    t, prims, done = [], [], None
    for ln in summary.get("lines", []):
        words = str(ln.get("text", "")).split()
        if len(words) >= 3 and words[0] == "step":
            t.append(float(ln["t_ms"]) / 1000.0)
            prims.append(words[2])
        elif words[:1] == ["done"]:
            done = float(ln["t_ms"]) / 1000.0
    return t, prims, done


def firmware(run: RunFolder) -> Canvas:
    """Flash and SRAM bars (firmware build) and, after `firmware sim`, the simavr step log against the plan."""
    size, sim = run.firmware_size, run.sim_summary
    W, B, H, top = 11.0, 1.2, 2.0, 0.8
    c = Canvas(W, B + H + top)
    c.title("Firmware: the UNO program built with this plan" + (", and that program run in simavr" if sim else ""),
            "gridwalk firmware build RUN_DIR" + (" ; gridwalk firmware sim RUN_DIR" if sim else ""))
    x = 1.15
    if size:
        ax = c.panel(x, B, 2.4 if sim else W - x - 2.5, H, (0, 100), (-0.5, 1.5))
        used = [size["flash_bytes"], size["sram_static_bytes"]]
        cap = [size["flash_usable"], size["sram"]]
        pct = [100.0 * u / cap_ for u, cap_ in zip(used, cap)]
        ax.frame(xlabel="% of the ATmega328P", xticks=[0, 50, 100], yticks=[1, 0],
                 yticklabels=["flash\n(program)", "SRAM\n(static)"])
        for y, u, cap_, q, colour in zip([1, 0], used, cap, pct, [BLUE, GREEN]):
            ax.rect(0, y - 0.275, 100, y + 0.275, LIGHT)
            ax.rect(0, y - 0.275, min(q, 100.0), y + 0.275, colour)
            ax.text(min(q, 100) + 3, y, f"{u:,} of {cap_:,} B\n({q:.1f} %)", size=9, anchor="lm")
        ax.title("size")
        x += 2.4 + 1.5
    if sim:
        t, prims, done = _step_log(sim)
        end = done if done is not None else float(sim.get("sim_ms", 0.0)) / 1000.0
        p_start, p_dur = step_times(run.plan["motion"], run.plan.get("gait_seconds", {}))
        sim_total = (end - t[0]) if t else 0.0
        ax = c.panel(x, B, W - x - 0.3, H, (0.0, _upper(max(sim_total, float(p_dur.sum())))), (-0.55, 1.55))
        ax.frame(xlabel="robot time (s) from the first step", grid="x", yticks=[1, 0],
                 yticklabels=[f"simavr log\n{sim_total:.1f} s", f"plan\n{float(p_dur.sum()):.1f} s"])
        if t:
            start = np.array(t) - t[0]
            _timeline_row(ax, 1, prims, start, np.diff(np.concatenate([t, [end]])))
        _timeline_row(ax, 0, [s["primitive"] for s in run.plan["motion"]], p_start, p_dur)
        chk = run.sim_check or {}
        verdict = f"ended with '{sim.get('end')}'"
        if "poses" in chk:
            verdict += (f"; {chk['poses']:,} of {chk['expected_poses']:,} servo poses, at most "
                        f"{chk.get('max_count_diff')} PWM counts off the plan")
        ax.title(f"step log of the ELF in simavr against the plan\n{verdict}", size=9.5)
        _prim_legend(c, set(prims) | {s["primitive"] for s in run.plan["motion"]}, {}, 0.02)
    return c


# ------------------------------------------------------------------------------------------------ twin

def _stat(v, key):
    """(mean, std) of a per-call figure in either of twin.json's forms: {"forward_mm": m, "forward_mm_std": s}
    (the nominal run) or {"dx_mm": {"mean": m, "std": s}} (over the trials)."""
    alias = {"forward_mm": "dx_mm", "lateral_mm": "dy_mm", "yaw_deg": "yaw_deg"}[key]
    if isinstance(v.get(alias), dict):
        return float(v[alias]["mean"]), float(v[alias]["std"])
    return float(v.get(key, 0.0)), float(v.get(f"{key}_std", 0.0))


def _bars(ax, xs, heights, colours, width, err_lo=None, err_hi=None, edges=None) -> None:
    """Bars from 0 with optional error whiskers (lengths below and above each bar's top)."""
    for i, (x, h, col) in enumerate(zip(xs, heights, colours)):
        ax.rect(x - width / 2, 0.0, x + width / 2, h, col, edges[i] if edges else None, 1.5)
    if err_lo is not None:
        cap = width * 0.15
        for x, h, a, b in zip(xs, heights, err_lo, err_hi):
            ax.line([x, x], [h - a, h + b], BLACK, 1.2)
            for yv in (h - a, h + b):
                ax.line([x - cap, x + cap], [yv, yv], BLACK, 1.2)


def _ellipse(ax, centre, width, height, angle_deg, colour, width_pt) -> None:
    th = np.linspace(0, 2 * np.pi, 121)
    a = math.radians(angle_deg)
    ex, ey = width / 2 * np.cos(th), height / 2 * np.sin(th)
    ax.line(centre[0] + ex * math.cos(a) - ey * math.sin(a), centre[1] + ex * math.sin(a) + ey * math.cos(a),
            colour, width_pt)


def twin(run: RunFolder) -> Canvas | None:
    """The MuJoCo twin (twin/twin.json of `gridwalk twin`): where the walk ends around the goal cell (every
    randomised trial, or the one nominal run) and what one gait call does, mean ± std."""
    tw = run.twin or {}
    trials = tw.get("trials") if isinstance(tw.get("trials"), dict) else None
    goal = tw.get("goal_xy_mm")
    if trials and trials.get("end_points_cm"):
        ends = np.asarray(trials["end_points_cm"], dtype=float).reshape(-1, 2)
        reached = np.asarray(trials.get("reached") or [True] * len(ends), dtype=bool)[: len(ends)]
    elif tw.get("end_xy_mm") and goal:
        ends = (np.asarray(tw["end_xy_mm"], dtype=float)[:2] - np.asarray(goal, dtype=float)[:2]).reshape(1, 2) / 10
        reached = np.array([bool(tw.get("reached_goal"))])
    else:
        ends, reached = np.empty((0, 2)), np.empty(0, dtype=bool)
    per_call = {**(tw.get("per_call") or {}), **((trials or {}).get("per_call") or {})}  # trials' when they have it
    if not len(ends) and not per_call:
        return None
    W, B, H, top = 11.8, 0.75, 3.6, 1.15
    c = Canvas(W, B + H + top)
    n = f"{trials['n']} randomised trials (seed {trials.get('seed')})" if trials else "the nominal run"
    c.title("Digital twin: the plan walked in MuJoCo before the robot walks it",
            f"{n}, {tw.get('driver', 'python')} driver; gridwalk twin RUN_DIR")
    x = 1.05
    if len(ends):
        half = float(tw.get("cell_cm", 45.5)) / 2
        lim = max(half * 1.6, float(np.abs(ends).max()) * 1.15)
        ax = c.panel(x, B, H, H, (-lim, lim), (-lim, lim))
        ax.rect(-half, -half, half, half, FREE)
        sq = [-half, half, half, -half, -half]
        ax.line(sq, [-half, -half, half, half, -half], BLACK, 1.0, dash=True)
        ticks = nice_ticks(-lim, lim, most=7)
        ax.frame(xlabel="x from the goal centre (cm), along the columns",
                 ylabel="y from the goal centre (cm),\ntowards the top row", xticks=ticks, yticks=ticks, grid="xy")
        legend = [("patch", FREE, "the goal cell (dashed)")]
        ell = (trials or {}).get("end_point")
        if ell and goal:
            cx, cy = (np.asarray(ell["mean_mm"], dtype=float) - np.asarray(goal, dtype=float)[:2]) / 10
            a, b = (2 * float(v) / 10 for v in ell["semi_axes_mm"])
            _ellipse(ax, (cx, cy), a, b, float(ell["angle_deg"]), BLUE, 1.8)
        for (ex, ey), ok in zip(ends, reached):
            ax.marker(ex, ey, "o" if ok else "x", 5.5 if ok else 6.5, GREEN if ok else VERMILION, GREEN, 0.0)
        ax.marker(0, 0, "*", 11, YELLOW, BLACK, 0.8)
        outcomes = (trials or {}).get("outcomes") or ({str(tw.get("outcome")): 1} if not trials else {})
        why = {k: v for k, v in outcomes.items() if k != "reached_goal" and v}
        missed = int((~reached).sum())
        legend += [("o", GREEN, f"reached the goal cell ({int(reached.sum())})", GREEN),
                   ("x", VERMILION, f"missed ({missed}" + (": " + ", ".join(
                       f"{k.replace('_', ' ')} {v}" for k, v in why.items()) if why and missed else "") + ")")]
        if ell and goal:
            legend.append(("line", BLUE, "90 % of end points"))
        legend.append(("*", YELLOW, "goal centre"))
        rate = (trials or {}).get("success_rate")
        ax.title("where the walk ends, around the goal" +
                 (f"\n{100 * float(rate):.0f} % of the trials reach the goal cell" if rate is not None
                  else f"\noutcome: {tw.get('outcome', '?').replace('_', ' ')}"))
        c.legend(x + H + 0.15, B + H, legend, size=8.5)
        x += H + 3.0
    if per_call:
        names = [p for p in PRIM_COLOUR if p in per_call]
        w = (W - x - 0.3 - 1.0) / 2
        for i, (k, label) in enumerate((("forward_mm", "forward per call (mm)"),
                                        ("yaw_deg", "yaw per call (°, + left)"))):
            stats = [_stat(per_call[p], k) for p in names]
            mean = np.array([m for m, _ in stats])
            std = np.array([s for _, s in stats])
            lo = min(0.0, float((mean - std).min()) if len(mean) else 0.0)
            hi = max(0.0, float((mean + std).max()) if len(mean) else 1.0)
            lo, hi = _margin(lo, hi)
            ax = c.panel(x + i * (w + 1.0), B, w, H, (-0.6, len(names) - 0.4), (lo, hi))
            ax.frame(ylabel=label, xticks=range(len(names)), grid="y", ticklabel_size=8.5,
                     xticklabels=[p.replace("turn_", "turn\n") for p in names])
            _bars(ax, range(len(names)), mean, [PRIM_COLOUR[p] for p in names], 0.8, std, std)
            ax.line([-0.6, len(names) - 0.4], [0, 0], BLACK, 0.8)
            if i == 0:
                ax.title("one gait call, mean ± std")
    return c


# ------------------------------------------------------------------------------------------------ trials

def _success_chart(c: Canvas, box, series, xs_all, level: float = 0.95) -> "object":
    """Share of trials reaching the goal per forward multiplier: one bar per series side by side, whiskers of
    the exact interval and "reached/trials" above each bar. series: (label, colour, rows[, edges]) with rows
    {multiplier: (rate, lo, hi, reached, trials)}; edges {multiplier: colour} outlines chosen bars."""
    n = len(series)
    # Side-by-side bars are narrow: their "reached/trials" labels alternate between two heights so they never touch.
    ax = c.panel(*box, (min(xs_all) - 0.7, max(xs_all) + 0.7), (0.0, 1.15 if n == 1 else 1.24))
    ax.frame(xlabel="forward multiplier (forward-creep calls per cell)", ylabel="share of trials reaching the goal",
             xticks=xs_all, yticks=[0, 0.2, 0.4, 0.6, 0.8, 1.0], grid="y")
    w = 0.65 if n == 1 else 0.8 / n
    for i, (label, colour, rows, *edges) in enumerate(series):
        edge = edges[0] if edges else {}
        ms = sorted(rows)
        xs = [m + (i - (n - 1) / 2) * w for m in ms]
        rate = np.array([rows[m][0] for m in ms])
        lo = np.array([rows[m][1] for m in ms])
        hi = np.array([rows[m][2] for m in ms])
        cols = [colour(m) if callable(colour) else colour for m in ms]
        _bars(ax, xs, rate, cols, w, rate - lo, hi - rate, edges=[edge.get(m) for m in ms])
        for x, m in zip(xs, ms):
            ax.text(x, 1.04 + 0.08 * (i % 2), f"{rows[m][3]}/{rows[m][4]}", size=8.5 if n == 1 else 7.5, anchor="md")
    return ax


def trials(run: RunFolder) -> Canvas:
    """Real trials in the paper's form (Fig. 6): success per forward multiplier with exact 95 % intervals, the
    distance model's prediction and the recommended multiplier (gridwalk.calibrate.trials.summarise)."""
    s = run.trials_summary
    W, B, H, top = 10.0, 0.75, 3.3, 1.05
    c = Canvas(W, B + H + top)
    c.title("Trials on the floor: how often each forward multiplier reached the goal (the paper's Fig. 6)",
            f"bars: share of trials that reached the goal; whiskers: exact {100 * s['level']:.0f} % binomial "
            f"interval; {s['cell_cm']:g} cm cells")
    rows = {r["multiplier"]: (r["rate"], r["interval"][0], r["interval"][1], r["reached"], r["trials"])
            for r in s["multipliers"]}
    best = s["recommended"]
    d = s.get("distance_model")
    xs = sorted(int(k) for k in d["success"]) if d else []
    ax = _success_chart(c, (0.85, B, W - 0.85 - 2.6, H),
                        [("observed", lambda m: GREEN if m == best else SKY, rows, {best: BLACK})],
                        sorted(set(rows) | set(xs)))
    legend = [("patch", SKY, "observed share reached"), ("line", BLACK, f"{100 * s['level']:.0f} % interval")]
    if d:
        ys = [d["success"][str(k)] for k in xs]
        ax.line(xs, ys, VERMILION, 1.8)
        for xv, yv in zip(xs, ys):
            ax.marker(xv, yv, "o", 6, VERMILION, VERMILION, 0.0)
        legend.append(("o", VERMILION, "distance model:", VERMILION))
        legend.append(("none", "#ffffff", "  P(error < half a cell)"))
    below = c.legend(W - 2.5, B + H, legend, size=8.5)
    c.text(W - 2.5, below - 0.2, f"recommended: {best}\n(the highest lower\nend of its interval)", size=9)
    return c


# ------------------------------------------------------------------------------------------------ calibration

def fig6_prediction(pred: dict) -> Canvas:
    """The paper's Fig. 6 as `gridwalk calibrate twin` predicts it (gridwalk.calibrate.fig6.predict): per
    multiplier, the share of simulated runs reaching the goal by each model, beside the paper's result."""
    from gridwalk.calibrate.trials import clopper_pearson

    W, B, H, top = 10.0, 0.75, 3.3, 1.05
    c = Canvas(W, B + H + top)
    who = ("runs of the calibrated robot, put down by hand each time" if pred.get("vary") == "start"
           else "randomised robots built from the same parts")
    c.title("Fig. 6 predicted by the fitted twin: how often each forward multiplier reaches the goal",
            f"{pred['trials']} {who}; {pred.get('mode', 'paper')} motion on the paper's route, "
            f"{float(pred.get('cell_mm', 455)) / 10:g} cm cells\nbars: share of runs reaching the goal; "
            "whiskers: exact 95 % binomial interval")
    labels = {"twin": ("twin as fitted", BLUE), "measured": ("measured per-call figures,\nthe twin's spread", ORANGE)}
    series = []
    for model, (label, colour) in labels.items():
        rows = {r["multiplier"]: (r[model]["rate"], *r[model]["interval"], r[model]["reached"], r[model]["trials"])
                for r in pred["multipliers"] if model in r}
        if rows:
            series.append((label, colour, rows))
    lo9, hi9 = clopper_pearson(5, 5)
    series.append(("the paper: 9 reached in 5 of 5\nruns (the others: fewer)", GREEN, {9: (1.0, lo9, hi9, 5, 5)}))
    ms = sorted({r["multiplier"] for r in pred["multipliers"]} | {9})
    _success_chart(c, (0.85, B, W - 0.85 - 2.6, H), series, ms)
    c.legend(W - 2.5, B + H, [("patch", col, label) for label, col, _ in series], size=8.5, row_in=0.42)
    return c


FIT_LABELS = {"forward_mm": ("forward", "mm per call"), "lateral_mm": ("sideways drift", "mm per call"),
              "left_deg": ("turn left", "° per call"), "right_deg": ("turn right", "° per call")}


def calibration_fit(fit: dict) -> Canvas:
    """What `gridwalk calibrate twin` fitted (its fit.json): each per-call figure measured on the floor (with
    its tolerance) beside the fitted twin's, one panel per unit."""
    figs = {k: v for k, v in (fit.get("figures") or {}).items() if k in FIT_LABELS}
    W, B, H, top = 10.0, 0.95, 2.8, 1.05
    c = Canvas(W, B + H + top)
    params = fit.get("parameters") or {}
    c.title("Calibration: the per-call figures measured on the floor, and the twin fitted to them",
            "fitted: " + (", ".join(f"{n} {float(p['was']):.3g} → {float(p['value']):.3g}" for n, p in params.items())
                          or "nothing") + f"; {fit.get('evaluations', '?')} twin evaluations")
    units = [("mm per call", [k for k in figs if FIT_LABELS[k][1] == "mm per call"]),
             ("° per call", [k for k in figs if FIT_LABELS[k][1] == "° per call"])]
    units = [(u, ks) for u, ks in units if ks]
    x, gap = 0.95, 1.1
    w = (W - x - 2.4 - gap * (len(units) - 1)) / max(1, len(units))
    for u, ks in units:
        meas = np.array([float(figs[k]["measured"]) for k in ks])
        tol = np.array([float(figs[k].get("tolerance") or 0.0) for k in ks])
        twin_v = np.array([float(figs[k]["twin"]) for k in ks])
        lo = min(0.0, float(min((meas - tol).min(), twin_v.min())))
        hi = max(0.0, float(max((meas + tol).max(), twin_v.max())))
        ax = c.panel(x, B, w, H, (-0.6, len(ks) - 0.4), _margin(lo, hi, 0.08))
        ax.frame(ylabel=u, xticks=range(len(ks)), grid="y",
                 xticklabels=[FIT_LABELS[k][0] + ("" if figs[k].get("reached", True) else "\n(not reached)")
                              for k in ks])
        idx = np.arange(len(ks), dtype=float)
        _bars(ax, idx - 0.2, meas, [ORANGE] * len(ks), 0.38, tol, tol)
        _bars(ax, idx + 0.2, twin_v, [BLUE] * len(ks), 0.38)
        ax.line([-0.6, len(ks) - 0.4], [0, 0], BLACK, 0.8)
        x += w + gap
    c.legend(W - 2.25, B + H, [("patch", ORANGE, "measured on the floor"), ("line", BLACK, "± its tolerance"),
                               ("patch", BLUE, "the fitted twin")], size=8.5)
    return c
