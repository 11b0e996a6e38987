"""Our transition table and rewards equal Gymnasium's FrozenLake-v1, every state and action, both modes."""

import random

import pytest

from gridwalk.grid import BUILTIN_MAPS, Grid

from samples import random_rows

gym_fl = pytest.importorskip("gymnasium.envs.toy_text.frozen_lake")


def ours(grid: Grid, s: int, a: int):
    """Our table in Gymnasium's P[s][a] shape: [(prob, next, reward, terminated), ...]."""
    k = grid.next_state.shape[2]
    if grid.terminal[s]:
        return [(1.0, s, 0, True)]
    out = []
    for i in range(k):
        s2 = int(grid.next_state[s, a, i])
        out.append((1.0 / k, s2, int(grid.reward[s2]), bool(grid.terminal[s2])))
    return out


def maps():
    rng = random.Random(11)
    yield from BUILTIN_MAPS.values()
    yield ("SG",)
    yield ("S", "F", "G")
    for _ in range(25):
        yield random_rows(rng, rng.randint(1, 9), rng.randint(2, 9), rng.uniform(0, 0.4))


@pytest.mark.parametrize("slippery", [False, True])
def test_same_transitions_as_gymnasium(slippery):
    n = 0
    for rows in maps():
        env = gym_fl.FrozenLakeEnv(desc=[list(r) for r in rows], is_slippery=slippery)
        g = Grid(tuple(rows), slippery=slippery)
        assert g.n_states == env.observation_space.n
        for s in range(g.n_states):
            for a in range(4):
                want = [(pytest.approx(p), s2, int(r), bool(t)) for p, s2, r, t in env.P[s][a]]
                assert ours(g, s, a) == want, (rows, s, a)
                n += 1
        assert list(env.initial_state_distrib.nonzero()[0]) == [g.state(g.start)]
    assert n > 2000


def test_stepping_gymnasium_follows_our_table():
    """Deterministic mode through the public API: reset/step agree with the table."""
    import gymnasium as gym

    rows = BUILTIN_MAPS["8x8"]
    g = Grid(rows)
    env = gym.make("FrozenLake-v1", desc=list(rows), is_slippery=False)
    rng = random.Random(3)
    s, _ = env.reset(seed=0)
    for _ in range(3000):
        a = rng.randrange(4)
        s2, r, term, trunc, _ = env.step(a)
        assert s2 == g.next_state[s, a, 0]
        assert r == g.reward[s2] and term == g.terminal[s2]
        s = s2
        if term or trunc:
            s, _ = env.reset()


@pytest.mark.parametrize("slippery", [False, True])
def test_registered_env_steps_like_frozenlake(slippery):
    """GridWalk-v0 through gymnasium.make against FrozenLake-v1: same seed, same actions -> same everything."""
    import gymnasium as gym

    import gridwalk.env  # noqa: F401

    rng = random.Random(5)
    for i, rows in enumerate(maps()):
        # A Grid, not rows: some of these maps have no route, which the environment would refuse.
        ours_env = gym.make("gridwalk/GridWalk-v0", map=Grid(tuple(rows)), slippery=slippery,
                            max_episode_steps=100)
        theirs = gym.make("FrozenLake-v1", desc=[list(r) for r in rows], is_slippery=slippery,
                          max_episode_steps=100)
        a_obs, b_obs = ours_env.reset(seed=i), theirs.reset(seed=i)
        assert a_obs == b_obs
        for _ in range(300):
            act = rng.randrange(4)
            a, b = ours_env.step(act), theirs.step(act)
            assert a[:4] == b[:4] and a[4]["prob"] == pytest.approx(b[4]["prob"]), (rows, act)
            if a[2] or a[3]:
                assert ours_env.reset() == theirs.reset()
