"""The twin fitted to the measured per-call figures (`gridwalk calibrate twin`).

What is fitted: the per-call figures the calibration run measured, as the twin gives them. The twin walks a
few calls of each gait from neutral on open floor (`gridwalk.sim.trials.simulate_calls`); its mean motion per
call (forward, left, yaw, in the heading frame at the call's start) is repeated as many times as the real run
had calls, and read the way the tape was: along and across the start heading.
    forward_mm  distance along the start heading / forward calls  (measured: forward_mm_per_call)
    lateral_mm  offset across it (+ left) / forward calls         (measured: lateral_mm_per_call)
    left_deg    yaw of the left turns / their calls               (measured: turn_left_deg_per_call)
    right_deg   yaw of the right turns (clockwise > 0) / calls    (measured: turn_right_deg_per_call)
A forward call that also yaws a little (the twin's does) thus shows as sideways drift, as on the floor.
Each residual is scaled by the half-width of the measured figure's range (what its reading allows), so a
residual within +-1 means "reached".

Which parameters: at most three `[twin]` "physical" values with a plausible range, chosen by a sensitivity
study (`sensitivity`: each parameter at both ends of its range, the others at their values) and an
identifiability rule (`choose`): greedily the parameter whose effect on the scaled figures is largest after
removing what the ones already chosen can do (Gram-Schmidt on the sensitivity columns), as long as that
remaining effect is at least one measurement range over the parameter's whole range. A parameter whose effect is
a multiple of another's (friction and servo gain both mostly scale the turn) is not identifiable from these
figures and is left at its value. The twin is left-right symmetric except through its servo mounting signs, so
a left/right turn difference is fitted only where a parameter with an asymmetric effect is identifiable (the
PCA9685 clock error is one); otherwise the difference stays as a residual, and the calibration's separate left
and right turn counts carry it (the plan never needs the twin for that).

The fit is `scipy.optimize.least_squares` (trust region reflective, bounds = the plausible ranges, finite
differences of 5 % of each range: contact makes the response piecewise smooth). A figure the twin cannot reach
inside the ranges is said so with the gap, dropped, and the rest refitted; no parameter ever leaves its range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gridwalk.errors import UserError

FIGURES = ("forward_mm", "lateral_mm", "left_deg", "right_deg")
MEASURED = {"forward_mm": "forward_mm_per_call", "lateral_mm": "lateral_mm_per_call",
            "left_deg": "turn_left_deg_per_call", "right_deg": "turn_right_deg_per_call"}
# Used when a measured figure states no range: reading resolution of a typical calibration run (10 calls,
# 0.5 cm and 2 deg).
DEFAULT_TOLERANCE = {"forward_mm": 0.5, "lateral_mm": 0.5, "left_deg": 0.2, "right_deg": 0.2}
MIN_EFFECT = 1.0  # scaled effect over the whole range below which a parameter is not identifiable
MAX_PARAMS = 3


@dataclass(frozen=True)
class Target:
    """The measured figures the twin is fitted to, and the tolerance (half-width of their range) of each."""

    values: dict[str, float]
    tolerance: dict[str, float]
    forward_calls: int = 10  # how many forward calls the measured run had (the drift grows with them)


def target_of(profile) -> Target:
    m = profile.measured
    if m is None:
        raise UserError(f"robot profile {profile.source or profile.name}: has no measured per-call figures; "
                        "calibrate it first (gridwalk calibrate fit ... --out P2, then calibrate twin --profile P2)")
    values = {"forward_mm": m.forward_mm_per_call, "lateral_mm": m.lateral_mm_per_call,
              "left_deg": m.turn_left_deg_per_call, "right_deg": m.turn_right_deg_per_call}
    tol = {}
    for fig, key in MEASURED.items():
        about = profile.about(f"calibration.{key}")
        if about is not None and about.range is not None and about.range[1] > about.range[0]:
            tol[fig] = (about.range[1] - about.range[0]) / 2.0
        else:
            tol[fig] = DEFAULT_TOLERANCE[fig]
    return Target(values, tol, m.forward_calls or 10)


GAIT_OF = {"forward_mm": "forward", "lateral_mm": "forward", "left_deg": "turn_left", "right_deg": "turn_right"}


def call_motions(profile, overrides: dict | None = None, calls: int = 3, zero_deg=None,
                 prims=("forward", "turn_left", "turn_right")) -> tuple[dict, bool]:
    """Mean motion of one call of each gait, {primitive: (forward mm, left mm, yaw deg)}, and whether it fell
    (gaits not in `prims` are not simulated: NaN)."""
    from gridwalk.sim.trials import simulate_calls

    out, fell = {p: (math.nan, math.nan, math.nan) for p in ("forward", "turn_left", "turn_right")}, False
    for prim in prims:
        r = simulate_calls(profile, prim, calls, overrides, zero_deg=zero_deg)
        fell = fell or r.fell
        out[prim] = ((float(np.mean(r.dx_mm)), float(np.mean(r.dy_mm)), float(np.mean(r.yaw_deg)))
                     if len(r.dx_mm) else (math.nan, math.nan, math.nan))
    out["stand"] = (0.0, 0.0, 0.0)
    return out, fell


def figures_of(moves: dict, forward_calls: int = 10) -> dict:
    """The calibration run's four figures from per-call motions (see the module's docstring)."""
    from gridwalk.motion import dead_reckon

    x, y, _ = dead_reckon([{"primitive": "forward", "count": forward_calls}], moves, "Right")[-1]
    return {"forward_mm": x / forward_calls, "lateral_mm": y / forward_calls,
            "left_deg": moves["turn_left"][2], "right_deg": -moves["turn_right"][2]}


def twin_figures(profile, overrides: dict | None = None, calls: int = 3, forward_calls: int = 10,
                 figures=FIGURES) -> dict:
    """The twin's figures with `[twin]` overrides (and "fell"); only the gaits `figures` need are simulated."""
    prims = tuple(dict.fromkeys(GAIT_OF[f] for f in figures))
    moves, fell = call_motions(profile, overrides, calls, prims=prims)
    return {**figures_of(moves, forward_calls), "fell": fell}


def fit_parameters(profile) -> dict[str, tuple[float, float]]:
    """The `[twin]` values a fit may move: "physical" ones with a plausible range (name -> range)."""
    from gridwalk.robot.twin import TWIN_FIELDS, ranges

    return {k: r for k, r in ranges(profile).items() if TWIN_FIELDS[k][0] == "physical" and r[1] > r[0]}


def sensitivity(profile, target: Target, names=None, calls: int = 3, progress=None) -> dict:
    """Each parameter at the low and high end of its range (the others at their values): the figures, and the
    scaled effect (figure at high - at low) / tolerance. Returns {"base": figures, "rows": [...]}."""
    params = fit_parameters(profile)
    names = list(params) if names is None else list(names)
    base = twin_figures(profile, None, calls, target.forward_calls)
    rows = []
    for i, name in enumerate(names):
        lo, hi = params[name]
        f_lo = twin_figures(profile, {name: lo}, calls, target.forward_calls)
        f_hi = twin_figures(profile, {name: hi}, calls, target.forward_calls)
        effect = {f: (f_hi[f] - f_lo[f]) / target.tolerance[f] for f in FIGURES}
        rows.append({"name": name, "range": [lo, hi], "value": getattr(profile.twin, name), "low": f_lo,
                     "high": f_hi, "effect": effect, "fell": f_lo["fell"] or f_hi["fell"]})
        if progress:
            progress(i + 1, len(names), name)
    return {"base": base, "rows": rows, "calls": calls}


def choose(sens: dict, figures=FIGURES, k: int = MAX_PARAMS, min_effect: float = MIN_EFFECT) -> list[dict]:
    """Greedy identifiable parameters: each pick has the largest effect left after projecting out the effects
    of the ones already picked; stops at k or when what is left is under `min_effect` measurement ranges.
    Parameters whose end points fell are not picked. Returns [{name, effect, remaining}]."""
    rows = [r for r in sens["rows"] if not r["fell"]]
    cols = {r["name"]: np.array([r["effect"][f] for f in figures], dtype=float) for r in rows}
    cols = {n: c for n, c in cols.items() if np.all(np.isfinite(c))}
    basis: list[np.ndarray] = []
    picked = []
    for _ in range(min(k, len(figures))):
        best, best_norm, best_res = None, 0.0, None
        for n, c in cols.items():
            if any(p["name"] == n for p in picked):
                continue
            res = c.copy()
            for b in basis:
                res -= (res @ b) * b
            norm = float(np.linalg.norm(res))
            if norm > best_norm:
                best, best_norm, best_res = n, norm, res
        if best is None or best_norm < min_effect:
            break
        basis.append(best_res / best_norm)
        picked.append({"name": best, "effect": float(np.linalg.norm(cols[best])), "remaining": best_norm})
    return picked


@dataclass(frozen=True)
class TwinFit:
    names: tuple[str, ...]
    values: dict[str, float]  # fitted
    start: dict[str, float]  # the profile's values before
    ranges: dict[str, tuple[float, float]]
    figures: dict  # the twin's figures at the fit
    target: Target
    used: tuple[str, ...]  # figures fitted
    unreached: dict[str, dict]  # figure -> {"measured", "twin", "gap", "best"}: what no plausible twin reaches
    at_bound: tuple[str, ...]  # fitted parameters sitting on an end of their range
    evaluations: int
    cost: float
    stderr: dict[str, float]  # what the measurement tolerances leave of each parameter (linearised at the fit)

    def residuals(self) -> dict[str, float]:
        return {f: self.figures[f] - self.target.values[f] for f in FIGURES}

    def as_dict(self) -> dict:
        return {
            "parameters": {n: {"value": self.values[n], "was": self.start[n], "range": list(self.ranges[n]),
                               "stderr": self.stderr[n], "at_bound": n in self.at_bound} for n in self.names},
            "figures": {f: {"measured": self.target.values[f], "tolerance": self.target.tolerance[f],
                            "twin": self.figures[f], "residual": self.figures[f] - self.target.values[f],
                            "fitted": f in self.used, "reached": f not in self.unreached}
                        for f in FIGURES},
            "unreached": self.unreached,
            "fell": self.figures.get("fell", False),
            "evaluations": self.evaluations,
        }


def fit_twin(profile, names, target: Target | None = None, figures=FIGURES, calls: int = 3,
             max_nfev: int = 40, progress=None) -> TwinFit:
    """Least squares of the scaled residuals of `figures` over `names` (normalised to [0, 1] on their
    ranges), from the profile's values; every figure outside its tolerance at the end is `unreached`."""
    from scipy.optimize import least_squares

    target = target or target_of(profile)
    params = fit_parameters(profile)
    names = tuple(names)
    for n in names:
        if n not in params:
            raise UserError(f"twin parameter {n!r}: not a physical [twin] value with a plausible range "
                            f"(known: {', '.join(params)})")
    if not names:
        raise UserError("twin fit: no parameter to fit (none is identifiable from the measured figures)")
    if len(names) > MAX_PARAMS:
        raise UserError(f"twin fit: at most {MAX_PARAMS} parameters, got {len(names)}")
    lo = np.array([params[n][0] for n in names])
    hi = np.array([params[n][1] for n in names])
    start = {n: float(getattr(profile.twin, n)) for n in names}
    x0 = np.clip((np.array([start[n] for n in names]) - lo) / (hi - lo), 0.0, 1.0)
    cache: dict[tuple, dict] = {}
    count = [0]

    def figures_at(x, every=False) -> dict:
        key = (tuple(np.round(x, 12)), every)
        if key not in cache:
            ov = {n: float(lo[i] + (hi[i] - lo[i]) * x[i]) for i, n in enumerate(names)}
            cache[key] = twin_figures(profile, ov, calls, target.forward_calls, FIGURES if every else figures)
            count[0] += 1
            if progress:
                progress(count[0], ov, cache[key])
        return cache[key]

    def run(figs, x_start):
        def res(x):
            f = figures_at(x)
            r = [(f[k] - target.values[k]) / target.tolerance[k] for k in figs]
            return np.array([v if math.isfinite(v) else 1e6 for v in r])
        return least_squares(res, x_start, bounds=(0.0, 1.0), diff_step=0.05, x_scale=1.0, max_nfev=max_nfev,
                             xtol=1e-4, ftol=1e-6)

    used = tuple(figures)
    sol = run(used, x0)
    f = figures_at(sol.x, every=True)
    unreached = {k: {"measured": target.values[k], "twin": f[k], "gap": f[k] - target.values[k]}
                 for k in FIGURES if abs(f[k] - target.values[k]) > target.tolerance[k]}
    vals = {n: float(lo[i] + (hi[i] - lo[i]) * sol.x[i]) for i, n in enumerate(names)}
    at_bound = tuple(n for i, n in enumerate(names) if sol.x[i] <= 1e-3 or sol.x[i] >= 1 - 1e-3)
    # Residuals are in tolerances, so (J^T J)^-1 is the parameters' covariance in range units: a flat response
    # (a parameter the figures barely feel here) shows as a large error, however good the fit.
    jtj = sol.jac.T @ sol.jac
    cov = np.linalg.pinv(jtj) if np.all(np.isfinite(jtj)) else np.full_like(jtj, np.inf)
    se = {n: float(math.sqrt(max(cov[i, i], 0.0)) * (hi[i] - lo[i])) if np.linalg.matrix_rank(jtj) == len(names)
          else math.inf for i, n in enumerate(names)}
    return TwinFit(names, vals, start, {n: params[n] for n in names}, f, target, used, unreached, at_bound,
                   count[0], float(sol.cost), se)


def reach_of(sens: dict, target: Target) -> dict[str, tuple[float, float]]:
    """From a sensitivity study: the span of each figure over the one-at-a-time ends (an estimate of what the
    ranges can reach; combined changes may reach a little further)."""
    out = {}
    for f in FIGURES:
        vals = [sens["base"][f]] + [r[e][f] for r in sens["rows"] for e in ("low", "high")]
        vals = [v for v in vals if math.isfinite(v)]
        out[f] = (min(vals), max(vals))
    return out


def reachable(sens: dict, target: Target) -> tuple[str, ...]:
    """The figures whose measured value lies within the one-at-a-time span of the sensitivity study, widened by
    half that span (combined changes reach further) and by the measurement's tolerance."""
    out = []
    for f, (lo, hi) in reach_of(sens, target).items():
        m = max(target.tolerance[f], 0.5 * (hi - lo))
        if lo - m <= target.values[f] <= hi + m:
            out.append(f)
    return tuple(out)


def calibrate_twin(profile, names=None, calls: int = 3, max_nfev: int = 40, progress=None) -> dict:
    """Sensitivity study, the figures a plausible twin can reach, the identifiable parameters (or `names`), and
    the fit. Returns {"sensitivity", "reach", "reachable", "chosen", "fit"} (fit None if nothing to fit)."""
    target = target_of(profile)
    sens = sensitivity(profile, target, calls=calls,
                       progress=(lambda i, n, name: progress("sensitivity", i, n, name)) if progress else None)
    figs = reachable(sens, target)
    chosen = [{"name": n, "given": True} for n in names] if names else choose(sens, figs or FIGURES)
    fit = None
    if figs and chosen:
        fit = fit_twin(profile, [c["name"] for c in chosen], target, figs, calls, max_nfev,
                       progress=(lambda k, ov, f: progress("fit", k, max_nfev, ov)) if progress else None)
    return {"target": target, "sensitivity": sens, "reach": reach_of(sens, target), "reachable": figs,
            "chosen": chosen, "fit": fit}


def describe_fit(fit: TwinFit) -> list[str]:
    names = {"forward_mm": "forward", "lateral_mm": "sideways", "left_deg": "left turn", "right_deg": "right turn"}
    unit = {"forward_mm": "mm", "lateral_mm": "mm", "left_deg": "deg", "right_deg": "deg"}
    lines = ["fitted [twin] parameters (inside their plausible ranges):"]
    for n in fit.names:
        lo, hi = fit.ranges[n]
        edge = "  <- at the end of its range" if n in fit.at_bound else ""
        se = fit.stderr[n]
        pm = f" +- {se:.2g}" if math.isfinite(se) else " (not determined by the figures)"
        lines.append(f"  {n} = {fit.values[n]:.5g}{pm} (was {fit.start[n]:.5g}; range {lo:g}..{hi:g}){edge}")
    lines.append("per call        measured      twin    residual   (tolerance)")
    for f in FIGURES:
        m, t, tol = fit.target.values[f], fit.figures[f], fit.target.tolerance[f]
        tag = "" if f not in fit.unreached else "  NOT REACHED"
        tag = tag or ("" if f in fit.used else "  (not fitted)")
        lines.append(f"  {names[f]:<11} {m:9.2f} {unit[f]:<3} {t:8.2f} {t - m:+10.2f}   (+-{tol:.2f}){tag}")
    for f, u in fit.unreached.items():
        rel = (f", {abs(u['gap']) / abs(u['measured']):.0%}" if abs(u["measured"]) > fit.target.tolerance[f]
               else "")
        lines.append(f"no plausible twin reaches the measured {names[f]}: {u['twin']:.1f} {unit[f]} per call "
                     f"against {u['measured']:.1f} ({u['gap']:+.1f} {unit[f]}{rel}); the parameters stay inside "
                     "their ranges")
    return lines


# ---------------------------------------------------------------------------------------------------------
# The fitted profile: a copy with the fitted [twin] values (each keeping its range, with a new source).

def fitted_profile_text(text: str, fit: TwinFit, source_name: str, on: str) -> str:
    """`text` (a profile) with the fitted `[twin]` values rewritten in place (calibrate.fit's line surgery);
    comments and the rest kept. Checked by parsing: only those values may differ."""
    import tomllib

    from gridwalk.calibrate.fit import _set_counts, stamped

    data = tomllib.loads(text)
    twin = data.get("twin")
    if not isinstance(twin, dict):
        raise UserError(f"robot profile {source_name}: has no [twin] table to fit")
    by_hand = (f"robot profile {source_name}: its [twin] table is not laid out one value per line; write the fitted "
               "values by hand: " + ", ".join(f"{n} = {fit.values[n]:.6g}" for n in fit.names))
    if not all(n in twin for n in fit.names):
        raise UserError(by_hand)
    fitted = ", ".join(f"{f}" for f in fit.used)
    values = {}
    for name in fit.names:
        old = twin.get(name)
        rng = old.get("range") if isinstance(old, dict) else list(fit.ranges[name])
        was = old.get("value") if isinstance(old, dict) else old
        values[name] = {"value": round(fit.values[name], 6) + 0.0, "range": rng,
                        "source": f"gridwalk calibrate twin {on}: fitted to the measured {fitted} per call "
                                  f"(was {was:g})"}
    new = _set_counts(text, "twin", values)
    try:
        back = tomllib.loads(new) if new is not None else None
    except tomllib.TOMLDecodeError:
        back = None
    if back != {**data, "twin": {**twin, **values}}:
        raise UserError(by_hand)
    return stamped(text, new, f"{source_name} with the twin fitted on {on} by `gridwalk calibrate twin`")
