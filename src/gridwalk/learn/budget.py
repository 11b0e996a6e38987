"""`--episodes auto`: never hand the robot an unsafe route.

The first attempt is the configured learner with the paper's 500 episodes. While the greedy route is not a
shortest safe route, the next attempt switches to the heuristic start (Q = gamma ** Manhattan distance, an
optimistic bound: zero-initialised epsilon-greedy is a random walk until its first reward, hopeless beyond
small maps, and a flat optimism of 1 must be unlearned cell by cell; docs/learning.md) and then multiplies the
budget by 4, up to the cap. Each attempt starts from scratch with the same seed, so the result
is a pure function of the config. A fixed `--episodes N` is one attempt.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from gridwalk.grid import Grid
from gridwalk.learn.qlearning import History, QLearningConfig, train
from gridwalk.route import Route, check_route, greedy_route

FIRST_BUDGET = QLearningConfig.episodes  # the paper's 500
GROWTH = 4


@dataclass(frozen=True)
class Attempt:
    episodes: int
    init: str
    problem: str | None  # None = shortest and safe
    history: History | None = field(default=None, repr=False, compare=False)  # its episodes, for the report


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


def ladder(base: QLearningConfig, cap: int):
    """The (episodes, init) of each attempt of `auto`."""
    yield FIRST_BUDGET if cap >= FIRST_BUDGET else cap, base.init
    init = "heuristic"
    budget = min(FIRST_BUDGET, cap)
    if base.init != init:
        yield budget, init
    while budget < cap:
        budget = min(budget * GROWTH, cap)
        yield budget, init


def learn(grid: Grid, base: QLearningConfig, episodes: int | str, cap: int, on_attempt=None) -> Learned:
    plan = ladder(base, cap) if episodes == "auto" else [(int(episodes), base.init)]
    attempts: list[Attempt] = []
    for n, init in plan:
        cfg = dataclasses.replace(base, episodes=n, init=init)
        q, hist = train(grid, cfg)
        route = greedy_route(grid, q)
        problem = check_route(grid, route)
        attempts.append(Attempt(n, init, problem, hist))
        if on_attempt:
            on_attempt(attempts[-1])
        if problem is None:
            break
    return Learned(q, hist, route, cfg, tuple(attempts))
