import dataclasses
import random

import numpy as np
import pytest

from gridwalk.grid import BUILTIN_MAPS, Grid
from gridwalk.learn.budget import ladder, learn
from gridwalk.learn.exact import value_iteration
from gridwalk.learn.qlearning import QLearningConfig, epsilon_schedule, initial_q, train, train_reference
from gridwalk.route import greedy_route

from samples import PAPER_ROUTE, random_rows


def test_epsilon_schedule_is_the_papers():
    eps = epsilon_schedule(QLearningConfig())
    assert eps.shape == (500,)
    assert eps[0] == 1.0
    for e in (1, 10, 100, 499):
        assert eps[e] == pytest.approx(0.01 + 0.99 * np.exp(-0.01 * e), rel=1e-15)


@pytest.mark.parametrize("kw", [
    {}, {"ties": "random"}, {"init": "optimistic"}, {"episode": "try", "ties": "random"},
    {"episode": "try", "max_steps": 50, "ties": "random", "init": "optimistic"},
    {"init": "heuristic", "time_limit": 30},
])
@pytest.mark.parametrize("slippery", [False, True])
def test_compiled_kernel_equals_reference_bit_for_bit(kw, slippery):
    g = Grid(BUILTIN_MAPS["4x4"], slippery=slippery)
    cfg = QLearningConfig(episodes=6, seed=42, **kw)
    q1, h1 = train(g, cfg)
    q2, h2 = train_reference(g, cfg)
    assert q1.tobytes() == q2.tobytes()
    for a, b in zip(dataclasses.astuple(h1), dataclasses.astuple(h2)):
        assert np.array_equal(a, b)


def test_reproducible_and_seed_dependent():
    g = Grid(BUILTIN_MAPS["8x8"])
    cfg = QLearningConfig(episodes=200, seed=5, ties="random")
    q1, h1 = train(g, cfg)
    q2, h2 = train(g, cfg)
    assert q1.tobytes() == q2.tobytes() and np.array_equal(h1.ret, h2.ret)
    q3, _ = train(g, dataclasses.replace(cfg, seed=6))
    assert q1.tobytes() != q3.tobytes()


def test_history_records(paper_grid):
    q, h = train(paper_grid, QLearningConfig())
    assert len(h.ret) == len(h.steps) == len(h.epsilon) == len(h.success) == 500
    assert np.all(h.steps == 1000)  # the block reading: every episode is 1000 steps
    assert h.success.dtype == bool and h.success[-100:].all()
    assert np.all((h.ret > 0) == h.success)
    _, h_try = train(paper_grid, QLearningConfig(episode="try", ties="random"))
    assert h_try.steps.max() <= 1000 and h_try.ret.max() == 1.0


@pytest.mark.parametrize("seed", range(0, 40, 3))
def test_paper_defaults_give_the_papers_route(paper_grid, seed):
    q, _ = train(paper_grid, QLearningConfig(seed=seed))
    assert greedy_route(paper_grid, q).names == PAPER_ROUTE


def test_learned_values_match_the_exact_optimum(paper_grid):
    q, _ = train(paper_grid, QLearningConfig())
    q_star = value_iteration(paper_grid, 0.99)
    assert q_star[0].max() == pytest.approx(0.99 ** 5)
    route_states = [paper_grid.state(c) for c in greedy_route(paper_grid, q).cells[:-1]]
    assert np.abs(q[route_states] - q_star[route_states]).max() < 1e-6


def test_value_iteration_route_has_bfs_length():
    rng = random.Random(2)
    for _ in range(20):
        g = Grid(random_rows(rng, rng.randint(2, 10), rng.randint(2, 10), 0.2))
        if g.shortest_length() is None:
            continue
        r = greedy_route(g, value_iteration(g))
        assert r.reached_goal and len(r.actions) == g.shortest_length()


def test_ladder():
    base = QLearningConfig()
    assert list(ladder(base, 128_000)) == [(500, "zero"), (500, "heuristic"), (2000, "heuristic"),
                                           (8000, "heuristic"), (32000, "heuristic"), (128000, "heuristic")]
    assert list(ladder(dataclasses.replace(base, init="optimistic"), 3000)) == [
        (500, "optimistic"), (500, "heuristic"), (2000, "heuristic"), (3000, "heuristic")]
    assert list(ladder(dataclasses.replace(base, init="heuristic"), 3000)) == [
        (500, "heuristic"), (2000, "heuristic"), (3000, "heuristic")]
    assert list(ladder(base, 100)) == [(100, "zero"), (100, "heuristic")]


def test_heuristic_start_is_an_upper_bound_of_the_optimum():
    rng = random.Random(4)
    for _ in range(30):
        g = Grid(random_rows(rng, rng.randint(2, 12), rng.randint(2, 12), 0.25))
        if g.shortest_length() is None:
            continue
        q0 = initial_q(g, QLearningConfig(init="heuristic"))
        q_star = value_iteration(g)
        assert np.all(q0 >= q_star - 1e-12)
        assert np.all(q0[g.terminal] == 0)
    # On an open map it is the optimum itself.
    g = Grid(("SFFF", "FFFF", "FFFG"))
    assert np.allclose(initial_q(g, QLearningConfig(init="heuristic")), value_iteration(g))


def test_fixed_budget_is_one_attempt(paper_grid):
    out = learn(paper_grid, QLearningConfig(), 3, 128_000)
    assert len(out.attempts) == 1 and out.attempts[0].episodes == 3


def test_episode_lengths_auto_and_explicit():
    from gridwalk.config import RunConfig, validate
    from gridwalk.pipeline import learner_config

    paper = Grid(BUILTIN_MAPS["4x4"])
    long = Grid(("S" + "F" * 299 + "G",))
    cfg = validate(RunConfig(map="4x4"))
    lc = learner_config(cfg, paper)
    assert (lc.max_steps, lc.time_limit, lc.episode) == (1000, 100, "block")  # the paper's
    lc = learner_config(cfg, long)
    assert (lc.max_steps, lc.time_limit) == (1200, 1200)  # one try must be able to reach the goal
    lc = learner_config(validate(RunConfig(map="4x4", max_steps=50)), paper)
    assert (lc.max_steps, lc.time_limit) == (50, 50)  # explicit values are kept
    lc = learner_config(validate(RunConfig(map="4x4", episode="try")), paper)
    assert (lc.max_steps, lc.time_limit, lc.episode) == (1000, 1000, "try")
    lc = learner_config(validate(RunConfig(map="4x4", episode="try", time_limit=7)), paper)
    assert lc.time_limit == 1000  # no inner limit when an episode is one try
