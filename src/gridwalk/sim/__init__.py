"""The MuJoCo twin: the robot of the profile walking the user's grid, driven by what its servos receive.

model    MjSpec built from the profile, its [twin] table and a grid (gridwalk.sim.model)
drivers  servo commands from the plan's pose stream or the real firmware's PCA9685 writes in simavr
runner   the servo model (dead band, zero errors, rate limit) and the stepped simulation, recorded per tick
metrics  per-call motion, per-tick stability, faults by name, a plan's outcome on the grid
trials   simulate_calls (N calls of a gait), run_plan, run_trials (domain randomisation), check_dt
render   trajectory.png and the headless GIF;  cli: `gridwalk twin RUN_DIR`

Nothing here imports mujoco at module level: `import gridwalk.sim` is cheap, the physics loads on first use.
"""


def import_mujoco():
    """mujoco, or a one-line UserError saying how to get it (every entry point of the twin loads it here)."""
    from gridwalk.errors import UserError

    try:
        import mujoco
    except ImportError:
        raise UserError("the twin needs MuJoCo: pip install 'gridwalk[twin]'") from None
    except Exception as e:  # e.g. RuntimeError for a bad MUJOCO_GL
        raise UserError(f"cannot load MuJoCo: {' '.join(str(e).split())}") from None
    return mujoco
