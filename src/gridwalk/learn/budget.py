"""`--episodes auto`: never hand the robot an unsafe route.

The first attempt is the configured learner with the paper's 500 episodes (on the paper map it is the only one).
While the greedy route is not a shortest safe route, auto falls back to a learner that scales
(docs/learning.md has the measurements):

- deterministic maps: the *directed* learner, one attempt that keeps learning and reads the route out every
  so often, up to the cap. It is Q-learning with the heuristic start (Q0 = gamma ** Manhattan distance, an
  optimistic bound that points at the goal), greedy behaviour (epsilon 0: the optimism is the exploration) and
  alpha 1 (transitions are deterministic, so nothing needs averaging). Zero-initialised epsilon-greedy is a
  random walk until its first reward, hopeless beyond small maps; with epsilon 0.01 a 2 000-move route ends in a
  hole on most tries; with alpha 0.1 a wrong optimism shrinks by only alpha * (1 - gamma) = 0.1 % a visit.
- slippery maps: the heuristic start with the configured alpha and epsilon, from scratch with 500 episodes and
  then 4 x the budget each time, up to the cap (averaging over outcomes needs alpha < 1).

Every attempt starts from scratch with the same seed and reads the route at fixed episode counts, so the result
is a pure function of the config. A fixed `--episodes N` is one attempt.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from gridwalk.grid import Grid
from gridwalk.learn.qlearning import History, QLearningConfig, concat, start_state, train_chunk
from gridwalk.route import Route, check_route, greedy_route

FIRST_BUDGET = QLearningConfig.episodes  # the paper's 500
GROWTH = 4
CHECK_MIN = 50  # the directed learner reads its route after 50, 100, ... episodes, later every 1/8 of the total


@dataclass(frozen=True)
class Attempt:
    episodes: int
    init: str
    problem: str | None  # None = shortest and safe
    history: History | None = field(default=None, repr=False, compare=False)  # its episodes, for the report
    learner: QLearningConfig | None = None  # what was trained (episodes = the budget used)


@dataclass(frozen=True)
class Learned:
    q: np.ndarray
    history: History
    route: Route
    learner: QLearningConfig  # the attempt that produced q
    attempts: tuple[Attempt, ...]

    @property
    def ok(self) -> bool:
        return self.attempts[-1].problem is None


def directed(base: QLearningConfig) -> QLearningConfig:
    """auto's fallback on deterministic maps: heuristic start, greedy (epsilon 0), alpha 1."""
    return dataclasses.replace(base, init="heuristic", alpha=1.0, eps_min=0.0, eps_max=0.0,
                               restart_where_fell=True, replay=True)


def ladder(base: QLearningConfig, cap: int, slippery: bool = False):
    """The attempts of `auto`: (episodes, learner, continuing). A continuing attempt reads its route out as it
    learns and stops at the first shortest safe one, `episodes` being its cap."""
    first = min(FIRST_BUDGET, cap)
    if not slippery:
        fallback = directed(base)
        if fallback != base:
            yield first, base, False
        yield cap, fallback, True
        return
    yield first, base, False
    heuristic = dataclasses.replace(base, init="heuristic")
    budget = first
    if base.init != "heuristic":
        yield budget, heuristic, False
    while budget < cap:
        budget = min(budget * GROWTH, cap)
        yield budget, heuristic, False


def checkpoints(cap: int):
    """Episode counts at which the directed learner reads its route: every CHECK_MIN, later every 1/8."""
    done = 0
    while done < cap:
        done = min(cap, done + max(CHECK_MIN, done // 8))
        yield done


def _attempt(grid: Grid, cfg: QLearningConfig, n: int, continuing: bool, chunk):
    q, rng = start_state(grid, cfg)
    parts, done = [], 0
    for stop in checkpoints(n) if continuing else (n,):
        parts.append(chunk(grid, cfg, q, rng, done, stop - done))
        done = stop
        route = greedy_route(grid, q)
        problem = check_route(grid, route)
        if problem is None:
            break
    return q, concat(parts), route, problem, done


def learn(grid: Grid, base: QLearningConfig, episodes: int | str, cap: int, on_attempt=None,
          chunk=train_chunk) -> Learned:
    """`chunk` trains episodes in place (qlearning.train_chunk, the compiled loop, or the Gymnasium loop)."""
    plan = ladder(base, cap, grid.slippery) if episodes == "auto" else [(int(episodes), base, False)]
    attempts: list[Attempt] = []
    for n, cfg, continuing in plan:
        q, hist, route, problem, used = _attempt(grid, cfg, n, continuing, chunk)
        cfg = dataclasses.replace(cfg, episodes=used)
        attempts.append(Attempt(used, cfg.init, problem, hist, cfg))
        if on_attempt:
            on_attempt(attempts[-1])
        if problem is None:
            break
    return Learned(q, hist, route, cfg, tuple(attempts))
