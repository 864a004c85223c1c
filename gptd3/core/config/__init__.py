"""Typed, validated configuration loaded from ``params.yaml`` (pydantic v2 models).

``params.yaml`` is the single source of every number in the pipeline. It is read with ``yaml.safe_load``
into frozen pydantic models, one per section (no unknown keys; a field has no default unless leaving its key
out has a documented meaning, so a missing key fails). The checks are pydantic's own (strict types, bounds,
lengths, literals, model validators); :func:`~gptd3.core.config.base._message` words the first error as a
one-line :class:`ConfigError` naming the file, the dotted key, what was expected and what was found, e.g.
``params.yaml: data.n_samples: expected an integer > 0, got -5``.

Profiles: ``params.yaml`` may hold ``profiles: {NAME: {section: {key: value}}}``. A profile is a nested
override of budgets only (sample counts, training steps, seeds, which named conditions run); it is merged
over the defaults before validation, so it cannot introduce unknown keys either. A profile key set to null
(``~``) drops that entry of the defaults: how a profile runs fewer of the named conditions of a mapping
such as ``evaluate.robustness.changes``. ``profile="auto"`` picks ``smoke`` when the ``CI``
environment variable is set and ``default`` otherwise.

Fields that decide what a training job produces are in its checkpoint fingerprint (see
:func:`training_settings`); the few that only select or evaluate jobs are marked with :func:`EvalOnly`.

``python -m gptd3.core.config [params.yaml]`` validates the file in every profile and prints the first
error as one line (the pipeline runs this before anything else).

The modules, by the params.yaml sections they hold (every name is imported from this package):

- :mod:`~gptd3.core.config.base`: no section; the field types (``Num``, ``Int``, ``Pair``, ...,
  :func:`EvalOnly`), the :class:`Section` base, :class:`ConfigError` and the wording of errors.
- :mod:`~gptd3.core.config.robots`: ``robot`` and ``plant`` (the hidden robot builds and the simulator).
- :mod:`~gptd3.core.config.identification`: ``data`` (stage 01) and ``gp`` (stage 02).
- :mod:`~gptd3.core.config.episode`: ``scenario`` (time base, leader paths, test starts, settling).
- :mod:`~gptd3.core.config.stage1`: ``stage1`` (observation, training starts, reward, the training-dynamics
  variants, the validation set).
- :mod:`~gptd3.core.config.learner`: the TD3 settings of ``stage1.td3`` and ``stage2.td3``, and ``rl``.
- :mod:`~gptd3.core.config.baselines`: ``baselines`` (PID, Kanayama, GP-MPPI).
- :mod:`~gptd3.core.config.stage2`: ``formation`` and ``stage2``.
- :mod:`~gptd3.core.config.evaluation`: ``evaluate``, ``adapt`` and ``state_gp`` (stages 05 to 07).
- :mod:`~gptd3.core.config.config`: :class:`Config`, the whole file (with ``runner``), and the checks
  across sections.
- :mod:`~gptd3.core.config.loader`: reading the file, profiles, :func:`load_config`, :func:`with_overrides`,
  :func:`training_settings`, :func:`save_resolved` and the ``python -m`` check (``__main__``).
"""

from gptd3.core.config.base import (
    ConfigError,
    EvalOnly,
    Fixed,
    Flag,
    Int,
    List,
    Name,
    Names,
    Num,
    Pair,
    Pose,
    Section,
    Seeds,
    Workers,
)
from gptd3.core.config.baselines import BaselinesConfig, KanayamaConfig, MPPIConfig, PIDConfig
from gptd3.core.config.config import ROBOT_NAMES_HINT, SECTIONS, Config
from gptd3.core.config.episode import PathConfig, ScenarioConfig
from gptd3.core.config.evaluation import (
    AblationConfig,
    AdaptConfig,
    EvaluateConfig,
    Factors,
    GridConfig,
    PlantChange,
    RobustnessConfig,
    StateGPConfig,
)
from gptd3.core.config.identification import DataConfig, GPConfig
from gptd3.core.config.learner import RLConfig, TD3Config
from gptd3.core.config.loader import (
    load_config,
    main,
    parse_config,
    profiles_of,
    read_params,
    resolve_profile,
    save_resolved,
    training_settings,
    training_values,
    with_overrides,
)
from gptd3.core.config.robots import PhysicsConfig, PlantConfig, RobotBuildConfig, RobotConfig
from gptd3.core.config.stage1 import (
    TRAIN_DYNAMICS,
    ObservationConfig,
    RandomisationConfig,
    RewardConfig,
    Stage1Config,
    StartDistribution,
    ValidationConfig,
)
from gptd3.core.config.stage2 import FormationConfig, Stage2Config

__all__ = [
    "ROBOT_NAMES_HINT",
    "SECTIONS",
    "TRAIN_DYNAMICS",
    "AblationConfig",
    "AdaptConfig",
    "BaselinesConfig",
    "Config",
    "ConfigError",
    "DataConfig",
    "EvalOnly",
    "EvaluateConfig",
    "Factors",
    "Fixed",
    "Flag",
    "FormationConfig",
    "GPConfig",
    "GridConfig",
    "Int",
    "KanayamaConfig",
    "List",
    "MPPIConfig",
    "Name",
    "Names",
    "Num",
    "ObservationConfig",
    "PIDConfig",
    "Pair",
    "PathConfig",
    "PhysicsConfig",
    "PlantChange",
    "PlantConfig",
    "Pose",
    "RLConfig",
    "RandomisationConfig",
    "RewardConfig",
    "RobotBuildConfig",
    "RobotConfig",
    "RobustnessConfig",
    "ScenarioConfig",
    "Section",
    "Seeds",
    "Stage1Config",
    "Stage2Config",
    "StartDistribution",
    "StateGPConfig",
    "TD3Config",
    "ValidationConfig",
    "Workers",
    "load_config",
    "main",
    "parse_config",
    "profiles_of",
    "read_params",
    "resolve_profile",
    "save_resolved",
    "training_settings",
    "training_values",
    "with_overrides",
]
