"""gridwalk.env: GridWalk-v0 through gymnasium.make, check_env, render modes, and the Gymnasium-loop learner."""

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from gridwalk.grid import BUILTIN_MAPS, Grid
from gridwalk.learn.budget import directed
from gridwalk.learn.qlearning import QLearningConfig, train
from gridwalk.route import greedy_route

from samples import PAPER, PAPER_ROUTE

gym = pytest.importorskip("gymnasium")


def test_make_by_module_id_in_a_fresh_process_and_gridwalk_stays_free_of_gymnasium():
    script = (
        "import sys\n"
        "import gridwalk, gridwalk.cli, gridwalk.pipeline, gridwalk.batch, gridwalk.learn.budget\n"
        "assert 'gymnasium' not in sys.modules, 'import gridwalk pulled in gymnasium'\n"
        "import gymnasium\n"
        "env = gymnasium.make('gridwalk.env:GridWalk-v0', map='SFFF\\nFHFH\\nFFFH\\nHFFG', slippery=False)\n"
        "s, _ = env.reset(seed=0)\n"
        "print(s, env.step(1)[0], env.unwrapped.grid.shape, 'gridwalk/GridWalk-v0' in gymnasium.registry)\n"
    )
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["0", "4", "(4,", "4)", "True"]


@pytest.mark.parametrize("slippery", [False, True])
@pytest.mark.parametrize("render_mode", [None, "ansi", "rgb_array"])
def test_check_env(slippery, render_mode):
    from gymnasium.utils.env_checker import check_env

    import gridwalk.env  # noqa: F401

    env = gym.make("gridwalk/GridWalk-v0", map=list(BUILTIN_MAPS["8x8"]), slippery=slippery,
                   render_mode=render_mode, max_episode_steps=100)
    check_env(env.unwrapped, skip_render_check=render_mode is None)


def test_map_forms_and_render(tmp_path):
    from gridwalk.env import GridWalkEnv

    (tmp_path / "m.txt").write_text("\n".join(PAPER) + "\n")
    envs = [GridWalkEnv(map=str(tmp_path / "m.txt")), GridWalkEnv(map="4x4"), GridWalkEnv(map=PAPER),
            GridWalkEnv(map="\n".join(PAPER))]
    assert all(e.grid.rows == PAPER for e in envs)
    env = GridWalkEnv(map="4x4", render_mode="ansi")
    env.reset(seed=1)
    env.step(1)
    text = env.render()
    assert text.splitlines()[0] == "(Down)" and "\x1b[41mF\x1b[0m" in text.splitlines()[2]
    env = GridWalkEnv(map="4x4", render_mode="rgb_array")
    env.reset(seed=1)
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.shape == (128, 128, 3)
    assert tuple(frame[16, 16]) == (203, 67, 53)  # the agent on S
    big = GridWalkEnv(map=("S" + "F" * 2047, "F" * 2047 + "G"), render_mode="rgb_array")
    big.reset(seed=0)
    assert big.render().shape == (2, 2048, 3)  # one pixel a cell on a wide map, not a giant frame
    s, _ = env.reset(options={"state": 9})
    assert s == 9
    with pytest.raises(ValueError):
        env.reset(options={"state": 5})  # a hole
    with pytest.raises(Exception, match="cannot be reached"):
        GridWalkEnv(map=("SH", "HG"))


def test_gymnasium_loop_learner_gives_the_paper_route_with_the_kernels_q_table():
    from gridwalk.learn.gym_loop import gym_chunk

    g = Grid(PAPER)
    cfg = QLearningConfig(episodes=60)  # the paper's learner; 60 blocks suffice for the route
    q_gym, h_gym = train(g, cfg, gym_chunk)
    assert greedy_route(g, q_gym).names == PAPER_ROUTE
    q, h = train(g, cfg)
    assert q_gym.tobytes() == q.tobytes()  # identical work: the same random numbers, the same updates
    assert all(np.array_equal(a, b) for a, b in zip(dataclasses.astuple(h_gym), dataclasses.astuple(h)))


@pytest.mark.parametrize("cfg", [
    QLearningConfig(episodes=4, ties="random", seed=3, time_limit=37),
    directed(QLearningConfig(episodes=6, time_limit=40)),
    QLearningConfig(episodes=3, episode="try", init="optimistic", ties="random"),
])
def test_gymnasium_loop_equals_the_kernel_bit_for_bit(cfg):
    from gridwalk.learn.gym_loop import gym_chunk

    g = Grid(BUILTIN_MAPS["8x8"])
    assert train(g, cfg, gym_chunk)[0].tobytes() == train(g, cfg)[0].tobytes()


def test_learner_gymnasium_through_the_cli(tmp_path, monkeypatch):
    from gridwalk.cli import main

    monkeypatch.chdir(tmp_path)
    assert main(["run", "--map", "4x4", "--learner", "gymnasium", "--episodes", "60", "--out", "g"]) == 0
    assert main(["run", "--map", "4x4", "--episodes", "60", "--out", "c"]) == 0
    assert (tmp_path / "g" / "q_table.npy").read_bytes() == (tmp_path / "c" / "q_table.npy").read_bytes()
    assert 'learner = "gymnasium"' in (tmp_path / "g" / "config.toml").read_text()
