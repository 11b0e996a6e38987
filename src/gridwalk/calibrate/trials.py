"""Trials in the paper's form (Fig. 6: multipliers 5-10, five runs each) -> a recommended multiplier.

Success peaks in the middle: too few calls fall short of the goal, too many overshoot it, so a monotone
logistic curve is the wrong model. Two models that are not:
- per multiplier, the exact (Clopper-Pearson) binomial interval of its success rate; the recommendation is
  the multiplier whose interval's lower end is highest (ties: higher rate, then nearer the distance model's
  best, then the middle);
- when end-point errors were measured, a distance model: the error grows linearly with the distance of the
  multiplier from the best one, m0 (signed errors: a line through zero at m0; unsigned: a V), with Gaussian
  scatter; a trial succeeds while the error is under half a cell.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass

from gridwalk.errors import UserError
from gridwalk.files import read_text

YES = {"yes", "y", "true", "1", "reached", "success"}
NO = {"no", "n", "false", "0", "missed", "fail", "failure"}
ERROR_COLUMNS = ("error_cm", "end_point_error_cm", "end_error_cm")


@dataclass(frozen=True)
class Trial:
    multiplier: int
    trial: str
    reached: bool
    error_cm: float | None = None


def _binom_tail_ge(k: int, n: int, p: float) -> float:
    """P(X >= k) for X ~ Binomial(n, p), summed in log space (exact enough for any n here)."""
    if k <= 0:
        return 1.0
    if p <= 0.0:
        return 0.0
    if p >= 1.0:
        return 1.0
    lp, lq = math.log(p), math.log1p(-p)
    terms = [math.lgamma(n + 1) - math.lgamma(i + 1) - math.lgamma(n - i + 1) + i * lp + (n - i) * lq
             for i in range(k, n + 1)]
    top = max(terms)
    return min(1.0, math.exp(top) * sum(math.exp(t - top) for t in terms))


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact two-sided binomial interval for k successes in n trials (bisection on the binomial tails)."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= k <= n, n >= 1 (got k={k}, n={n})")
    a = (1.0 - level) / 2.0

    def solve(f, target):  # f increasing in p on [0, 1]
        lo, hi = 0.0, 1.0
        for _ in range(80):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if f(mid) < target else (lo, mid)
        return (lo + hi) / 2

    lower = 0.0 if k == 0 else solve(lambda p: _binom_tail_ge(k, n, p), a)
    # upper: P(X <= k) = a, i.e. P(X >= k + 1) = 1 - a
    upper = 1.0 if k == n else solve(lambda p: _binom_tail_ge(k + 1, n, p), 1.0 - a)
    return lower, upper


def read_trials(path: str) -> list[Trial]:
    """A CSV with a header: multiplier, trial, reached (yes/no) and optionally error_cm. Errors name the line."""
    what = f"trials {path}"
    text = read_text(path, what)
    rows = list(csv.reader(io.StringIO(text)))
    rows = [(i + 1, r) for i, r in enumerate(rows) if any(c.strip() for c in r) and not r[0].lstrip().startswith("#")]
    if not rows:
        raise UserError(f"{what}: empty (want a header: multiplier,trial,reached[,error_cm])")
    line0, header = rows[0]
    cols = [c.strip().lower() for c in header]
    for need in ("multiplier", "reached"):
        if need not in cols:
            raise UserError(f"{what}: line {line0}: no column {need!r} (want a header: "
                            "multiplier,trial,reached[,error_cm])")
    err_col = next((cols.index(c) for c in ERROR_COLUMNS if c in cols), None)
    i_m, i_r = cols.index("multiplier"), cols.index("reached")
    i_t = cols.index("trial") if "trial" in cols else None
    trials: list[Trial] = []
    for line, r in rows[1:]:
        if len(r) < len(cols):
            raise UserError(f"{what}: line {line}: {len(r)} fields, the header has {len(cols)}")
        try:
            m = int(r[i_m].strip())
        except ValueError:
            raise UserError(f"{what}: line {line}: multiplier {r[i_m]!r} is not a whole number") from None
        if not 1 <= m <= 10_000:
            raise UserError(f"{what}: line {line}: multiplier {m} is out of range (want 1..10000)")
        word = r[i_r].strip().lower()
        if word not in YES | NO:
            raise UserError(f"{what}: line {line}: reached {r[i_r]!r} is not yes or no")
        err = None
        if err_col is not None and r[err_col].strip():
            try:
                err = float(r[err_col])
            except ValueError:
                raise UserError(f"{what}: line {line}: {cols[err_col]} {r[err_col]!r} is not a number") from None
            if not math.isfinite(err):
                raise UserError(f"{what}: line {line}: {cols[err_col]} {r[err_col]!r} is not a finite number")
        trials.append(Trial(m, r[i_t].strip() if i_t is not None else str(len(trials) + 1), word in YES, err))
    if not trials:
        raise UserError(f"{what}: no trials after the header")
    return trials


@dataclass(frozen=True)
class DistanceModel:
    kind: str  # "signed" (a line through zero at m0) or "unsigned" (a V with its tip at m0)
    m0: float  # the multiplier of zero expected error
    slope_cm: float  # error per unit of multiplier away from m0, cm (> 0)
    sigma_cm: float  # scatter of the error about the model, cm
    n: int

    def mean_cm(self, m: float) -> float:
        return self.slope_cm * (m - self.m0)

    def success(self, m: float, cell_cm: float) -> float:
        """P(|error| < half a cell) with error ~ N(slope (m - m0), sigma)."""
        mu, s, h = self.mean_cm(m), max(self.sigma_cm, 1e-9), cell_cm / 2.0
        phi = lambda z: 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))  # noqa: E731
        return phi((h - mu) / s) - phi((-h - mu) / s)


def fit_distance_model(trials: list[Trial]) -> DistanceModel | None:
    """Least squares of the measured end-point errors against the multiplier (None if too few to fit)."""
    pts = [(t.multiplier, t.error_cm) for t in trials if t.error_cm is not None]
    if len(pts) < 3 or len({m for m, _ in pts}) < 2:
        return None
    ms = [float(m) for m, _ in pts]
    es = [e for _, e in pts]
    n = len(pts)
    if any(e < 0 for e in es):  # signed: e = s (m - m0) = a + b m
        mm, me = sum(ms) / n, sum(es) / n
        sxx = sum((m - mm) ** 2 for m in ms)
        b = sum((m - mm) * (e - me) for m, e in zip(ms, es)) / sxx
        if b <= 0:
            return None  # more calls went shorter: not a distance the multiplier explains
        a = me - b * mm
        sse = sum((e - a - b * m) ** 2 for m, e in zip(ms, es))
        return DistanceModel("signed", -a / b, b, math.sqrt(sse / max(n - 2, 1)), n)
    # unsigned: e = s |m - m0|; m0 on a fine grid, s in closed form for each
    lo, hi = min(ms) - 1.0, max(ms) + 1.0
    best = None
    steps = 2000
    for i in range(steps + 1):
        m0 = lo + (hi - lo) * i / steps
        d = [abs(m - m0) for m in ms]
        dd = sum(x * x for x in d)
        if dd == 0:
            continue
        s = max(sum(x * e for x, e in zip(d, es)) / dd, 0.0)
        sse = sum((e - s * x) ** 2 for x, e in zip(d, es))
        if best is None or sse < best[0] - 1e-12:
            best = (sse, m0, s)
    if best is None or best[2] <= 0:
        return None
    sse, m0, s = best
    return DistanceModel("unsigned", m0, s, math.sqrt(sse / max(n - 2, 1)), n)


def summarise(trials: list[Trial], cell_cm: float = 45.5, level: float = 0.95) -> dict:
    """Per-multiplier counts and exact intervals, the distance model, and the recommendation (pure)."""
    by: dict[int, list[Trial]] = {}
    for t in trials:
        by.setdefault(t.multiplier, []).append(t)
    model = fit_distance_model(trials)
    rows = []
    for m in sorted(by):
        ts = by[m]
        k, n = sum(t.reached for t in ts), len(ts)
        lo, hi = clopper_pearson(k, n, level)
        errs = [t.error_cm for t in ts if t.error_cm is not None]
        rows.append({"multiplier": m, "trials": n, "reached": k, "rate": k / n, "interval": [lo, hi],
                     "mean_error_cm": sum(errs) / len(errs) if errs else None,
                     "model_success": None if model is None else model.success(m, cell_cm)})
    mid = (rows[0]["multiplier"] + rows[-1]["multiplier"]) / 2
    best_m0 = model.m0 if model is not None else mid

    def rank(r):
        return (-r["interval"][0], -r["rate"], abs(r["multiplier"] - best_m0), abs(r["multiplier"] - mid))

    best = min(rows, key=rank)
    out = {"level": level, "cell_cm": cell_cm, "multipliers": rows, "recommended": best["multiplier"],
           "recommended_row": best, "distance_model": None}
    if model is not None:
        lo_m, hi_m = math.floor(model.m0) - 3, math.ceil(model.m0) + 3
        grid = {m: model.success(m, cell_cm) for m in range(max(1, lo_m), hi_m + 1)}
        out["distance_model"] = {
            "kind": model.kind, "m0": model.m0, "slope_cm_per_call": model.slope_cm, "sigma_cm": model.sigma_cm,
            "trials": model.n, "best": max(grid, key=lambda m: (grid[m], -abs(m - model.m0))),
            "success": {str(m): p for m, p in grid.items()},
        }
    return out


def describe(s: dict) -> list[str]:
    pct = lambda x: f"{100 * x:.0f}%"  # noqa: E731
    lines = [f"multiplier  reached  rate   {100 * s['level']:.0f}% interval (exact binomial)"
             + ("   model P(reach)" if s["distance_model"] else "")]
    for r in s["multipliers"]:
        lo, hi = r["interval"]
        line = f"{r['multiplier']:>10}  {r['reached']:>3}/{r['trials']:<3}  {pct(r['rate']):>4}   [{pct(lo)}, {pct(hi)}]"
        if r["model_success"] is not None:
            line += f"{'':>14}{pct(r['model_success']):>4}"
        lines.append(line)
    b = s["recommended_row"]
    lo, hi = b["interval"]
    lines.append(f"recommended multiplier: {s['recommended']} ({b['reached']}/{b['trials']} reached; "
                 f"{100 * s['level']:.0f}% interval {pct(lo)}-{pct(hi)}: the highest lower bound)")
    if b["trials"] < 10 and b["reached"] == b["trials"]:
        lines.append(f"  with {b['trials']} trials, all reached still allows a true rate as low as {pct(lo)}; "
                     "more trials narrow it")
    d = s["distance_model"]
    if d:
        lines.append(f"distance model ({d['kind']} errors, {d['trials']} trials): zero error at {d['m0']:.2f}, "
                     f"{d['slope_cm_per_call']:.1f} cm per call away from it, scatter {d['sigma_cm']:.1f} cm; "
                     f"best whole multiplier {d['best']} (P(reach) {pct(d['success'][str(d['best'])])}, "
                     f"half a cell = {s['cell_cm'] / 2:g} cm)")
        if d["best"] != s["recommended"]:
            lines.append("  the two models disagree: run more trials at both multipliers")
    return lines
