"""One declaration per run setting (gridwalk.config.RunConfig) gives the flags, their help, the checks of flags and
TOML values alike, and the resolved config.toml."""
import dataclasses

import pytest
import tomli_w

from gridwalk.cli import build_parser
from gridwalk.config import SETTINGS, RunConfig, load_toml, resolve, to_toml_dict, validate
from gridwalk.errors import UserError
from gridwalk.learn.qlearning import QLearningConfig
from gridwalk.pipeline import learner_config


def _run_help() -> str:
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return " ".join(sub.choices["run"].format_help().split())


def test_every_setting_is_a_flag_with_its_default_in_the_help():
    text = _run_help()
    for f in SETTINGS:
        flag = "--" + f.name.replace("_", "-")
        assert flag in text, flag
        assert " ".join(f.metadata["help"].split()) in text, flag
        if f.default is not None:
            assert "default" in f.metadata["help"], f.name


def test_the_learner_defaults_are_the_learners():
    cfg = RunConfig()
    for f in dataclasses.fields(QLearningConfig):
        if f.name in ("episodes", "max_steps", "time_limit"):  # "auto" in a run, resolved per map
            continue
        assert getattr(cfg, f.name) == f.default, f.name


@pytest.mark.parametrize("key,value,message", [
    ("seed", "abc", "seed: 'abc' is not a whole number"),
    ("alpha", 0.0, "alpha: 0.0 is out of range (want (0.0, 1.0])"),
    ("ties", "last", "ties: 'last' is not one of first, random"),
    ("slippery", "maybe", "slippery: 'maybe' is not true or false"),
    ("forward_multiplier", "lots", "forward_multiplier: 'lots' is not a whole number"),
])
def test_a_toml_value_and_a_flag_are_checked_alike(tmp_path, key, value, message):
    path = tmp_path / "run.toml"
    path.write_text(tomli_w.dumps({"map": "4x4", key: value}))
    with pytest.raises(UserError) as from_file:
        resolve(str(path), {})
    with pytest.raises(UserError) as from_flag:
        resolve(None, {"map": "4x4", key: value if isinstance(value, str) else str(value)})
    assert str(from_file.value) == message
    assert str(from_flag.value).split(":")[0] == key


def test_the_resolved_config_reads_back_to_itself(tmp_path):
    cfg = validate(RunConfig(map="4x4", seed=7, episodes=800, slippery=True, cell_cm=40.0))
    path = tmp_path / "config.toml"
    path.write_text(tomli_w.dumps(to_toml_dict(cfg)))
    back = validate(RunConfig(**load_toml(str(path))))
    assert back == dataclasses.replace(cfg, map="4x4")
    with pytest.raises(UserError, match="unknown key 'sede'"):
        path.write_text('map = "4x4"\nsede = 1\n')
        load_toml(str(path))


def test_the_learner_takes_its_part_by_name(paper_grid):
    lc = learner_config(validate(RunConfig(map="4x4", episode="try", alpha=0.2, seed=3)), paper_grid)
    assert (lc.episode, lc.alpha, lc.seed) == ("try", 0.2, 3)
