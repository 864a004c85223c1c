"""params.yaml loads into frozen typed dataclasses; bad input fails with one line naming file and key."""

from __future__ import annotations

import copy
import dataclasses

import pytest
import yaml

from gptd3.config import ConfigError, load_config, parse_config, resolve_profile
from gptd3.plant import TruePlant


@pytest.fixture()
def raw(repo):
    data = yaml.safe_load((repo / "params.yaml").read_text())
    data.pop("profiles")
    return data


def _err(raw, mutate) -> str:
    d = copy.deepcopy(raw)
    mutate(d)
    with pytest.raises(ConfigError) as exc:
        parse_config(d, "params.yaml")
    msg = str(exc.value)
    assert "\n" not in msg, "errors must be one line"
    assert msg.startswith("params.yaml: ")
    return msg


def test_default_loads_frozen(cfg):
    assert cfg.robot.wheel_limit_rad_s == 50.0
    assert cfg.data.n_samples == 200
    assert cfg.robot_names[0] == "leader" and len(cfg.robot_names) == 5
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.robot.wheel_radius_m = 1.0  # type: ignore[misc]
    assert cfg.scenario.control_steps == 150


def test_smoke_profile_only_shrinks_budgets(cfg, smoke_cfg):
    assert smoke_cfg.profile == "smoke"
    assert smoke_cfg.gp.iterations < cfg.gp.iterations
    # the scenario and the plant are the same: smoke runs the same code path
    assert smoke_cfg.scenario == cfg.scenario and smoke_cfg.plant == cfg.plant and smoke_cfg.robot == cfg.robot


def test_auto_profile_follows_ci(monkeypatch):
    monkeypatch.setenv("CI", "true")
    assert resolve_profile("auto") == "smoke"
    monkeypatch.setenv("CI", "")
    assert resolve_profile("auto") == "default"
    monkeypatch.delenv("CI")
    assert resolve_profile("auto") == "default"


def test_unknown_key(raw):
    msg = _err(raw, lambda d: d["data"].update(n_sample=3))
    assert "data.n_sample: unknown key" in msg


def test_unknown_section(raw):
    assert "stage9: unknown section" in _err(raw, lambda d: d.update(stage9={}))


def test_missing_key(raw):
    assert "gp.iterations: missing key" in _err(raw, lambda d: d["gp"].pop("iterations"))


def test_wrong_type(raw):
    msg = _err(raw, lambda d: d["data"].update(n_samples="many"))
    assert "data.n_samples: expected an integer" in msg and '"many"' in msg
    assert "gp.ard: expected true or false" in _err(raw, lambda d: d["gp"].update(ard=1))


def test_out_of_range(raw):
    assert "data.n_samples: expected an integer > 0, got -5" in _err(raw, lambda d: d["data"].update(n_samples=-5))
    assert "plant.speed_noise_frac: expected a number >= 0" in _err(
        raw, lambda d: d["plant"].update(speed_noise_frac=-0.1)
    )
    assert "robot.wheel_limit_rad_s: expected a number > 0, got 0" in _err(
        raw, lambda d: d["robot"].update(wheel_limit_rad_s=0)
    )
    msg = _err(raw, lambda d: d["plant"]["robots"]["follower_2"].update(gain=[0.9]))
    assert "plant.robots.follower_2.gain: expected a list of 2 numbers" in msg


def test_cross_section_checks(raw):
    assert "scenario.path: expected one of" in _err(raw, lambda d: d["scenario"].update(path="spiral"))
    msg = _err(raw, lambda d: d["scenario"].update(episode_steps=3001))
    assert "scenario.episode_steps: expected a multiple of control_every" in msg


def test_unknown_robot_name(cfg):
    with pytest.raises(ConfigError, match=r"robot name: expected a robot listed under plant.robots .*follower_9"):
        TruePlant(cfg, ["follower_9"])


def test_profile_errors(tmp_path, repo):
    p = tmp_path / "params.yaml"
    text = (repo / "params.yaml").read_text()
    p.write_text(text)
    with pytest.raises(ConfigError, match="profiles.huge: unknown profile"):
        load_config(p, "huge")
    p.write_text(text.replace("      iterations: 80", "      iteration: 80"))
    with pytest.raises(ConfigError, match=r"profiles.smoke.gp.iteration: unknown key"):
        load_config(p, "smoke")
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.yaml")
    p.write_text("robot: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)


def test_to_dict_round_trips(cfg):
    d = cfg.to_dict()
    again = parse_config({k: d[k] for k in d if k not in ("profile", "source")})
    assert again == dataclasses.replace(cfg, profile="default", source="params.yaml")


def test_stage_sections_are_checked(raw):
    msg = _err(raw, lambda d: d["stage1"].update(eval_robot="follower_9"))
    assert "stage1.eval_robot: expected a robot listed under plant.robots" in msg and "follower_9" in msg
    msg = _err(raw, lambda d: d["stage1"].update(train_robots=["follower_1", "robot_x"]))
    assert "stage1.train_robots[1]: expected a robot listed under plant.robots" in msg
    assert "stage2.seeds: expected stage-1 seeds" in _err(raw, lambda d: d["stage2"].update(seeds=[0, 9]))
    assert "stage1.checkpoint_every: expected a multiple of the episode length" in _err(
        raw, lambda d: d["stage1"].update(checkpoint_every=1000)
    )
    assert "evaluate.paths[1]: expected one of" in _err(raw, lambda d: d["evaluate"].update(paths=["circle", "spiral"]))
    assert "stage1.reward.variant: expected one of literal, dense, distance" in _err(
        raw, lambda d: d["stage1"]["reward"].update(variant="shaped")
    )
    assert "stage1.td3.gamma: expected a number > 0 and <= 1, got 1.5" in _err(
        raw, lambda d: d["stage1"]["td3"].update(gamma=1.5)
    )
    msg = _err(raw, lambda d: d["formation"]["starts"].pop("follower_4"))
    assert "formation.starts: expected the same followers as formation.slots_m" in msg
    msg = _err(raw, lambda d: d["stage1"]["train_starts"].update(x_range_m=[2.0, 1.0]))
    assert "stage1.train_starts: x_range_m: expected [low, high] with low < high" in msg
