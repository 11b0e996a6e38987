"""The report's figures, one function per picture: RunFolder -> matplotlib Figure (Agg, no pyplot state).

Colours are Okabe & Ito's colour-blind-safe set, heat maps use cividis. Nothing loops over cells: maps up to
1024 x 1024 draw as images, and the per-cell marks (policy arrows, coordinate labels) appear only on maps
small enough to read them.
"""

from __future__ import annotations

import numpy as np

from gridwalk.report.data import RunFolder

# Okabe & Ito (2008)
BLUE, ORANGE, GREEN, VERMILION, SKY, PURPLE, YELLOW, BLACK = (
    "#0072B2", "#E69F00", "#009E73", "#D55E00", "#56B4E9", "#CC79A7", "#F0E442", "#000000")
PRIM_COLOUR = {"forward": BLUE, "reverse": PURPLE, "turn_left": ORANGE, "turn_right": GREEN, "stand": "#999999"}
PRIM_SHORT = {"forward": "F", "reverse": "B", "turn_left": "L", "turn_right": "R", "stand": "S"}
HOLE, FREE = "#3a3a3a", "#f4f4f4"
DPI = 100
ARROW_MAX_SIDE = 32  # policy arrows up to 32 x 32 cells
LABEL_MAX_CELLS = 40  # a coordinate label on every route cell up to this route length
TEXT_MAX_STEPS = 40  # call counts written on the timeline bars up to this many plan steps
# Action ids 0 Left, 1 Down, 2 Right, 3 Up as (dx, dy) in Table I coordinates (y up)
ACTION_DXY = np.array([[-1, 0], [0, -1], [1, 0], [0, 1]], dtype=float)


def _mpl():
    import matplotlib

    matplotlib.use("Agg", force=True)
    matplotlib.rcParams.update({
        "font.size": 10, "axes.titlesize": 10.5, "axes.labelsize": 10, "legend.fontsize": 9,
        "axes.spines.top": False, "axes.spines.right": False, "figure.dpi": DPI, "savefig.dpi": DPI,
        "path.simplify": True, "agg.path.chunksize": 10000,
    })
    from matplotlib.figure import Figure

    return Figure


def _box(fig, left, bottom, width, height):
    """An axes placed in inches from the figure's lower left corner. Fixed layouts, not a layout engine:
    constrained layout draws every figure twice, and the report's figures have a known shape."""
    w, h = fig.get_size_inches()
    return fig.add_axes((left / w, bottom / h, width / w, height / h))


def _title(fig, text, sub=None):
    h = fig.get_size_inches()[1]
    fig.text(0.1 / fig.get_size_inches()[0], 1 - 0.12 / h, text, ha="left", va="top", fontsize=12.5,
             fontweight="bold")
    if sub:
        fig.text(0.1 / fig.get_size_inches()[0], 1 - 0.38 / h, sub, ha="left", va="top", fontsize=9.5,
                 color="#444444")


def _axtitle(ax, text, fontsize=10.5):
    """A title above the axes' top left corner. Placed as plain text: set_title would measure the tick labels
    of every axes to find its height, a fifth of a figure's drawing time."""
    ax.text(0.0, 1.0, text, transform=ax.transAxes, ha="left", va="bottom", fontsize=fontsize,
            linespacing=1.3, clip_on=False)


def save(fig, path) -> None:
    """PNG, with the pixel size the figure says (no tight crop: tests and pages rely on it)."""
    fig.savefig(path, format="png", dpi=DPI, pil_kwargs={"compress_level": 2})


# ------------------------------------------------------------------------------------------------ training

def _moving_average(x: np.ndarray, w: int) -> np.ndarray:
    """Trailing mean over up to w episodes (shorter at the start), by cumulative sums."""
    c = np.cumsum(np.concatenate([[0.0], x]))
    idx = np.arange(1, len(x) + 1)
    lo = np.maximum(0, idx - w)
    return (c[idx] - c[lo]) / (idx - lo)


def _thin(n: int, most: int = 3000) -> np.ndarray:
    return np.arange(0, n, max(1, n // most))


def training(run: RunFolder):
    Figure = _mpl()
    t = run.training
    learning = run.plan.get("learning", {})
    attempts_meta = learning.get("attempts", [])
    block = learning.get("episodes", "block") == "block"
    steps = learning.get("steps_per_episode", 1000)
    ids = np.unique(t["attempt"]).astype(int) if len(t["attempt"]) else np.array([1])
    n = len(ids)
    pw = 8.0 if n == 1 else max(3.2, min(5.0, 16.0 / n))  # panel width (in)
    L, R, gap, B, H, top = 1.15, 0.25, 0.55, 0.55, 1.9, 0.95
    fig = Figure(figsize=(L + n * pw + (n - 1) * gap + R, B + 2 * H + 0.35 + top))
    _title(fig, "Training: how the Q-learner improved, episode by episode",
           (f"one episode = a block of {steps} steps; in it the learner starts again at S after each hole, goal or "
            f"{learning.get('time_limit', 100)} steps" if block
            else "one episode = one try from S, ended by a hole, the goal or the step limit")
           + (f"; {n} attempts of --episodes auto, the last one is kept" if n > 1 else ""))
    for j, k in enumerate(ids):
        sel = t["attempt"] == k
        ep, ret, eps, ok = t["episode"][sel], t["return"][sel], t["epsilon"][sel], t["success"][sel]
        w = max(5, len(ep) // 25)
        x0 = L + j * (pw + gap)
        bottom = _box(fig, x0, B, pw, H)
        top_ax = _box(fig, x0, B + H + 0.35, pw, H)
        top_ax.sharex(bottom)
        top_ax.tick_params(labelbottom=False)
        th = _thin(len(ep))
        top_ax.plot(ep[th], ret[th], color=SKY, lw=0.8, label="each episode")
        top_ax.plot(ep, _moving_average(ret, w), color=BLUE, lw=2.2, label=f"mean of the last {w}")
        top_ax.set_ylim(0, max(1.0, float(ret.max()) * 1.05) if len(ret) else 1.0)
        if not ok.any():
            top_ax.text(0.5, 0.55, "no episode reached the goal:\nwithout a reward to follow, the learner only wanders",
                        transform=top_ax.transAxes, ha="center", va="center", fontsize=9, color="#444444")
        meta = attempts_meta[k - 1] if 0 < k <= len(attempts_meta) else {}
        verdict = "greedy route shortest and safe ✓" if meta.get("ok", True) else "route not shortest: retried"
        _axtitle(top_ax, f"attempt {k}: {len(ep)} episodes, {meta.get('init', '?')} start — {verdict}",
                 fontsize=10 if n == 1 else 8.5)
        bottom.plot(ep, _moving_average(ok, w), color=GREEN, lw=2.2, label=f"success: episodes reaching G (last {w})")
        bottom.plot(ep, eps, color=VERMILION, lw=1.8, ls="--", label="epsilon = chance of a random move")
        bottom.set_ylim(-0.03, 1.05)
        bottom.set_xlabel("episode")
        if j == 0:
            top_ax.set_ylabel("goals reached\nper episode" if block else "return per episode\n(1 = goal)")
            bottom.set_ylabel("fraction (0 to 1)")
            top_ax.legend(loc="lower right" if block else "upper left", frameon=False)
            bottom.legend(loc="center right", frameon=False)
        for ax in (top_ax, bottom):
            ax.grid(alpha=0.3)
    return fig


# ------------------------------------------------------------------------------------------------ the grid

def _letters(run: RunFolder) -> np.ndarray:
    rows = run.rows
    return np.frombuffer("".join(rows).encode("ascii"), dtype=np.uint8).reshape(len(rows), len(rows[0]))


def _extent(shape):
    n_rows, n_cols = shape
    # Data coordinates are the paper's Table I coordinates: x = column, y = row counted from the bottom.
    return (-0.5, n_cols - 0.5, -0.5, n_rows - 0.5)


def _map_axes(ax, shape):
    n_rows, n_cols = shape
    ax.set_xlim(-0.5, n_cols - 0.5)
    ax.set_ylim(-0.5, n_rows - 0.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x = column")
    ax.set_ylabel("y = row from the bottom")
    from matplotlib.ticker import MaxNLocator

    for axis in (ax.xaxis, ax.yaxis):
        axis.set_major_locator(MaxNLocator(nbins=10, integer=True))
    if max(n_rows, n_cols) <= 32:  # cell borders, as two line collections (minor ticks cost 2 ms each)
        ax.vlines(np.arange(0.5, n_cols - 1, 1.0), -0.5, n_rows - 0.5, colors="white", lw=1.2, zorder=3.5)
        ax.hlines(np.arange(0.5, n_rows - 1, 1.0), -0.5, n_cols - 0.5, colors="white", lw=1.2, zorder=3.5)
    for s in ("top", "right"):
        ax.spines[s].set_visible(True)


def _xy(cells, n_rows) -> np.ndarray:
    c = np.asarray(cells, dtype=float).reshape(-1, 2)
    return np.column_stack([c[:, 1], n_rows - 1 - c[:, 0]])


def _start_goal(ax, run: RunFolder, big: int):
    """S and G written in their cells on small maps; a circle and a star on large ones."""
    n_rows = run.shape[0]
    (sx, sy), (gx, gy) = _xy([run.plan["start"], run.plan["goal"]], n_rows)
    if big <= 16:
        fs = 15 if big <= 6 else 10
        for x, y, ch in ((sx, sy, "S"), (gx, gy, "G")):
            ax.text(x - 0.42, y + 0.42, ch, ha="left", va="top", fontsize=fs, fontweight="bold", color=BLACK,
                    zorder=9, bbox=dict(boxstyle="square,pad=0.12", fc="white", ec="none", alpha=0.85))
        return
    size = max(30.0, min(200.0, 3000.0 / big))
    ax.scatter([sx], [sy], s=size, marker="o", facecolor="white", edgecolor=BLACK, lw=1.5, zorder=9, clip_on=False)
    ax.scatter([gx], [gy], s=size * 1.8, marker="*", facecolor=YELLOW, edgecolor=BLACK, lw=1.0, zorder=9,
               clip_on=False)


def _turn_points(run: RunFolder):
    """(x, y, label) of every turn of the plan, at the cell where the robot turns."""
    n_rows = run.shape[0]
    xy = _xy(run.plan["cells"], n_rows)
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


def grid(run: RunFolder):
    """Two panels: what was learned (V = max Q, greedy arrows) and what the robot will do (route, turns)."""
    Figure = _mpl()
    import matplotlib
    from matplotlib.colors import ListedColormap

    n_rows, n_cols = run.shape
    letters = _letters(run)
    hole = letters == ord("H")
    big = max(n_rows, n_cols)
    side = 4.6  # inches of the longer map side
    pw, ph = side * n_cols / big, side * n_rows / big
    turns = _turn_points(run)
    numbered = len(turns) <= 9 and big <= 16
    L, gap, top = 0.75, 1.75, 1.0
    B = 1.2 + (0.17 * ((len(turns) + 1) // 2) if numbered else 0.0)
    fig = Figure(figsize=(L + 2 * side + gap + 0.3, B + side + top))
    y0 = B + (side - ph) / 2
    left = _box(fig, L + (side - pw) / 2, y0, pw, ph)
    right = _box(fig, L + side + gap + (side - pw) / 2, y0, pw, ph)
    _title(fig, "The grid: what the learner found, and the route the robot will walk",
           "coordinates as in the paper's Table I: x = column, y = row counted from the bottom row")
    ext = _extent(run.shape)
    cell_pt = 72.0 * side / big  # one cell in points

    # Left: the values and the greedy policy.
    if run.q is not None:
        q = run.q.reshape(n_rows, n_cols, 4)
        v = q.max(axis=2)
        terminal = hole | (letters == ord("G"))
        live = v[~terminal]
        lo, hi = (float(live.min()), float(live.max())) if live.size else (0.0, 1.0)
        # The goal and the holes end an episode, so their value is 0 by definition: they are not coloured.
        # V is about gamma ** (moves to the goal): on a large map a log scale keeps the far cells apart.
        log = lo > 0 and hi / lo > 50
        norm = None
        if log:
            from matplotlib.colors import LogNorm

            norm = LogNorm(vmin=lo, vmax=hi)
        cmap = matplotlib.colormaps["cividis"].with_extremes(bad="#ffffff")
        im = left.imshow(np.ma.masked_array(v, mask=terminal), cmap=cmap, extent=ext, origin="upper",
                         interpolation="nearest", norm=norm, vmin=None if log else lo,
                         vmax=None if log else (hi if hi > lo else lo + 1e-9))
        cax = _box(fig, L + side + 0.12, B + 0.25 * side, 0.15, 0.5 * side)
        cb = fig.colorbar(im, cax=cax)
        gamma = run.plan.get("learning", {}).get("gamma", 0.99)
        cb.set_label(f"value V = max Q: brighter = closer to the goal\n(discounted reward, γ = {gamma:g}"
                     + (", log scale)" if log else ")"), fontsize=9)
        if big <= ARROW_MAX_SIDE:
            best = q.argmax(axis=2)
            flat = np.ptp(q, axis=2) == 0  # nothing learned there: no arrow
            show = ~(hole | flat | (letters == ord("G")))
            rr, cc = np.nonzero(show)
            d = ACTION_DXY[best[rr, cc]] * 0.55
            left.quiver(cc - d[:, 0] / 2, n_rows - 1 - rr - d[:, 1] / 2, d[:, 0], d[:, 1], color="white",
                        edgecolor=BLACK, linewidth=0.5, angles="xy", scale_units="xy", scale=1.0,
                        width=0.07 * side / big / pw, headwidth=2.6, headlength=2.4, headaxislength=2.2,
                        zorder=4)
    left.imshow(np.ma.masked_array(np.ones(hole.shape), mask=~hole), cmap=ListedColormap([HOLE]), extent=ext,
                origin="upper", interpolation="nearest", zorder=3)
    _start_goal(left, run, big)
    _axtitle(left, "What was learned: the value of each cell" +
             ("\nand the greedy action (arrow); dark = obstacle H" if big <= ARROW_MAX_SIDE
              else "\n(dark = obstacle H)"))
    _map_axes(left, run.shape)

    # Right: the route the robot walks.
    right.imshow(np.where(hole, 1, 0), cmap=ListedColormap([FREE, HOLE]), extent=ext, origin="upper",
                 interpolation="nearest", vmin=0, vmax=1)
    xy = _xy(run.plan["cells"], n_rows)
    lw = max(2.0, min(4.0, 0.12 * cell_pt))
    right.plot(xy[:, 0], xy[:, 1], color=BLUE, lw=lw, zorder=4, solid_capstyle="round", clip_on=False,
               label=f"route: {len(xy) - 1} moves")  # not clipped: a route along the border stays visible
    if 1 < len(xy) <= 4 * LABEL_MAX_CELLS:
        mid = (xy[1:] + xy[:-1]) / 2
        d = (xy[1:] - xy[:-1]) * 0.3
        right.quiver(mid[:, 0] - d[:, 0] / 2, mid[:, 1] - d[:, 1] / 2, d[:, 0], d[:, 1], color=BLUE,
                     angles="xy", scale_units="xy", scale=1.0, width=0.02 * side / big / pw * 2,
                     headwidth=3.5, headlength=3.5, headaxislength=3.0, zorder=5)
    _start_goal(right, run, big)
    coords = run.plan["coords"]
    if len(coords) <= LABEL_MAX_CELLS and big <= 16:
        fs = 9 if big <= 6 else 7
        for (x, y) in coords:
            right.text(x + 0.45, y - 0.45, f"({x},{y})", ha="right", va="bottom", fontsize=fs, color=BLACK,
                       zorder=8)
    notes = []
    if turns:
        tx, ty = np.array([t[0] for t in turns]), np.array([t[1] for t in turns])
        right.scatter(tx, ty, s=(0.26 * cell_pt) ** 2 if big <= 32 else 14, marker="o", facecolor=ORANGE,
                      edgecolor=BLACK, lw=0.8, zorder=7, label=f"turns on the spot: {len(turns)}")
        if numbered:
            seen: dict[tuple, int] = {}
            for i, (x, y, label) in enumerate(turns, 1):
                k = seen.get((x, y), 0)
                seen[(x, y)] = k + 1
                right.text(x + 0.16 * k, y, str(i), ha="center", va="center", fontsize=8 if big > 6 else 10,
                           fontweight="bold", zorder=8)
                notes.append(f"{i}: {label} at ({x:.0f},{y:.0f})")
    heading = run.plan.get("heading", "Down")
    angle = {"Up": 0, "Left": 90, "Down": 180, "Right": 270}[heading]
    sx, sy = xy[0]
    right.scatter([sx], [sy], s=(0.3 * cell_pt) ** 2 if big <= 32 else 90, marker=(3, 0, angle),
                  color=VERMILION, edgecolor=BLACK, lw=0.6, zorder=8, label=f"the robot faces {heading} at the start")
    heading = run.plan.get("heading", "Down")
    mode = run.plan.get("motion_mode", "heading")
    what = "it turns where the route changes direction" if mode == "heading" else \
        "the authors' way: turn, walk, turn back"
    _axtitle(right, f"What the robot will do: the route, (x,y) per cell;\n{what}")
    # Legend and the list of turns below the right panel, in the figure's bottom margin.
    w_in, h_in = fig.get_size_inches()
    x_in = L + side + gap + (side - pw) / 2
    fig.legend(*right.get_legend_handles_labels(), loc="upper left", bbox_to_anchor=(x_in / w_in, (B - 0.5) / h_in),
               ncol=2, frameon=False, fontsize=8.5, borderaxespad=0.0, markerscale=0.5, handlelength=1.5,
               columnspacing=1.0)
    if notes:
        lines = ["   ".join(notes[i:i + 2]) for i in range(0, len(notes), 2)]
        fig.text(x_in / w_in, (B - 0.9) / h_in, "turns:  " + "\n            ".join(lines), ha="left", va="top",
                 fontsize=8.5)
    _map_axes(right, run.shape)
    return fig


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


def _timeline_row(ax, y, steps, start, dur, height=0.6, text=True):
    prims = np.array([s["primitive"] for s in steps])
    edge = "white" if len(steps) <= 200 else "none"  # white gaps between steps, unless they would hide the bars
    for p, colour in PRIM_COLOUR.items():
        sel = prims == p
        if sel.any():
            ax.broken_barh(list(zip(start[sel], dur[sel])), (y - height / 2, height), facecolors=colour,
                           edgecolor=edge, linewidth=0.8)
    if text and len(steps) <= TEXT_MAX_STEPS:
        total = float(start[-1] + dur[-1]) if len(dur) else 1.0
        for s, x0, w in zip(steps, start, dur):
            if w / total > 0.035:
                ax.text(x0 + w / 2, y, f"{PRIM_SHORT.get(s['primitive'], '?')}×{s['count']}", ha="center",
                        va="center", color="white", fontsize=8, fontweight="bold")


def _prim_legend(fig, used, gait_seconds, y_in):
    from matplotlib.patches import Patch

    handles = [Patch(color=PRIM_COLOUR[p], label=f"{PRIM_SHORT[p]} = {p.replace('_', ' ')}"
                     + (f" ({gait_seconds[p]:.1f} s per call)" if p in gait_seconds else ""))
               for p in PRIM_COLOUR if p in used]
    fig.legend(handles=handles, loc="lower left", bbox_to_anchor=(0.1 / fig.get_size_inches()[0],
               y_in / fig.get_size_inches()[1]), ncol=len(handles), frameon=False)


def plan(run: RunFolder):
    Figure = _mpl()
    gait_seconds = run.plan.get("gait_seconds", {})
    by_mode = mode_steps(run)
    est = dict(run.plan.get("estimated_robot_seconds_by_mode", {}))
    mine = run.plan.get("motion_mode", "heading") if run.kind == "route" else run.kind
    est.setdefault(mine, run.plan.get("estimated_robot_seconds"))
    order = [mine] + [m for m in by_mode if m != mine]
    L, B, row, top = 1.75, 0.95, 0.9, 0.75
    fig = Figure(figsize=(11.0, B + row * len(order) + 0.2 + top))
    ax = _box(fig, L, B, 11.0 - L - 0.3, row * len(order) + 0.2)
    first = next((st for st in run.plan["motion"] if st["primitive"] == "forward"), None)
    example = (f": F×{first['count']} = {first['count']} forward-creep calls"
               + (" (one cell)" if run.kind == "route" and first["count"] == run.plan.get("forward_multiplier") else "")
               if first else "")
    _title(fig, "Motion plan: what the robot does, call by call, over time",
           f"each bar is one primitive called several times in a row{example}")
    labels = []
    for i, m in enumerate(order):
        y = len(order) - 1 - i
        start, dur = step_times(by_mode[m], gait_seconds)
        _timeline_row(ax, y, by_mode[m], start, dur)
        total = est.get(m) or float(dur.sum())
        who = "this plan" if m == mine else ("the authors' way" if m == "paper" else "alternative")
        name = f"{m} mode" if run.kind == "route" else f"{m} run"
        labels.append(f"{name}\n({who})\n{duration(total)}")
    ax.set_yticks(range(len(order) - 1, -1, -1), labels)
    ax.set_ylim(-0.55, len(order) - 0.45)
    ax.set_xlim(0, None)
    ax.set_xlabel("robot time (s), from the gait timings in the robot profile")
    ax.grid(axis="x", alpha=0.3)
    _prim_legend(fig, {s["primitive"] for st in by_mode.values() for s in st}, gait_seconds, 0.02)
    return fig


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


def firmware(run: RunFolder):
    """Flash and SRAM bars (firmware build) and, after `firmware sim`, the simavr step log against the plan."""
    Figure = _mpl()
    size, sim = run.firmware_size, run.sim_summary
    W, B, H, top = 11.0, 1.2, 2.0, 0.8
    fig = Figure(figsize=(W, B + H + top))
    _title(fig, "Firmware: the UNO program built with this plan" + (", and that program run in simavr" if sim else ""),
           "gridwalk firmware build RUN_DIR" + (" ; gridwalk firmware sim RUN_DIR" if sim else ""))
    x = 1.15
    if size:
        ax = _box(fig, x, B, 2.4 if sim else W - x - 2.5, H)
        used = [size["flash_bytes"], size["sram_static_bytes"]]
        cap = [size["flash_usable"], size["sram"]]
        pct = [100.0 * u / c for u, c in zip(used, cap)]
        ax.barh([1, 0], [100, 100], color="#e6e6e6", height=0.55)
        ax.barh([1, 0], pct, color=[BLUE, GREEN], height=0.55)
        for y, u, c, q in zip([1, 0], used, cap, pct):
            ax.text(min(q, 100) + 3, y, f"{u:,} of {c:,} B\n({q:.1f} %)", va="center", fontsize=9)
        ax.set_yticks([1, 0], ["flash\n(program)", "SRAM\n(static)"])
        ax.set_xlim(0, 100)
        ax.set_xticks([0, 50, 100])
        ax.set_xlabel("% of the ATmega328P")
        _axtitle(ax, "size")
        x += 2.4 + 1.5
    if sim:
        ax = _box(fig, x, B, W - x - 0.3, H)
        t, prims, done = _step_log(sim)
        end = done if done is not None else float(sim.get("sim_ms", 0.0)) / 1000.0
        if t:
            start = np.array(t) - t[0]
            dur = np.diff(np.concatenate([t, [end]]))
            _timeline_row(ax, 1, [{"primitive": p, "count": 0} for p in prims], start, dur, text=False)
        p_start, p_dur = step_times(run.plan["motion"], run.plan.get("gait_seconds", {}))
        _timeline_row(ax, 0, run.plan["motion"], p_start, p_dur, text=False)
        sim_total = (end - t[0]) if t else 0.0
        ax.set_yticks([1, 0], [f"simavr log\n{sim_total:.1f} s", f"plan\n{float(p_dur.sum()):.1f} s"])
        ax.set_ylim(-0.55, 1.55)
        ax.set_xlim(0, None)
        ax.set_xlabel("robot time (s) from the first step")
        chk = run.sim_check or {}
        verdict = f"ended with '{sim.get('end')}'"
        if "poses" in chk:
            verdict += (f"; {chk['poses']:,} of {chk['expected_poses']:,} servo poses, at most "
                        f"{chk.get('max_count_diff')} PWM counts off the plan")
        _axtitle(ax, f"step log of the ELF in simavr against the plan\n{verdict}", fontsize=9.5)
        ax.grid(axis="x", alpha=0.3)
        _prim_legend(fig, {p for p in prims} | {s["primitive"] for s in run.plan["motion"]}, {}, 0.02)
    return fig


# ------------------------------------------------------------------------------------------------ twin

def _stat(v, key):
    """(mean, std) of a per-call figure in either of twin.json's forms: {"forward_mm": m, "forward_mm_std": s}
    (the nominal run) or {"dx_mm": {"mean": m, "std": s}} (over the trials)."""
    alias = {"forward_mm": "dx_mm", "lateral_mm": "dy_mm", "yaw_deg": "yaw_deg"}[key]
    if isinstance(v.get(alias), dict):
        return float(v[alias]["mean"]), float(v[alias]["std"])
    return float(v.get(key, 0.0)), float(v.get(f"{key}_std", 0.0))


def twin(run: RunFolder):
    """The MuJoCo twin (twin/twin.json of `gridwalk twin`): where the walk ends around the goal cell (every
    randomised trial, or the one nominal run) and what one gait call does, mean ± std."""
    Figure = _mpl()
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
    W, B, H, top = 11.0, 0.75, 3.6, 1.15
    fig = Figure(figsize=(W, B + H + top))
    n = f"{trials['n']} randomised trials (seed {trials.get('seed')})" if trials else "the nominal run"
    _title(fig, "Digital twin: the plan walked in MuJoCo before the robot walks it",
           f"{n}, {tw.get('driver', 'python')} driver; gridwalk twin RUN_DIR")
    x = 0.9
    if len(ends):
        ax = _box(fig, x, B, H, H)
        half = float(tw.get("cell_cm", 45.5)) / 2
        from matplotlib.patches import Ellipse, Rectangle

        ax.add_patch(Rectangle((-half, -half), 2 * half, 2 * half, fill=True, fc="#f4f4f4", ec=BLACK, ls="--",
                               lw=1.0, label="the goal cell"))
        ax.scatter(ends[reached, 0], ends[reached, 1], s=22, color=GREEN, zorder=4,
                   label=f"reached the goal cell ({int(reached.sum())})")
        ax.scatter(ends[~reached, 0], ends[~reached, 1], s=30, marker="x", color=VERMILION, zorder=4,
                   label=f"missed ({int((~reached).sum())})")
        ell = (trials or {}).get("end_point")
        if ell and goal:
            cx, cy = (np.asarray(ell["mean_mm"], dtype=float) - np.asarray(goal, dtype=float)[:2]) / 10
            a, b = (2 * float(v) / 10 for v in ell["semi_axes_mm"])
            ax.add_patch(Ellipse((cx, cy), a, b, angle=float(ell["angle_deg"]), fill=False, ec=BLUE, lw=1.8,
                                 zorder=5, label="90 % of end points"))
        ax.scatter([0], [0], s=120, marker="*", color=YELLOW, edgecolor=BLACK, zorder=6, label="goal centre")
        lim = max(half * 1.6, float(np.abs(ends).max()) * 1.15 if len(ends) else 0.0)
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_xlabel("x: along the columns (cm)")
        ax.set_ylabel("y: towards the top row (cm)")
        rate = (trials or {}).get("success_rate")
        _axtitle(ax, "where the walk ends, around the goal" +
                 (f"\n{100 * float(rate):.0f} % of the trials reach the goal cell" if rate is not None
                  else f"\noutcome: {tw.get('outcome', '?').replace('_', ' ')}"))
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, fontsize=8.5)
        x += H + 2.6
    if per_call:
        names = [p for p in PRIM_COLOUR if p in per_call]
        stats = {k: [_stat(per_call[p], k) for p in names] for k in ("forward_mm", "yaw_deg")}
        w = (W - x - 0.3 - 1.0) / 2
        for i, (k, label) in enumerate((("forward_mm", "forward per call (mm)"), ("yaw_deg", "yaw per call (°, + left)"))):
            ax = _box(fig, x + i * (w + 1.0), B, w, H)
            mean = [m for m, _ in stats[k]]
            std = [sd for _, sd in stats[k]]
            ax.bar(range(len(names)), mean, yerr=std, capsize=4, color=[PRIM_COLOUR[p] for p in names])
            ax.axhline(0, color=BLACK, lw=0.8)
            ax.set_xticks(range(len(names)), [p.replace("turn_", "turn ") for p in names], fontsize=8.5,
                          rotation=20)
            ax.set_ylabel(label)
            ax.grid(axis="y", alpha=0.3)
            if i == 0:
                _axtitle(ax, "one gait call, mean ± std")
    return fig


# ------------------------------------------------------------------------------------------------ trials

def trials(run: RunFolder):
    """Real trials in the paper's form (Fig. 6): success per forward multiplier with exact 95 % intervals, the
    distance model's prediction and the recommended multiplier (gridwalk.calibrate.trials.summarise)."""
    Figure = _mpl()
    s = run.trials_summary
    rows = s["multipliers"]
    W, B, H, top = 10.0, 0.75, 3.3, 1.05
    fig = Figure(figsize=(W, B + H + top))
    _title(fig, "Trials on the floor: how often each forward multiplier reached the goal (the paper's Fig. 6)",
           f"bars: share of trials that reached the goal; whiskers: exact {100 * s['level']:.0f} % binomial "
           f"interval; {s['cell_cm']:g} cm cells")
    ax = _box(fig, 0.85, B, W - 0.85 - 2.6, H)
    m = np.array([r["multiplier"] for r in rows])
    rate = np.array([r["rate"] for r in rows])
    lo = np.array([r["interval"][0] for r in rows])
    hi = np.array([r["interval"][1] for r in rows])
    best = s["recommended"]
    colours = [GREEN if x == best else SKY for x in m]
    ax.bar(m, rate, width=0.65, color=colours, edgecolor=[BLACK if x == best else "none" for x in m], lw=1.5,
           label="observed share reached")
    ax.errorbar(m, rate, yerr=[rate - lo, hi - rate], fmt="none", ecolor=BLACK, capsize=4, lw=1.2,
                label=f"{100 * s['level']:.0f} % interval")
    for x, r in zip(m, rows):
        ax.text(x, 1.04, f"{r['reached']}/{r['trials']}", ha="center", va="bottom", fontsize=8.5)
    d = s.get("distance_model")
    if d:
        xs = sorted(int(k) for k in d["success"])
        ax.plot(xs, [d["success"][str(k)] for k in xs], color=VERMILION, marker="o", lw=1.8,
                label="distance model:\nP(error < half a cell)")
        m_all = sorted(set(m.tolist()) | set(xs))
    else:
        m_all = m.tolist()
    ax.set_xticks(m_all)
    ax.set_ylim(0, 1.15)
    ax.set_xlabel("forward multiplier (forward-creep calls per cell)")
    ax.set_ylabel("share of trials reaching the goal")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, fontsize=8.5)
    ax.text(1.02, 0.35, f"recommended: {best}\n(the highest lower\nend of its interval)", transform=ax.transAxes,
            ha="left", va="top", fontsize=9, color=BLACK)
    return fig
