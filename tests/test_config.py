"""params.yaml loads into frozen typed dataclasses; bad input fails with one line naming file and key."""

from __future__ import annotations

import copy
import typing

import pytest
import yaml
from pydantic import BaseModel, ValidationError

from gptd3.agents import parts
from gptd3.core.config import (
    Config,
    ConfigError,
    load_config,
    parse_config,
    resolve_profile,
    training_settings,
    with_overrides,
)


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


def test_default_loads_the_files_values_frozen(cfg, raw):
    """The default profile is the file's top level: its values (spot checks), its robots in the file's order."""
    assert cfg.robot.wheel_limit_rad_s == raw["robot"]["wheel_limit_rad_s"]
    assert cfg.data.n_samples == raw["data"]["n_samples"]
    assert cfg.stage1.reward.k_e == raw["stage1"]["reward"]["k_e"]
    assert cfg.robot_names == tuple(raw["plant"]["robots"])
    with pytest.raises(ValidationError, match="frozen"):
        cfg.robot.wheel_radius_m = 1.0  # type: ignore[misc]


def test_scenario_counts_control_steps_and_dwell_steps(cfg):
    """600 physics steps of 0.01 s at 5 Hz control are 30 control steps of 0.2 s; a 2.5 s dwell is 250
    physics steps, and a 0.3 s dwell at 0.1 s steps 3 (0.3 / 0.1 is 2.9999999999999996 in floating point)."""
    sc = with_overrides(
        cfg,
        {
            "scenario.dt_s": 0.01,
            "scenario.control_every": 20,
            "scenario.episode_steps": 600,
            "scenario.settle_dwell_s": 2.5,
        },
    ).scenario
    assert sc.control_steps == 30 and sc.control_dt_s == pytest.approx(0.2) and sc.settle_dwell_steps == 250
    coarse = with_overrides(cfg, {"scenario.dt_s": 0.1, "scenario.control_every": 2, "scenario.settle_dwell_s": 0.3})
    assert coarse.scenario.settle_dwell_steps == 3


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
    msg = _err(raw, lambda d: d["plant"]["robots"]["follower_2"].update(motor_strength=[0.9]))
    assert "plant.robots.follower_2.motor_strength: expected a list of 2 numbers" in msg
    assert "plant.backend: expected one of" in _err(raw, lambda d: d["plant"].update(backend="webots"))
    msg = _err(raw, lambda d: d["plant"]["physics"].update(timestep_s=0.003))
    assert "plant.physics.timestep_s: expected a divisor of scenario.dt_s (0.01 s), got 0.003" in msg
    msg = _err(raw, lambda d: d["plant"]["robots"]["leader"].update(wheel_friction_nm=[0.06, 1e-4]))
    assert "plant.robots.leader.wheel_friction_nm: expected < kv x strength x wheel limit" in msg
    msg = _err(raw, lambda d: d["plant"]["robots"]["leader"].update(torque_limit_nm=[5e-3, 1e-3]))
    assert "plant.robots.leader.torque_limit_nm: expected > what holding full speed needs" in msg
    assert "plant.physics.motor_kv_nm_s: expected a number > 0" in _err(
        raw, lambda d: d["plant"]["physics"].update(motor_kv_nm_s=-1e-3)
    )
    assert "plant.motors: expected one of" in _err(raw, lambda d: d["plant"].update(motors="fast"))
    msg = _err(raw, lambda d: d["plant"].update(chassis="skid"))
    assert msg.endswith('plant.chassis: expected one of webots, casters, got "skid"')
    msg = _err(raw, lambda d: d["evaluate"]["robustness"]["changes"]["tyre_-5%"].update(tyre_radius=[0.95, -1]))
    assert "evaluate.robustness.changes.tyre_-5%.tyre_radius: expected factors > 0" in msg


def test_cross_section_checks(raw):
    assert "scenario.path: expected one of" in _err(raw, lambda d: d["scenario"].update(path="spiral"))
    msg = _err(raw, lambda d: d["scenario"].update(episode_steps=3001))
    assert "scenario.episode_steps: expected a multiple of control_every" in msg


def test_a_profile_drops_named_entries_with_null(tmp_path, repo, cfg):
    """``key: ~`` in a profile removes that entry of the defaults (the rest merge as before); dropping a
    required key is the usual missing-key error, and a dropped key that does not exist is unknown."""
    text = (repo / "params.yaml").read_text()
    assert text.rstrip().splitlines()[-1].startswith("      ")  # the profiles mapping ends the file
    p = tmp_path / "params.yaml"
    p.write_text(text + "  thin:\n    evaluate: {robustness: {changes: {tyre_-5%: ~, swapped_builds: ~}}}\n")
    thin = load_config(p, "thin").evaluate.robustness.changes
    assert list(thin) == [k for k in cfg.evaluate.robustness.changes if k not in ("tyre_-5%", "swapped_builds")]
    assert all(thin[k] == cfg.evaluate.robustness.changes[k] for k in thin)
    p.write_text(text + "  thin:\n    gp: {iterations: ~}\n")
    with pytest.raises(ConfigError, match=r"gp.iterations: .*missing"):
        load_config(p, "thin")
    p.write_text(text + "  thin:\n    adapt: {changes: {no_such_change: ~}}\n")
    with pytest.raises(ConfigError, match=r"profiles.thin.adapt.changes.no_such_change: unknown key"):
        load_config(p, "thin")


def test_unknown_robot_name(cfg):
    with pytest.raises(ConfigError, match=r"robot name: expected a robot listed under plant.robots .*follower_9"):
        parts.kinematic_plant(cfg, ["follower_9"])


def test_profile_errors(tmp_path, repo):
    p = tmp_path / "params.yaml"
    text = (repo / "params.yaml").read_text()
    p.write_text(text)
    with pytest.raises(ConfigError, match="profiles.huge: unknown profile"):
        load_config(p, "huge")
    p.write_text(text.replace("      iterations: 40", "      iteration: 40"))
    with pytest.raises(ConfigError, match=r"profiles.smoke.gp.iteration: unknown key"):
        load_config(p, "smoke")
    with pytest.raises(ConfigError, match="file not found"):
        load_config(tmp_path / "nope.yaml")
    p.write_text("robot: [unclosed")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)


def test_to_dict_round_trips(cfg):
    d = cfg.to_dict()
    again = parse_config(d)
    assert again == cfg.model_copy(update={"profile": "default", "source": "params.yaml"})


def test_stage_sections_are_checked(raw):
    msg = _err(raw, lambda d: d["stage1"].update(eval_robot="follower_9"))
    assert "stage1.eval_robot: expected a robot listed under plant.robots" in msg and "follower_9" in msg
    msg = _err(raw, lambda d: d["stage1"].update(train_robots=["follower_1", "robot_x"]))
    assert "stage1.train_robots[1]: expected a robot listed under plant.robots" in msg
    not_stage1 = max(raw["stage1"]["seeds"]) + 1
    assert "stage2.seeds: expected stage-1 seeds" in _err(raw, lambda d: d["stage2"].update(seeds=[0, not_stage1]))
    assert "stage1.checkpoint_every: expected a multiple of the episode length" in _err(
        raw, lambda d: d["stage1"].update(checkpoint_every=1000)
    )
    assert "evaluate.paths[1]: expected one of" in _err(raw, lambda d: d["evaluate"].update(paths=["circle", "spiral"]))
    assert "evaluate.grid.plant_paths[0]: expected one of" in _err(
        raw, lambda d: d["evaluate"]["grid"].update(plant_paths=["spiral"])
    )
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


def test_new_limits_are_rejected(raw):
    """Values the hand-written validator let through: an action range above the wheel limit, a minibatch
    larger than the replay buffer."""
    assert "stage1.action_range: expected <= robot.wheel_limit_rad_s (50), got 60" in _err(
        raw, lambda d: d["stage1"].update(action_range=60.0)
    )
    assert "stage2.td3.batch_size: expected <= buffer_size (100), got 128" in _err(
        raw, lambda d: d["stage2"]["td3"].update(buffer_size=100)
    )


def test_messages_for_lists_bools_and_literals(raw):
    assert "stage1.seeds[1]: expected an integer >= 0, got -1" in _err(raw, lambda d: d["stage1"].update(seeds=[0, -1]))
    assert "stage1.seeds: expected a non-empty list of integers, got []" in _err(
        raw, lambda d: d["stage1"].update(seeds=[])
    )
    assert "data.hold_s: expected a number > 0, got true" in _err(raw, lambda d: d["data"].update(hold_s=True))
    assert "scenario.dt_s: expected a finite number" in _err(raw, lambda d: d["scenario"].update(dt_s=float("inf")))
    msg = _err(raw, lambda d: d["scenario"]["paths"]["line"].update(speed_m_s=0.0))
    assert "scenario.paths.line.speed_m_s: expected > 0 for a line, got 0" in msg
    assert "scenario.settle_dwell_s: expected shorter than the episode (10 s), got 12" in _err(
        raw, lambda d: d["scenario"].update(dt_s=0.01, control_every=20, episode_steps=1000, settle_dwell_s=12.0)
    )


def test_with_overrides_validates(cfg):
    before = cfg.stage1.reward.k_e
    again = with_overrides(cfg, {"stage1.reward.k_e": before + 2.0})
    assert again.stage1.reward.k_e == before + 2.0 and cfg.stage1.reward.k_e == before  # a copy; cfg unchanged
    with pytest.raises(ConfigError, match="stage1.reward.k_e: expected a number >= 0, got -1"):
        with_overrides(cfg, {"stage1.reward.k_e": -1.0})
    with pytest.raises(ConfigError, match="stage1.reward.k_q: unknown key"):
        with_overrides(cfg, {"stage1.reward.k_q": 1.0})


def test_training_settings_leave_out_eval_only_fields(cfg):
    """Fields that only select or evaluate jobs stay out of the fingerprint; everything else is in."""
    s = training_settings(cfg, ("scenario", "stage1"))
    assert {"seeds", "workers", "eval_robot", "eval_plant_episodes"}.isdisjoint(s["stage1"])
    assert {"checkpoint_every", "validation_episodes", "total_steps", "reward", "td3"} <= set(s["stage1"])
    assert {"settle_tol_m", "settle_dwell_s", "starts"}.isdisjoint(s["scenario"])
    moved = with_overrides(cfg, {"stage1.validation_episodes": 3})
    assert training_settings(moved, ("stage1",)) != training_settings(cfg, ("stage1",))
    assert training_settings(with_overrides(cfg, {"stage1.workers": 1}), ("stage1",)) == training_settings(
        cfg, ("stage1",)
    )


def test_adapt_finetune_grid_is_checked(raw):
    """``adapt.finetune_at`` names changes of ``adapt.changes`` and budgets of ``adapt.new_samples``."""
    msg = _err(raw, lambda d: d["adapt"]["finetune_at"].update(flat_tyre=[25]))
    assert "adapt.finetune_at.flat_tyre: expected one of adapt.changes (motor_one_0.7," in msg
    msg = _err(raw, lambda d: d["adapt"]["finetune_at"].update({"tyre_-5%": [30]}))
    assert "adapt.finetune_at.tyre_-5%: expected increasing budgets > 0 of adapt.new_samples, got [30]" in msg


def test_workers_and_learner_are_checked(cfg):
    """``workers`` takes "auto" or a whole number > 0; ``rl.backend`` names a learner."""
    for key in ("stage1.workers", "stage2.workers", "evaluate.workers", "adapt.workers"):
        assert with_overrides(cfg, {key: "auto"}) and with_overrides(cfg, {key: 3})
        for bad in (0, "many", 1.5, True):
            with pytest.raises(ConfigError, match=rf'{key}: expected "auto" or a whole number > 0'):
                with_overrides(cfg, {key: bad})
    with pytest.raises(ConfigError, match="rl.backend"):
        with_overrides(cfg, {"rl.backend": "jax"})


def _models_in(annotation) -> list[type[BaseModel]]:
    """The section models an annotation holds (directly, in a dict, tuple or union)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    return [m for arg in typing.get_args(annotation) for m in _models_in(arg)]


def test_every_field_has_a_docstring():
    """params.yaml's comments leave what a key means to the field docstrings, so every section and every
    field has one (a top-level section's field is documented by its class)."""
    todo, seen, missing = [Config], set(), []
    while todo:
        model = todo.pop()
        if model in seen:
            continue
        seen.add(model)
        if not model.__doc__ or model.__doc__ == BaseModel.__doc__:
            missing.append(model.__name__)
        for name, info in model.model_fields.items():
            sections = _models_in(info.annotation)
            if not info.description and not (model is Config and sections):
                missing.append(f"{model.__name__}.{name}")
            todo += sections
    assert len(seen) >= 30 and missing == []
