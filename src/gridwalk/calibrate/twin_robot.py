"""A calibration run walked by one robot of the twin, measured as a user measures the real one, and fitted by
the same code `gridwalk calibrate fit` runs: what a user's calibration gives that robot (counts and the forward
yaw correction), for trials that give every drawn robot its own calibration, as the paper's procedure does.

`calibrate_in_twin(profile, zero_deg, overrides, rounds=1)` -> the calibrated RobotProfile (the same gait set
selected); `calibration_rounds` yields each run's profile and fit (a second run walked with the first fit's
profile and fitted with the run it records, as a user's second fit is).
The "measurements" are the twin's, read as a tape and two marks read them: the forward calls' distance along the
start heading and sideways (cm), the heading change over them (deg, + = left), and each turn's yaw.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from gridwalk.errors import UserError


def _walk(result) -> tuple[float, float, float]:
    """Dead-reckon a CallsResult: (forward mm along the start heading, left mm, heading change deg)."""
    x = y = th = 0.0
    for dx, dy, yaw in zip(result.dx_mm, result.dy_mm, result.yaw_deg):
        c, s = math.cos(th), math.sin(th)
        x, y = x + dx * c - dy * s, y + dx * s + dy * c
        th += math.radians(yaw)
    return x, y, math.degrees(th)


def measure_in_twin(profile, zero_deg=None, overrides: dict | None = None, forward_calls: int = 10,
                    turn_calls: int | None = None):
    """The calibration run's figures (`calibrate.fit.Measurements`) for one twin robot: forward_calls forward
    calls, then turn_calls left and turn_calls right (default: about 270 deg each way at the set's nominal
    turn), each from the stand."""
    from gridwalk.calibrate.fit import Measurements
    from gridwalk.sim.trials import simulate_calls

    if turn_calls is None:
        turn_calls = max(1, round(270.0 / profile.gait.turn_angle_deg))
    fwd = simulate_calls(profile, "forward", forward_calls, overrides, zero_deg=zero_deg)
    left = simulate_calls(profile, "turn_left", turn_calls, overrides, zero_deg=zero_deg)
    right = simulate_calls(profile, "turn_right", turn_calls, overrides, zero_deg=zero_deg)
    if fwd.fell or left.fell or right.fell:
        raise UserError("the twin robot fell during its calibration run: nothing to calibrate")
    x, y, heading = _walk(fwd)
    return Measurements(x / 10.0, forward_calls, float(left.yaw_deg.sum()), turn_calls,
                        float(-right.yaw_deg.sum()), turn_calls, lateral_cm=y / 10.0, forward_yaw_deg=heading)


def calibration_rounds(profile, zero_deg=None, overrides: dict | None = None, forward_calls: int = 10,
                       turn_calls: int | None = None, rounds: int = 1, text: str | None = None):
    """Yields (calibrated RobotProfile, calibrate.fit.Fit) for each calibration run of one twin robot (servo
    zero errors `zero_deg`, `[twin]` overrides), as a user walks and fits them: run 1 with `profile`, each further
    run with the profile the previous fit wrote, fitted with the runs it records (`calibrate.fit.fit_profile`,
    the CLI's code path); at most `rounds` runs, stopping once a fit says the forward yaw converged or kept its
    best run and a coarse turn's whole calls make 90 deg (README, Calibrating). `text`: the profile's TOML (default: its file, `profile.source`)."""
    from gridwalk.calibrate.fit import fit_profile
    from gridwalk.files import read_text
    from gridwalk.robot import check_profile, parse_profile

    if not isinstance(rounds, int) or rounds < 1:
        raise UserError(f"rounds must be a whole number >= 1, got {rounds!r}")
    if text is None:
        if not profile.source or not Path(profile.source).is_file():
            raise UserError("calibrate_in_twin: the profile has no file to copy; pass its TOML as text")
        text = read_text(profile.source, f"robot profile {profile.source}")
    gait_set = "" if profile.gait_set == profile.gait_set_names[0] else profile.gait_set
    for _ in range(rounds):
        m = measure_in_twin(profile, zero_deg, overrides, forward_calls, turn_calls)
        f, text = fit_profile(profile, text, m, profile.cell_size_mm, Path(profile.source or "profile").name,
                              gait_set)
        profile = check_profile(parse_profile(tomllib.loads(text), profile.source)).with_gait_set(profile.gait_set)
        yield profile, f
        yaw_done = f.yaw_update is None or f.yaw_update.converged or f.yaw_update.best
        if yaw_done and all(f.turn_converged):
            return


def calibrate_in_twin(profile, zero_deg=None, overrides: dict | None = None, forward_calls: int = 10,
                      turn_calls: int | None = None, rounds: int = 1, text: str | None = None):
    """The profile as `gridwalk calibrate fit` would write it after the calibration run(s) of this twin robot
    (`calibration_rounds`: at most `rounds`), with the same gait set selected."""
    for profile, _fit in calibration_rounds(profile, zero_deg, overrides, forward_calls, turn_calls, rounds, text):
        pass
    return profile


def yaw_before_after(profile, zero_deg=None, overrides: dict | None = None, calls: int = 4, **kw) -> tuple:
    """Forward yaw per call (deg, the mean of calls 2..) of one twin robot with its profile as given and after
    `calibrate_in_twin`: (before, after, calibrated profile)."""
    from gridwalk.sim.trials import simulate_calls

    before = float(np.mean(simulate_calls(profile, "forward", calls, overrides, zero_deg=zero_deg).yaw_deg[1:]))
    cal = calibrate_in_twin(profile, zero_deg, overrides, **kw)
    after = float(np.mean(simulate_calls(cal, "forward", calls, overrides, zero_deg=zero_deg).yaw_deg[1:]))
    return before, after, cal
