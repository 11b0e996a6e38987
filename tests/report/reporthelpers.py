"""Helpers of the report tests (importable by name, unlike a conftest module): the files later stages leave in
a run folder, in those stages' formats, with made-up or the paper's numbers."""
import json
from pathlib import Path


def add_firmware_outputs(run: Path) -> None:
    """What `gridwalk firmware build` and `sim` leave in a run folder, in their formats (firmware.py), with the
    numbers of the paper plan; the real build and simulation are tested in tests/firmware."""
    plan = json.loads((run / "plan.json").read_text())
    fw = run / "firmware"
    (fw / "sim").mkdir(parents=True)
    from gridwalk.firmware import toolchain

    (fw / "size.json").write_text(json.dumps({"flash_bytes": 13622, "sram_static_bytes": 382, "start_delay_ms": 3000,
                                              "flash_usable": int(toolchain("FLASH_USABLE")),
                                              "sram": int(toolchain("SRAM"))}))
    t, lines = 103.78, [{"t_ms": 2.706, "text": "ready"}]
    n = len(plan["motion"])
    for i, st in enumerate(plan["motion"], 1):
        lines.append({"t_ms": t, "text": f"step {i}/{n} {st['primitive']} x{st['count']}"})
        t += 1000.0 * st["count"] * plan["gait_seconds"][st["primitive"]]
    lines.append({"t_ms": t, "text": "done"})
    (fw / "sim" / "summary.json").write_text(json.dumps({"end": "done", "sim_ms": t, "wall_s": 20.0,
                                                         "speed_vs_real_time": 17.0, "lines": lines}))
    (fw / "sim" / "check.json").write_text(json.dumps({"summary": {"end": "done"}, "check": {
        "poses": 17146, "expected_poses": 17146, "max_count_diff": 0, "log_ends_done": True}}))


def add_twin_outputs(run: Path, trials: int = 30) -> None:
    """twin/twin.json as `gridwalk twin RUN_DIR --trials N` writes it (issue G's format: sim/cli.py), with
    made-up numbers; the twin itself is tested in tests/sim."""
    import numpy as np

    rng = np.random.default_rng(0)
    goal = [1592.5, 227.5]
    ends = rng.normal([6.0, -4.0], [9.0, 7.0], size=(trials, 2))  # cm from the goal cell's centre
    reached = (np.abs(ends) < 22.75).all(axis=1)
    per_call = {"forward": {"calls": 54, "forward_mm": 48.1, "forward_mm_std": 3.2, "lateral_mm": 1.1,
                            "lateral_mm_std": 0.8, "yaw_deg": 0.2, "yaw_deg_std": 0.4},
                "turn_left": {"calls": 20, "forward_mm": 0.5, "forward_mm_std": 0.4, "lateral_mm": 0.1,
                              "lateral_mm_std": 0.2, "yaw_deg": 9.4, "yaw_deg_std": 0.6},
                "turn_right": {"calls": 9, "forward_mm": 0.4, "forward_mm_std": 0.3, "lateral_mm": -0.1,
                               "lateral_mm_std": 0.2, "yaw_deg": -9.6, "yaw_deg_std": 0.5}}
    doc = {"driver": "python", "cell_cm": 45.5, "outcome": "reached_goal", "reached_goal": True,
           "end_error_cm": 4.2, "end_xy_mm": [1630.0, 200.0], "goal_xy_mm": goal, "per_call": per_call,
           "faults": {"fewer_than_three_feet": {"count": 0, "worst_ms": 0.0, "first": None},
                      "foot_drags_in_swing": {"count": 3, "of": 432, "records": 7, "min_clearance_mm": 0.0,
                                              "first": {"t_s": 12.5, "call": 2, "primitive": "forward",
                                                        "move": "move RF"}},
                      "torso_contact": {"count": 1, "first": None}}, "trials": {
               "n": trials, "seed": 0, "success_rate": float(reached.mean()),
               "outcomes": {"reached_goal": int(reached.sum()), "missed_goal": int((~reached).sum())},
               "end_point": {"mean_mm": [goal[0] + 10 * ends[:, 0].mean(), goal[1] + 10 * ends[:, 1].mean()],
                             "semi_axes_mm": [193.0, 150.0], "angle_deg": 5.0},
               "end_points_cm": ends.round(2).tolist(), "reached": reached.tolist(),
               "per_call": {"forward": {"calls": 1620, "dx_mm": {"mean": 48.0, "std": 4.1},
                                        "dy_mm": {"mean": 1.0, "std": 1.2}, "yaw_deg": {"mean": 0.2, "std": 0.5}}}},
           "simulated_seconds": 10290.0, "wall_seconds": 55.0}
    (run / "twin").mkdir(exist_ok=True)
    (run / "twin" / "twin.json").write_text(json.dumps(doc))


def add_calibration_outputs(run: Path) -> None:
    """RUN_DIR/calibration/ as `gridwalk calibrate twin --report RUN_DIR/calibration` writes it (fit.json,
    fig6.json in calibrate/cli.py's and fig6.predict's formats, and fig6.png drawn by fig6.plot), with made-up
    numbers; the fit and the prediction themselves are tested in tests/calibrate."""
    from gridwalk.calibrate import fig6
    from gridwalk.calibrate.trials import clopper_pearson
    from gridwalk.runs import atomic_dir

    fit = {"parameters": {"friction": {"value": 0.62, "was": 0.8, "range": [0.4, 1.0], "stderr": 0.03,
                                       "at_bound": False}},
           "figures": {"forward_mm": {"measured": 50.6, "tolerance": 0.5, "twin": 50.9, "residual": 0.3,
                                      "fitted": True, "reached": True},
                       "lateral_mm": {"measured": 1.0, "tolerance": 0.5, "twin": 2.4, "residual": 1.4,
                                      "fitted": False, "reached": False},
                       "left_deg": {"measured": 9.5, "tolerance": 0.2, "twin": 9.6, "residual": 0.1,
                                    "fitted": True, "reached": True},
                       "right_deg": {"measured": 9.2, "tolerance": 0.2, "twin": 9.1, "residual": -0.1,
                                     "fitted": True, "reached": True}},
           "unreached": {}, "fell": False, "evaluations": 12, "chosen": [], "reach": {}, "reachable": []}
    rows = []
    for m, (kt, km) in zip(fig6.MULTIPLIERS, [(0, 0), (0, 0), (1, 0), (9, 7), (20, 18), (4, 6)]):
        row = {"multiplier": m}
        for model, k in (("twin", kt), ("measured", km)):
            row[model] = {"reached": k, "trials": 20, "rate": k / 20, "interval": list(clopper_pearson(k, 20)),
                          "outcomes": {"reached_goal": k, "missed_goal": 20 - k}, "median_end_error_cm": 10.0}
        rows.append(row)
    pred = {"trials": 20, "seed": 0, "vary": "start", "calls_per_gait": 3, "mode": "paper", "cell_mm": 455.0,
            "turn_calls_per_90": [14, 13], "multipliers": rows}
    with atomic_dir(run / "calibration") as tmp:
        (tmp / "fit.json").write_text(json.dumps(fit))
        (tmp / "fig6.json").write_text(json.dumps(pred))
        fig6.plot(pred, tmp / "fig6.png")
