"""Section ``scenario``: what an episode is (time base, leader paths, test starts, when a run has settled)."""

from __future__ import annotations

from typing import Literal

from pydantic import Field, model_validator

from gptd3.core.config.base import EvalOnly, Flag, Int, Name, Num, Pair, Pose, Section, _cross, _keyed


class PathConfig(Section):
    """A leader path. Which fields matter depends on ``kind`` (the others are ignored)."""

    kind: Literal["circle", "line", "figure_eight", "sine"]
    """circle: counter-clockwise (or ``clockwise``), starting at the bottom (cx, cy - R) heading +x (-x).
    line: from center_m along heading_rad at speed_m_s. figure_eight: x = cx + R sin(phi),
    y = cy + (R/2) sin(2 phi). sine: the line, moved sideways by R sin(2 pi t / period) (a validation
    path only: no test drives it)."""
    center_m: Pair
    """Circle / figure-eight centre, or the start point of the line or sine (m)."""
    radius_m: Num(ge=0)
    """Circle radius, figure-eight half width R, sine amplitude (m)."""
    period_s: Num(gt=0)
    """Time for one lap of the circle or the figure-eight, or one wave of the sine (s)."""
    heading_rad: Num()
    """Direction of the line or sine (rad)."""
    speed_m_s: Num(ge=0)
    """Speed along the line, or the sine's speed along its axis (m/s)."""
    clockwise: Flag = False
    """Drive the circle clockwise (circles only)."""

    @model_validator(mode="after")
    def _shape(self) -> PathConfig:
        if self.kind in ("circle", "figure_eight", "sine") and self.radius_m <= 0:
            raise _cross("radius_m", f"> 0 for a {self.kind}", self.radius_m)
        if self.kind in ("line", "sine") and self.speed_m_s <= 0:
            raise _cross("speed_m_s", "> 0 for a line", self.speed_m_s)
        return self


class ScenarioConfig(Section):
    """Time base, leader path, test starts and the settling definition shared by every stage."""

    dt_s: Num(gt=0)
    """Physics step (s); metrics count physics steps k."""
    control_every: Int(gt=0)
    """Physics steps per control step (20 at dt 0.01 s: 5 Hz control)."""
    episode_steps: Int(gt=0)
    """Physics steps per episode (3000 = 30 s)."""
    settle_tol_m: Num(gt=0) = EvalOnly()
    """Settling tolerance (m): a run has settled at step k if its position error stays below this from k to
    the end of the episode ..."""
    settle_dwell_s: Num(ge=0) = EvalOnly()
    """... and that stretch lasts at least this long (s); otherwise it has not settled."""
    path: Name
    """Name of the leader path used by training and the paper scenarios (a key of ``paths``)."""
    paths: dict[str, PathConfig] = Field(min_length=1)
    """Available leader paths by name."""
    starts: dict[str, Pose] = EvalOnly()
    """Stage-1 test starts (x m, y m, theta rad) by name: ``origin`` and ``untrained``."""

    @property
    def control_dt_s(self) -> float:
        """Duration of one control step (s)."""
        return self.dt_s * self.control_every

    @property
    def control_steps(self) -> int:
        """Control steps per episode."""
        return self.episode_steps // self.control_every

    @property
    def settle_dwell_steps(self) -> int:
        """The dwell as a number of physics steps."""
        return round(self.settle_dwell_s / self.dt_s)

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioConfig:
        if self.path not in self.paths:
            raise _cross("path", f"one of {', '.join(self.paths)}", self.path)
        if self.episode_steps % self.control_every:
            raise _cross("episode_steps", f"a multiple of control_every ({self.control_every})", self.episode_steps)
        for name in ("origin", "untrained"):
            if name not in self.starts:
                raise _keyed(f"starts.{name}: missing key (the paper's two stage-1 test starts)")
        if self.settle_dwell_steps >= self.episode_steps:
            raise _cross(
                "settle_dwell_s",
                f"shorter than the episode ({self.episode_steps * self.dt_s:g} s)",
                self.settle_dwell_s,
            )
        return self
