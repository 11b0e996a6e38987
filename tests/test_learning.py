import dataclasses
import random

import numpy as np
import pytest

from gridwalk.grid import BUILTIN_MAPS, Grid
from gridwalk.learn.budget import checkpoints, directed, ladder, learn
from gridwalk.learn.exact import exact_q, value_iteration
from gridwalk.learn.qlearning import (QLearningConfig, concat, epsilon_schedule, initial_q, start_state, train,
                                      train_chunk, train_reference)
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
    {"init": "heuristic", "time_limit": 30, "alpha": 1.0, "eps_max": 0.0, "eps_min": 0.0, "replay": True,
     "restart_where_fell": True},
    {"ties": "random", "replay": True, "restart_where_fell": True, "time_limit": 17, "max_steps": 100},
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
    steps = [(n, c.init, c.alpha, c.eps_max, cont) for n, c, cont in ladder(base, 128_000)]
    # The paper's learner first, then one directed attempt that keeps learning up to the cap.
    assert steps == [(500, "zero", 0.1, 1.0, False), (128_000, "heuristic", 1.0, 0.0, True)]
    assert [n for n, _, _ in ladder(base, 100)] == [100, 100]
    d = directed(base)
    assert [(n, c, cont) for n, c, cont in ladder(d, 3000)] == [(3000, d, True)]  # nothing to try twice
    slippery = [(n, c.init, c.alpha, cont) for n, c, cont in ladder(base, 9000, slippery=True)]
    assert slippery == [(500, "zero", 0.1, False), (500, "heuristic", 0.1, False), (2000, "heuristic", 0.1, False),
                        (8000, "heuristic", 0.1, False), (9000, "heuristic", 0.1, False)]
    h = dataclasses.replace(base, init="heuristic")
    assert [n for n, _, _ in ladder(h, 3000, slippery=True)] == [500, 2000, 3000]
    assert list(checkpoints(600)) == [50, 100, 150, 200, 250, 300, 350, 400, 450, 506, 569, 600]


def test_chunks_in_a_row_equal_one_long_run():
    g = Grid(BUILTIN_MAPS["8x8"])
    cfg = QLearningConfig(episodes=40, seed=3, ties="random")
    q1, h1 = train(g, cfg)
    q2, rng = start_state(g, cfg)
    parts = [train_chunk(g, cfg, q2, rng, a, b - a) for a, b in ((0, 7), (7, 8), (8, 40))]
    h2 = concat(parts)
    assert q1.tobytes() == q2.tobytes()
    for a, b in zip(dataclasses.astuple(h1), dataclasses.astuple(h2)):
        assert np.array_equal(a, b)


def test_directed_learner_solves_a_big_map_in_one_attempt():
    rng = random.Random(8)
    g = Grid(random_rows(rng, 96, 96, 0.25))
    while g.shortest_length() is None or g.shortest_length() < 60:
        g = Grid(random_rows(rng, 96, 96, 0.25))
    out = learn(g, QLearningConfig(), "auto", 128_000)
    assert out.ok and [a.init for a in out.attempts] == ["zero", "heuristic"]
    assert out.learner == dataclasses.replace(directed(QLearningConfig()), episodes=out.attempts[-1].episodes)
    assert out.attempts[-1].episodes in set(checkpoints(128_000))
    assert len(out.history.ret) == out.attempts[-1].episodes and not out.history.epsilon.any()
    again = learn(g, QLearningConfig(), "auto", 128_000)
    assert again.q.tobytes() == out.q.tobytes()  # a pure function of the config


def test_exact_q_closed_form_equals_value_iteration():
    rng = random.Random(6)
    for _ in range(60):
        g = Grid(random_rows(rng, rng.randint(1, 12), rng.randint(2, 12), rng.uniform(0, 0.5)))
        for gamma in (0.99, 0.5, 0.0, 1.0):
            assert np.abs(exact_q(g, gamma) - value_iteration(g, gamma, max_sweeps=10_000)).max() < 1e-12
    g = Grid(BUILTIN_MAPS["4x4"], slippery=True)
    assert np.array_equal(exact_q(g), value_iteration(g))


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
