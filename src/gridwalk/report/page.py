"""report.html: one self-contained page (pictures as data: URIs, no script, nothing from the network).

Everything that comes from a run folder (map rows, config values, file and folder names, log lines) is
HTML-escaped: a run folder is user input.
"""

from __future__ import annotations

import base64
import html
import re

from gridwalk.report.data import RunFolder
from gridwalk.report.figures import PRIM_COLOUR, step_times

MAP_TABLE_MAX_SIDE = 32  # the map as a coloured table up to this side; larger maps are in the grid figure
CELL_CLASS = {"S": "s", "F": "f", "H": "h", "G": "g"}

CSS = """
:root { --ink:#1a1a1a; --muted:#555; --line:#d9d9d9; --blue:#0072B2; --bg:#fafafa; }
* { box-sizing: border-box; }
body { margin:0; font:15px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;
       color:var(--ink); background:#fff; }
main { max-width:1140px; margin:0 auto; padding:16px 18px 48px; }
h1 { font-size:1.6em; margin:0.2em 0 0.1em; } h2 { font-size:1.25em; margin:1.6em 0 0.4em;
     border-bottom:2px solid var(--line); padding-bottom:0.15em; }
p.sub { color:var(--muted); margin:0 0 1em; }
.cards { display:grid; grid-template-columns:repeat(auto-fill,minmax(170px,1fr)); gap:10px; margin:12px 0; }
.card { border:1px solid var(--line); border-radius:8px; padding:8px 12px; background:var(--bg); }
.card b { display:block; font-size:1.35em; } .card span { color:var(--muted); font-size:0.85em; }
figure { margin:14px 0 22px; } figure img { display:block; max-width:100%; height:auto;
         border:1px solid var(--line); border-radius:6px; background:#fff; }
figcaption { color:var(--muted); font-size:0.9em; margin-top:4px; }
.scroll { overflow-x:auto; max-width:100%; } .tall { max-height:420px; overflow-y:auto; }
table.data { border-collapse:collapse; font-size:0.92em; }
table.data th, table.data td { border:1px solid var(--line); padding:3px 9px; text-align:left; white-space:nowrap; }
table.data th { background:var(--bg); position:sticky; top:0; }
table.data td.num { text-align:right; font-variant-numeric:tabular-nums; }
table.map { border-collapse:collapse; margin:6px 0; } table.map td { width:2.1em; height:2.1em; text-align:center;
       font:bold 0.9em ui-monospace,monospace; border:2px solid #fff; }
table.map td.f { background:#eef3f7; color:#7a8a99; } table.map td.h { background:#3a3a3a; color:#fff; }
table.map td.s { background:#56B4E9; } table.map td.g { background:#F0E442; } table.map td.r { outline:3px solid #0072B2;
       outline-offset:-3px; }
.legend span { display:inline-block; margin-right:14px; font-size:0.9em; }
.sw { display:inline-block; width:0.9em; height:0.9em; vertical-align:-0.1em; margin-right:4px; border-radius:2px; }
code, pre { font-family:ui-monospace,"DejaVu Sans Mono",monospace; font-size:0.9em; }
pre { background:var(--bg); border:1px solid var(--line); border-radius:6px; padding:8px 10px; overflow-x:auto; }
.note { color:var(--muted); }
@media (max-width:640px) { body { font-size:14px; } main { padding:10px 10px 40px; } h1 { font-size:1.3em; }
  table.map td { width:1.6em; height:1.6em; } }
"""


def esc(x) -> str:
    return html.escape(str(x), quote=True)


def prose(text: str) -> str:
    """Escaped text with `code` spans shown as code."""
    return re.sub(r"`([^`]+)`", r"<code>\1</code>", esc(text))


def _data_uri(png: bytes) -> str:
    return "data:image/png;base64," + base64.b64encode(png).decode("ascii")


def _table(header, rows, num=(), cls="data", id_=None) -> str:
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    body = "\n".join("<tr>" + "".join(f"<td class=num>{esc(v)}</td>" if i in num else f"<td>{esc(v)}</td>"
                                      for i, v in enumerate(r)) + "</tr>" for r in rows)
    ident = f' id="{esc(id_)}"' if id_ else ""
    return f'<table class="{cls}"{ident}><thead><tr>{head}</tr></thead>\n<tbody>\n{body}\n</tbody></table>'


def _card(value, label) -> str:
    return f'<div class="card"><b>{esc(value)}</b><span>{esc(label)}</span></div>'


def _map_html(run: RunFolder) -> str:
    n_rows, n_cols = run.shape
    if max(n_rows, n_cols) > MAP_TABLE_MAX_SIDE:
        return (f'<p class="note">{n_rows} × {n_cols} cells: too many to list here; the grid figure below '
                f'shows the whole map.</p>')
    on_route = {tuple(c) for c in run.plan["cells"]}
    rows = []
    for r, line in enumerate(run.rows):
        cells = "".join(f'<td class="{CELL_CLASS.get(ch, "f")}{" r" if (r, c) in on_route else ""}">{esc(ch)}</td>'
                        for c, ch in enumerate(line))
        rows.append(f"<tr>{cells}</tr>")
    legend = ('<p class="legend"><span><i class="sw" style="background:#56B4E9"></i>S start</span>'
              '<span><i class="sw" style="background:#eef3f7"></i>F free floor</span>'
              '<span><i class="sw" style="background:#3a3a3a"></i>H obstacle</span>'
              '<span><i class="sw" style="background:#F0E442"></i>G goal</span>'
              '<span><i class="sw" style="outline:3px solid #0072B2;outline-offset:-3px"></i>on the route</span></p>')
    text = "\n".join(run.rows)
    return (f'<div class="scroll"><table class="map" aria-label="the map">{"".join(rows)}</table></div>{legend}'
            f"<details><summary>map text</summary><pre>{esc(text)}</pre></details>")


def _route_table(run: RunFolder) -> str:
    plan = run.plan
    cells, coords = plan["cells"], plan["coords"]
    rows = []
    for i, a in enumerate(plan["actions"]):
        fr, to = cells[i], cells[i + 1]
        rows.append((i + 1, a, f"[{fr[0]}, {fr[1]}] → [{to[0]}, {to[1]}]", f"({coords[i + 1][0]}, {coords[i + 1][1]})"))
    table = _table(("step", "action", "cell [row, col]", "Table I (x, y)"), rows, num=(0,), id_="route")
    tall = " tall" if len(rows) > 20 else ""
    x0, y0 = coords[0]
    return (f'<p>From the start [{cells[0][0]}, {cells[0][1]}] = Table I ({x0}, {y0}); row 0 is the map\'s first '
            f'line, Table I counts y from the bottom row.</p><div class="scroll{tall}">{table}</div>')


def _plan_table(run: RunFolder) -> str:
    steps = run.plan["motion"]
    start, dur = step_times(steps, run.plan.get("gait_seconds", {}))
    rows = []
    for i, (s, t0, d) in enumerate(zip(steps, start, dur)):
        swatch = PRIM_COLOUR.get(s["primitive"], "#999")
        rows.append((i + 1, s["primitive"], s["count"], s.get("why", ""), f"{t0:.1f}", f"{d:.1f}", swatch))
    head = "".join(f"<th>{h}</th>" for h in ("#", "primitive", "calls", "why", "starts at (s)", "lasts (s)"))
    body = "\n".join(
        f'<tr><td class=num>{i}</td><td><i class="sw" style="background:{sw}"></i>{esc(p)}</td>'
        f"<td class=num>{c}</td><td>{esc(w)}</td><td class=num>{a}</td><td class=num>{b}</td></tr>"
        for i, p, c, w, a, b, sw in rows)
    tall = " tall" if len(rows) > 20 else ""
    return (f'<div class="scroll{tall}"><table class="data" id="plan"><thead><tr>{head}</tr></thead>'
            f"<tbody>\n{body}\n</tbody></table></div>")


def _config_table(run: RunFolder) -> str:
    if not run.config:
        return '<p class="note">No config.toml in this run folder.</p>'
    rows = [(k, str(v).lower() if isinstance(v, bool) else v) for k, v in run.config.items()]  # as TOML says it
    return (f'<div class="scroll">{_table(("setting", "value"), rows)}</div>'
            f'<p class="note">The run folder\'s <code>config.toml</code>: <code>gridwalk run config.toml --out '
            f'DIR</code> reproduces this run.</p>')


def _learning(run: RunFolder) -> str:
    ln = run.plan.get("learning", {})
    attempts = ln.get("attempts", [])
    rows = [(i + 1, a.get("episodes"), a.get("init"), "shortest and safe" if a.get("ok") else a.get("problem"))
            for i, a in enumerate(attempts)]
    eps = ln.get("epsilon", {})
    exact = ln.get("exact") or {}
    facts = [
        f"alpha {ln.get('alpha')}, gamma {ln.get('gamma')}, epsilon {eps.get('min')} + "
        f"({eps.get('max')} − {eps.get('min')})·exp(−{eps.get('decay')}·episode)",
        (f"an episode is a block of {ln.get('steps_per_episode')} steps in which the learner starts again after "
         f"each hole, goal or {ln.get('time_limit')} steps (the authors' reading)" if ln.get("episodes") == "block"
         else f"an episode is one try from the start, at most {ln.get('steps_per_episode')} steps"),
        f"{ln.get('env_steps', 0):,} environment steps, {ln.get('successful_episodes', 0):,} episodes reached the goal",
    ]
    if exact:
        facts.append(f"against the exact optimum: V(start) = {exact['v_start']:.6f}, learned "
                     f"{exact['q_start_learned']:.6f}, largest error on the route {exact['max_abs_error_on_route']:.2e}")
    items = "".join(f"<li>{esc(f)}</li>" for f in facts)
    return (f"<ul>{items}</ul><div class=\"scroll\">"
            f"{_table(('attempt', 'episodes', 'start values', 'result'), rows, num=(0, 1))}</div>")


def _firmware(run: RunFolder) -> str:
    parts = []
    s = run.firmware_size
    if s:
        parts.append(f"<p>Flash {s['flash_bytes']:,} B of {s['flash_usable']:,} "
                     f"({100 * s['flash_bytes'] / s['flash_usable']:.1f} %), static SRAM "
                     f"{s['sram_static_bytes']:,} B of {s['sram']:,} "
                     f"({100 * s['sram_static_bytes'] / s['sram']:.1f} %).</p>")
    sim = run.sim_summary
    if sim:
        lines = "\n".join(f"{float(ln.get('t_ms', 0)) / 1000:9.3f} s  {ln.get('text', '')}" for ln in sim.get("lines", []))
        speed = sim.get("speed_vs_real_time")
        parts.append(f"<p>simavr ran the ELF until <b>{esc(sim.get('end'))}</b> after "
                     f"{float(sim.get('sim_ms', 0)) / 1000:.1f} s of robot time"
                     f"{f' ({float(speed):.1f}× real time)' if speed else ''}. Serial log:</p>"
                     f'<div class="tall scroll"><pre>{esc(lines)}</pre></div>')
    return "".join(parts)


def _faults_seen(faults) -> list[str]:
    """The faults a twin run flagged, with how often: twin.json's {name: {"count", "of", ...}} (sim.metrics.faults),
    or {name: count}; a fault counted 0 is not one."""
    out = []
    for name, v in (faults.items() if isinstance(faults, dict) else ()):
        n = v.get("count") if isinstance(v, dict) else v
        if isinstance(n, bool) or not isinstance(n, (int, float)) or not n > 0:
            continue
        of = v.get("of") if isinstance(v, dict) else None
        of = f" of {of:g}" if isinstance(of, (int, float)) and not isinstance(of, bool) else ""
        out.append(f"{str(name).replace('_', ' ')} ({n:g}{of})")
    return out


def _twin(run: RunFolder) -> str:
    tw = run.twin
    if not tw:
        return ""
    facts = [f"outcome of the nominal run: <b>{esc(str(tw.get('outcome', '?')).replace('_', ' '))}</b>"
             + (f", {float(tw['end_error_cm']):.1f} cm from the goal cell's centre" if tw.get("end_error_cm") is not None
                else "")]
    facts.append("structural faults: " + (esc(", ".join(_faults_seen(tw.get("faults")))) or "none"))
    trials = tw.get("trials") if isinstance(tw.get("trials"), dict) else None
    if trials:
        outcomes = ", ".join(f"{esc(k.replace('_', ' '))} {v}" for k, v in (trials.get("outcomes") or {}).items() if v)
        facts.append(f"{esc(trials.get('n'))} randomised trials: {100 * float(trials.get('success_rate', 0)):.0f} % "
                     f"reach the goal ({outcomes})")
    if tw.get("simulated_seconds") is not None and tw.get("wall_seconds") is not None:
        facts.append(f"{float(tw['simulated_seconds']):.0f} s simulated in {float(tw['wall_seconds']):.0f} s")
    return "<h2>Twin</h2><ul>" + "".join(f"<li>{f}</li>" for f in facts) + "</ul>"


def _next_steps(run: RunFolder) -> str:
    folder = esc(run.path)
    todo = []
    if run.firmware_size is None:
        todo.append(f"<code>gridwalk firmware build {folder}</code> builds the UNO firmware with this plan")
    if run.sim_summary is None:
        todo.append(f"<code>gridwalk firmware sim {folder}</code> runs that firmware in simavr")
    if run.twin is None:
        todo.append(f"<code>gridwalk twin {folder}</code> walks the plan in the MuJoCo twin")
    if run.kind == "calibration" and "fit" not in run.calibration:
        todo.append("after <code>gridwalk calibrate fit ... --out CALIBRATED.toml</code>, <code>gridwalk calibrate "
                    f"twin --profile CALIBRATED.toml --out FITTED.toml --report {folder}/calibration</code> fits "
                    "the twin to what you measured and predicts the paper's Fig. 6")
    if not todo:
        return ""
    items = "".join(f"<li>{t}, then <code>gridwalk report {folder}</code> adds it here</li>" for t in todo)
    return f"<h2>Next</h2><ul>{items}</ul>"


def _cards(run: RunFolder) -> list[str]:
    plan = run.plan
    est = plan.get("estimated_robot_seconds", 0.0)
    cards = []
    if run.kind == "route":
        n_rows, n_cols = run.shape
        mode = plan.get("motion_mode", "heading")
        attempts = plan.get("learning", {}).get("attempts", [])
        used = plan.get("episodes_used")
        cards += [
            _card(f"{n_rows} × {n_cols}", "map: rows × columns"),
            _card(f"{plan.get('route_length', len(plan['actions']))} moves",
                  f"route (shortest: {plan.get('shortest_length')})"),
            _card(f"{used:,}" if isinstance(used, int) else "?",
                  f"episodes used ({len(attempts)} attempt{'s' if len(attempts) != 1 else ''})"),
            _card(f"{est:.1f} s", f"robot time, {mode} mode ({est / 60:.1f} min)"),
        ]
        for m, v in plan.get("estimated_robot_seconds_by_mode", {}).items():
            if m != mode:
                cards.append(_card(f"{v:.1f} s", f"the same route in {m} mode"))
    else:
        cards += [_card(f"{len(plan['motion'])} steps", f"{run.kind} plan, no map route"),
                  _card(f"{est:.1f} s", f"robot time ({est / 60:.1f} min)")]
    if run.firmware_size:
        s = run.firmware_size
        cards.append(_card(f"{s['flash_bytes']:,} B",
                           f"firmware flash ({100 * s['flash_bytes'] / s['flash_usable']:.0f} % of the UNO)"))
    trials = (run.twin or {}).get("trials")
    if isinstance(trials, dict) and trials.get("success_rate") is not None:
        cards.append(_card(f"{100 * float(trials['success_rate']):.0f} %", "twin trials reaching the goal"))
    return cards


def _calibrated(plan: dict) -> str:
    """What a calibrated profile's measured per-call figures say about this plan (`gridwalk calibrate fit`)."""
    pc, end = plan.get("per_call"), plan.get("predicted_end_point_error")
    if not isinstance(pc, dict):
        return ('<p class="note">The robot profile is not calibrated: the plan uses its nominal calls. '
                '<code>gridwalk calibrate plan</code> and <code>calibrate fit</code> measure them on your floor.</p>')
    text = (f"<p>Calibrated profile: one forward call moves {float(pc['forward_mm']):.1f} mm, one turn "
            f"{float(pc['left_deg']):.2f}° left or {float(pc['right_deg']):.2f}° right; counts "
            f"{esc(plan.get('counts'))}, cells of {float(plan.get('cell_mm', 0)) / 10:g} cm.")
    if isinstance(end, dict):
        text += (f" Dead reckoning predicts the robot stops {float(end['cm']):.1f} cm from the goal cell's centre "
                 f"(heading off by {float(end['heading_deg']):.1f}°; worst cell on the way "
                 f"{float(end['worst_cell_cm']):.1f} cm).")
    return text + "</p>"


def _calibration(run: RunFolder) -> str:
    cal = run.plan.get("calibration") or {}
    items = "".join(f"<li>{esc(m)}</li>" for m in cal.get("measure", []))
    return (f"<h2>What to measure</h2><p>A calibration run walks no map: forward ×{esc(cal.get('forward_calls'))}, "
            f"a stand, turn left ×{esc(cal.get('turn_calls'))}, a stand, turn right ×{esc(cal.get('turn_calls'))}."
            f"</p><ol>{items}</ol>")


def _twin_fit(run: RunFolder) -> str:
    """The twin fitted to the calibration (calibration/fit.json of `gridwalk calibrate twin`)."""
    fit = run.calibration.get("fit")
    if not fit:
        return ""
    rows = "".join(
        f"<tr><td>{esc(n)}</td><td>{float(p['was']):.4g}</td><td>{float(p['value']):.4g}"
        + (f" ± {float(p['stderr']):.2g}" if isinstance(p.get("stderr"), (int, float)) else "")
        + f"</td><td>{esc(' .. '.join(f'{float(v):g}' for v in p.get('range', [])))}"
        + (" (at a bound)" if p.get("at_bound") else "") + "</td></tr>"
        for n, p in fit["parameters"].items())
    figs = "".join(
        f"<tr><td>{esc(k.replace('_', ' '))}</td><td>{float(v['measured']):.2f}"
        + (f" ± {float(v['tolerance']):.2g}" if isinstance(v.get("tolerance"), (int, float)) else "")
        + f"</td><td>{float(v['twin']):.2f}</td><td>{'yes' if v.get('reached', True) else '<b>no</b>'}</td></tr>"
        for k, v in fit["figures"].items())
    return ("<h2>Twin fitted to the calibration</h2>"
            '<div class="scroll"><table id="twin-fit"><tr><th>parameter</th><th>was</th><th>fitted</th>'
            f"<th>plausible range</th></tr>{rows}</table></div>"
            '<div class="scroll"><table id="fit-figures"><tr><th>per call</th><th>measured</th><th>fitted twin</th>'
            f"<th>within tolerance</th></tr>{figs}</table></div>")


def render(run: RunFolder, drawn, others) -> str:
    """drawn: (file, name, png bytes, caption) of the report's figures; others: (title, png bytes)."""
    plan = run.plan
    route = run.kind == "route"
    figs = "\n".join(
        f'<figure id="fig-{esc(name)}"><img src="{_data_uri(png)}" alt="{esc(name)} figure" '
        f'width="{_png_size(png)[0]}" height="{_png_size(png)[1]}"><figcaption>{prose(cap)}</figcaption></figure>'
        for _, name, png, cap in drawn)
    extra = "\n".join(
        f'<figure><img src="{_data_uri(png)}" alt="{esc(title)}"><figcaption>{esc(title)}</figcaption></figure>'
        for title, png in others)
    fw = _firmware(run)
    turns = plan.get("turn_calls_per_90") or {}
    if route:
        head = f"""<p class="sub">From the floor grid to the robot's plan. Route: <b>{esc(" ".join(plan["actions"]))}</b></p>"""
        top = f"<h2>The map</h2>\n{_map_html(run)}"
        middle = f"<h2>Route</h2>\n{_route_table(run)}"
        plan_intro = (f"<p>{len(plan['motion'])} steps in {esc(plan.get('motion_mode', 'heading'))} mode; forward "
                      f"multiplier {esc(plan.get('forward_multiplier'))} calls per cell, turn calls per 90°: "
                      f"{esc(turns.get('left'))} left, {esc(turns.get('right'))} right (from the robot profile).</p>"
                      + _calibrated(plan))
        learning = f"<h2>Learning</h2>\n{_learning(run)}"
    else:
        head = f'<p class="sub">A {esc(run.kind)} run: a plan without a map route.</p>'
        top, middle, learning = _calibration(run), "", ""
        plan_intro = f"<p>{len(plan['motion'])} steps.</p>"
    return f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; img-src data:; style-src 'unsafe-inline'">
<title>gridwalk report: {esc(run.path.name)}</title>
<style>{CSS}</style>
</head>
<body><main>
<h1>gridwalk run: {esc(run.path.name)}</h1>
{head}
<div class="cards">{"".join(_cards(run))}</div>
{top}
<h2>Figures</h2>
{figs}
{extra}
{middle}
<h2>Motion plan</h2>
{plan_intro}
{_plan_table(run)}
{learning}
{f"<h2>Firmware</h2>{fw}" if fw else ""}
{_twin(run)}
{_twin_fit(run)}
<h2>Config</h2>
{_config_table(run)}
{_next_steps(run)}
</main></body>
</html>
"""


def _png_size(png: bytes) -> tuple[int, int]:
    """Width and height from the PNG's IHDR chunk."""
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
