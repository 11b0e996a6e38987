"""`--learner gymnasium`: the textbook code path. The same Q-learning as the compiled kernel
(learn/qlearning.py), driven through the real Gymnasium API (`gymnasium.make`, `reset`, `step`, the TimeLimit
wrapper) on the registered GridWalk-v0, for users who want to see it and check it.

On a deterministic map it does exactly the kernel's work: the same random numbers (the run's splitmix64 stream)
choose the same actions, so Q-tables and histories are equal bit for bit (tests/test_env.py). On a slippery map
Gymnasium's own generator picks the outcomes, so runs are reproducible and statistically the same, not equal.
It is 100-300 x slower (bench/bench_scale.py).
"""

from __future__ import annotations

import numpy as np

from gridwalk.grid import Grid
from gridwalk.learn.qlearning import History, QLearningConfig, _greedy, _uniform, _update, epsilon_schedule


def gym_chunk(grid: Grid, cfg: QLearningConfig, q: np.ndarray, rng: np.ndarray, first: int, count: int) -> History:
    """Episodes first .. first+count-1 through Gymnasium, updating q and rng in place (as train_chunk)."""
    try:
        import gymnasium
    except ImportError:
        from gridwalk.errors import UserError

        raise UserError("learner gymnasium needs Gymnasium: pip install 'gridwalk[gym]'") from None
    import gridwalk.env  # noqa: F401  (registers GridWalk-v0)

    env = gymnasium.make("gridwalk/GridWalk-v0", map=grid, slippery=grid.slippery,
                         max_episode_steps=cfg.time_limit)
    eps = epsilon_schedule(cfg, first, count)
    ret, steps = np.zeros(count), np.zeros(count, dtype=np.int64)
    success = np.zeros(count, dtype=np.bool_)
    random_ties = cfg.ties == "random"
    seed = (cfg.seed + first) & 0xFFFFFFFF  # Gymnasium's stream (slippery outcomes), fixed per chunk
    with np.errstate(over="ignore"):  # splitmix64 wraps on purpose
        for e in range(count):
            s, _ = env.reset(seed=seed if e == 0 else None)
            total, n, path = 0.0, 0, []
            while n < cfg.max_steps:
                if _uniform(rng) < eps[e]:
                    a = int(_uniform(rng) * 4.0)
                else:
                    a = _greedy(q, s, random_ties, rng)
                s2, r, terminated, truncated, _ = env.step(a)
                _update(q, s, a, s2, r, terminated, cfg.alpha, cfg.gamma)
                if cfg.replay:
                    path.append((s, a, s2, r, terminated))
                total += r
                n += 1
                if terminated or truncated or n >= cfg.max_steps:
                    for x, b, x2, r2, t2 in reversed(path):  # the try once more, last transition first
                        _update(q, x, b, x2, r2, t2, cfg.alpha, cfg.gamma)
                    path.clear()
                    if cfg.episode == "try" or n >= cfg.max_steps:
                        break
                    fell = cfg.restart_where_fell and terminated and r == 0.0
                    s, _ = env.reset(options={"state": s} if fell else None)
                else:
                    s = s2
            ret[e], steps[e], success[e] = total, n, total > 0.0
    env.close()
    return History(ret=ret, steps=steps, epsilon=eps, success=success)
