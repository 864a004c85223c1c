"""Every file a stage reads is checked before use: a bad one ends in one InputError line naming the file, the
fault and the command that rebuilds it, and the stage writes nothing.

Each bad file is made from a tiny valid one (a few samples per robot by the project's own functions, a GP
of a few iterations, a TD3 of an untrained small network), then corrupted; no stage trains anything.
"""

from __future__ import annotations

import io
import zipfile

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch
from stable_baselines3 import TD3

from gptd3.agents import parts
from gptd3.core.paths import InputError, Paths
from gptd3.models import gp as gp_mod
from gptd3.rl.saved import load_model
from gptd3.robot import data
from gptd3.stages import adapt as adapt_stage
from gptd3.stages import common, fit_gp, train_stage1

N_PER_ROBOT = 6


@pytest.fixture(scope="module")
def tiny_samples(smoke_cfg) -> pd.DataFrame:
    """A few stage-01 samples per robot, by the stage-01 protocol."""
    rng = np.random.default_rng(0)
    return pd.concat(
        [data.robot_samples(parts.rig(smoke_cfg), name, rng, N_PER_ROBOT) for name in smoke_cfg.robot_names],
        ignore_index=True,
    )


@pytest.fixture(scope="module")
def tiny_test_set(smoke_cfg) -> pd.DataFrame:
    """A valid held-out table of the stage-01 columns on a 2 x 2 command grid (the values need not be true)."""
    u = data.command_grid(smoke_cfg.data, 2)
    cols = {c: np.linspace(0.1, 0.4, len(u)) for c in data.TEST_COLUMNS[3:]}
    return pd.concat(
        [pd.DataFrame({"robot": r, "u_l": u[:, 0], "u_r": u[:, 1], **cols}) for r in smoke_cfg.robot_names],
        ignore_index=True,
    )[list(data.TEST_COLUMNS)]


@pytest.fixture
def root(tmp_path, tiny_samples, tiny_test_set) -> Paths:
    """A temp root holding a valid ``data/``."""
    paths = Paths(tmp_path)
    common.write_csv(tiny_samples, paths.samples)
    common.write_csv(tiny_test_set, paths.test_set)
    return paths


@pytest.fixture(scope="module")
def tiny_gps(smoke_cfg, tiny_samples):
    g = smoke_cfg.gp.model_copy(update={"iterations": 2})
    return gp_mod.fit_all(tiny_samples, g, smoke_cfg.robot_names)[0]


def one_line(exc: pytest.ExceptionInfo, path, *faults: str, stage: str) -> str:
    msg = str(exc.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: "), msg
    for f in faults:
        assert f in msg, msg
    assert f"(rerun the {stage} stage: `python -m gptd3.run {stage} --root " in msg, msg
    return msg


def test_the_schemas_have_the_columns_stage_01_writes():
    assert tuple(common.SAMPLE_COLUMNS) == data.SAMPLE_COLUMNS
    assert tuple(common.TEST_COLUMNS) == data.TEST_COLUMNS


def test_a_valid_table_reads_as_pandas_parses_it(smoke_cfg, root, tiny_samples):
    got = common.read_samples(smoke_cfg, root)
    pd.testing.assert_frame_equal(got, pd.read_csv(root.samples))  # no re-parsing: the same floats as before
    assert np.allclose(got[["u_l", "u_r"]].to_numpy(), tiny_samples[["u_l", "u_r"]].to_numpy())
    assert len(common.read_test_set(smoke_cfg, root)) == 4 * len(smoke_cfg.robot_names)


def _nan(df):
    df = df.copy()
    df.loc[17, "v_meas"] = np.nan
    return df


def _word(df):
    df = df.astype({"u_l": object})
    df.loc[17, "u_l"] = "abc"
    return df


def _inf(df):
    df = df.copy()
    df.loc[17, "x"] = np.inf
    return df


def _bad_robot(df):
    df = df.copy()
    df.loc[17, "robot"] = "follower_9"
    return df


def _fraction(df):
    df = df.astype({"sample": float})
    df.loc[17, "sample"] = 0.5
    return df


BAD_SAMPLES = {
    "nan": (_nan, ["column 'v_meas' row 17 (line 19): expected a finite number, got NaN"]),
    "word": (_word, ["column 'u_l' row 17 (line 19): expected a finite number, got 'abc'"]),
    "inf": (_inf, ["column 'x' row 17 (line 19): expected a finite number, got inf"]),
    "missing column": (
        lambda df: df.drop(columns="omega_meas"),
        ["missing column 'omega_meas' (expected columns robot, sample, "],
    ),
    "robot rows": (lambda df: df[df["robot"] != "follower_2"], ["no rows for robot 'follower_2'"]),
    "unknown robot": (_bad_robot, ["column 'robot' row 17", "expected one of 'leader', ", "got 'follower_9'"]),
    "fraction": (_fraction, ["column 'sample' row 17 (line 19): expected an integer, got 0.5"]),
    "header only": (lambda df: df.iloc[:0], ["no rows (expected a header and rows"]),
}


@pytest.mark.parametrize("case", list(BAD_SAMPLES))
def test_fit_gp_stops_on_bad_samples_in_one_line(smoke_cfg, root, tiny_samples, case):
    corrupt, faults = BAD_SAMPLES[case]
    common.write_csv(corrupt(tiny_samples), root.samples)
    with pytest.raises(InputError) as exc:
        fit_gp.run(smoke_cfg, root)
    one_line(exc, root.samples, *faults, stage="synthesize")
    assert not root.gp_dir.exists() and not root.metric("gp").exists()


@pytest.mark.parametrize(
    ("text", "fault"),
    [("", "empty file (expected a header and rows)"), ('robot,"u_l\n', "not a readable CSV table (")],
)
def test_fit_gp_stops_on_an_empty_or_broken_csv(smoke_cfg, root, text, fault):
    root.samples.write_text(text)
    with pytest.raises(InputError) as exc:
        fit_gp.run(smoke_cfg, root)
    one_line(exc, root.samples, fault, stage="synthesize")
    assert not root.gp_dir.exists() and not root.metric("gp").exists()


def test_fit_gp_checks_the_test_set_before_fitting(smoke_cfg, root, tiny_test_set):
    bad = tiny_test_set.copy()
    bad.loc[2, "omega_true"] = np.nan
    common.write_csv(bad, root.test_set)
    with pytest.raises(InputError) as exc:
        fit_gp.run(smoke_cfg, root)
    one_line(exc, root.test_set, "column 'omega_true' row 2 (line 4): expected a finite number", stage="synthesize")
    assert not root.gp_dir.exists()


def test_the_adapt_stage_reads_samples_through_the_checked_reader(smoke_cfg, root, tiny_samples):
    robot = smoke_cfg.stage1.eval_robot
    common.write_csv(tiny_samples[tiny_samples["robot"] != robot], root.samples)
    with pytest.raises(InputError) as exc:
        adapt_stage.run(smoke_cfg, root)
    one_line(exc, root.samples, f"no rows for robot {robot!r}", stage="synthesize")
    assert not (root.root / "models").exists()


# ---------------------------------------------------------------------------------------------- GP models
def test_train_stage1_stops_on_a_truncated_gp_file(smoke_cfg, root, tiny_gps):
    gp_mod.save_models(tiny_gps, root.gp_models)
    raw = root.gp_models.read_bytes()
    root.gp_models.write_bytes(raw[: len(raw) // 2])
    with pytest.raises(InputError) as exc:
        train_stage1.run(smoke_cfg, root)
    one_line(exc, root.gp_models, "truncated or corrupt, torch.load fails (", stage="fit_gp")
    assert not root.stage1_dir.exists() and not root.checkpoints.exists() and not root.metric("stage1").exists()


@pytest.mark.parametrize(
    ("corrupt", "fault"),
    [
        (lambda s: s.pop("follower_2"), "no GP for robot 'follower_2' (it holds 'leader', "),
        (lambda s: s["leader"].pop("y_std"), "robot 'leader': missing tensor 'y_std'"),
        (lambda s: s["leader"].update(train_x=s["leader"]["train_x"][:, :1]), "'train_x': expected shape (N, 2 or 4)"),
        (lambda s: s["leader"]["x_mean"].fill_(float("nan")), "robot 'leader': tensor 'x_mean': expected finite"),
    ],
)
def test_a_gp_state_without_its_parts_is_refused(smoke_cfg, tmp_path, tiny_gps, corrupt, fault):
    path = Paths(tmp_path).gp_models
    state = {name: m.state() for name, m in tiny_gps.items()}
    corrupt(state)
    path.parent.mkdir(parents=True)
    torch.save(state, path)
    with pytest.raises(InputError) as exc:
        gp_mod.load_models(path, smoke_cfg.robot_names)
    one_line(exc, path, fault, stage="fit_gp")


def test_a_gp_file_of_other_objects_is_refused(tmp_path):
    path = Paths(tmp_path).gp_models
    path.parent.mkdir(parents=True)
    torch.save({"leader": np.zeros(3)}, path)
    with pytest.raises(InputError) as exc:
        gp_mod.load_models(path)
    one_line(exc, path, "holds objects other than plain tensors", stage="fit_gp")


# ---------------------------------------------------------------------------------------------- policy zips
@pytest.fixture(scope="module")
def model_zip(tmp_path_factory) -> bytes:
    """A valid stable-baselines3 TD3 zip (an untrained small network)."""
    path = tmp_path_factory.mktemp("zip") / "td3.zip"
    TD3("MlpPolicy", gym.make("Pendulum-v1"), policy_kwargs={"net_arch": [4]}, buffer_size=10).save(path)
    return path.read_bytes()


def _rezip(raw: bytes, drop: str = "", replace: dict | None = None) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(io.BytesIO(raw)) as zin, zipfile.ZipFile(buf, "w") as zout:
        for name in zin.namelist():
            if name != drop:
                zout.writestr(name, (replace or {}).get(name, zin.read(name)))
    return buf.getvalue()


def _foreign_zip(_raw: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("readme.txt", "not a model")
    return buf.getvalue()


BAD_ZIPS = {
    "random bytes": (lambda raw: np.random.default_rng(0).bytes(2000), "not a zip archive"),
    "foreign zip": (_foreign_zip, "a zip without 'data'"),
    "no policy.pth": (lambda raw: _rezip(raw, drop="policy.pth"), "a zip without 'policy.pth'"),
    "truncated": (lambda raw: raw[: len(raw) // 2], "truncated, or not a stable-baselines3 model"),
    "data not json": (lambda raw: _rezip(raw, replace={"data": b"{oops"}), "its 'data' member is not JSON"),
    "bad weights": (lambda raw: _rezip(raw, replace={"policy.pth": b"junk"}), "not a TD3 model that loads ("),
}


@pytest.mark.parametrize("case", list(BAD_ZIPS))
def test_a_policy_zip_that_is_not_ours_is_refused_in_one_line(tmp_path, model_zip, case):
    corrupt, fault = BAD_ZIPS[case]
    path = Paths(tmp_path).stage1_dir / "td3_1_s0.zip"
    path.parent.mkdir(parents=True)
    path.write_bytes(corrupt(model_zip))
    with pytest.raises(InputError) as exc:
        load_model(path)
    one_line(exc, path, fault, stage="train_stage1")


def test_a_valid_policy_zip_loads_as_the_policy_it_holds(tmp_path, model_zip):
    """The same actions as stable-baselines3's own loader gives the zip (not merely some policy)."""
    path = tmp_path / "td3.zip"
    path.write_bytes(model_zip)
    obs = np.random.default_rng(0).uniform(-1.0, 1.0, (5, 3)).astype(np.float32)
    ours, sb3 = load_model(path).predict(obs, deterministic=True)[0], TD3.load(path).predict(obs, deterministic=True)[0]
    assert ours.shape == (5, 1) and np.abs(ours).max() > 0  # an untrained net still acts
    np.testing.assert_array_equal(ours, sb3)
