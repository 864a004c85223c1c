"""The layouts of the pipeline's recordings: which episodes each ``.rrd`` holds, in which tabs and views.

Each function writes one file with :class:`gptd3.viz.recording.Recording` (the entity paths and views are
described there): stage 1's tracking episodes, stage 2's formations, the evaluate stage's hardest plant.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gptd3.core.config import FormationConfig, ScenarioConfig
from gptd3.viz import palette
from gptd3.viz.recording import RECORD_STRIDE_DEFAULT, Floor, Recording, _rgba, color, plot, top_down

BACKEND_TITLES = {"gp": "GP model", "plant": "true plant", "kinematic": "kinematic plant", "nominal": "nominal model"}


def _start_label(start) -> str:
    return start if isinstance(start, str) else "start_" + "_".join(f"{v:g}" for v in start[:2])


def _start_title(start, scenario: ScenarioConfig) -> str:
    pose = scenario.starts[start] if isinstance(start, str) else start
    return f"from ({pose[0]:g}, {pose[1]:g})"


def _scene(rec: Recording, leader_pos: np.ndarray, *poses: np.ndarray) -> tuple[np.ndarray, Floor]:
    """The part every layout shares: the recorded steps, the floor framing the leader and ``poses``, the
    scale bar and the leader's body (its heading follows its motion). Returns the steps and the floor."""
    k = np.arange(0, len(leader_pos), RECORD_STRIDE_DEFAULT)
    heading = np.unwrap(np.arctan2(*np.gradient(leader_pos, axis=0)[:, ::-1].T))
    floor = Floor.around(leader_pos, *(p[..., :2] for p in poses))
    rec.scale_bar(floor.scale_origin)
    rec.body("world/leader", k, np.column_stack([leader_pos, heading])[k], color("leader"))
    return k, floor


def record_tracking(
    rows: list[dict], scenario: ScenarioConfig, path: Path, name: str = "stage1", titles: dict[str, str] | None = None
) -> None:
    """Stage-1 episodes into one ``.rrd`` (see :func:`tracking_layout`, which ``titles`` goes to)."""
    with Recording(path, name) as rec:
        tracking_layout(rec, rows, scenario, titles)


def _shaded(rows: list[dict], key: str) -> dict[str, str]:
    """Run name -> colour: each family's colour, its runs as shades of it."""
    out: dict[str, str] = {}
    runs: dict[str, list[str]] = {}
    for r in rows:
        runs.setdefault(r["family"], [])
        if r[key] not in runs[r["family"]]:
            runs[r["family"]].append(r[key])
    for fam, names in runs.items():
        out.update(zip(names, palette.shades(fam, len(names)), strict=True))
    return out


def tracking_layout(
    rec: Recording, rows: list[dict], scenario: ScenarioConfig, titles: dict[str, str] | None = None
) -> None:
    """Stage-1 episodes: one tab per backend, a top-down view and an error plot per start.

    ``rows``: episode rows of :func:`gptd3.evaluation.tracking_rollouts.evaluate` with traces; the first noise
    realisation of each controller is recorded. ``titles``: tab titles of ``backend`` keys that are not
    backends (entity paths need plain names, tab titles may read ``N = 100``).
    """
    titles = {**BACKEND_TITLES, **(titles or {})}
    rows = [r for r in rows if r["episode"] == 0]  # one noise realisation per controller is enough to look at
    k, floor = _scene(rec, rows[0]["trace"]["target"], *(r["trace"]["pose"] for r in rows))
    shade = _shaded(rows, "controller")
    tabs: dict[str, list] = {}
    for r in rows:
        run = f"{_start_label(r['start'])}/{r['backend']}"
        tr, c = r["trace"], _rgba(shade[r["controller"]])
        rec.body(f"world/{run}/{r['controller']}", k, tr["pose"][k], c)
        rec.scalars(f"metrics/error/{run}/{r['controller']}", k, tr["e_d"][k], c, name=r["controller"])
        views = tabs.setdefault(titles.get(r["backend"], r["backend"]), [])
        title = f"{_start_title(r['start'], scenario)} · {titles.get(r['backend'], r['backend'])}"
        if all(v.name != title for v in views):
            views.append(top_down(title, ["world/leader/**", f"world/{run}/**"], floor))
            views.append(plot(f"position error (m) {title}", f"metrics/error/{run}", scenario.episode_steps))
    rec.blueprint(list(tabs.items()))


def _links(pose: np.ndarray) -> np.ndarray:
    """Segments between every pair of followers: ``(T, N, 3)`` poses -> ``(T, pairs, 2, 2)``."""
    n = pose.shape[1]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    return np.stack([np.stack([pose[:, i, :2], pose[:, j, :2]], axis=1) for i, j in pairs], axis=1)


def _formation_run(rec: Recording, run: str, method: str, tr: dict, names: list[str], k: np.ndarray) -> None:
    """One formation episode: the followers in shades of the method's colour, slot targets, links and the
    errors (each follower's e_d, and the mean e_c)."""
    shades = palette.shades(method, len(names))
    for i, a in enumerate(names):
        c = _rgba(shades[i])
        rec.body(f"world/{run}/{a}", k, tr["pose"][k, i], c)
        rec.points(f"world/{run}/{a}/target", k, tr["target"][k, i], (*c[:3], 110), radius=0.012)
        rec.scalars(f"metrics/formation/{run}/e_d_{a}", k, tr["e_d"][k, i], c, name=f"e_d {a}")
    rec.links(f"world/{run}/links", k, _links(tr["pose"][k]))
    rec.scalars(
        f"metrics/formation/{run}/e_c_mean", k, tr["e_c"][k].mean(axis=1), color(method), name="mean e_c", width=3.0
    )


def record_formation(
    rows: list[dict], scenario: ScenarioConfig, formation: FormationConfig, path: Path, name: str = "stage2"
) -> None:
    """The first run of every method on each backend: one tab per backend (a view and a plot per method)."""
    shown: dict = {}
    for r in rows:
        if r["episode"] == 0:
            shown.setdefault((r["method"], r["backend"]), r)
    names = list(formation.slots_m)
    tabs: dict[str, list] = {}
    with Recording(path, name) as rec:
        k, floor = _scene(rec, rows[0]["trace"]["leader"], *(r["trace"]["pose"] for r in shown.values()))
        for (method, backend), r in shown.items():
            run = f"{backend}/{method}"
            _formation_run(rec, run, method, r["trace"], names, k)
            b = BACKEND_TITLES.get(backend, backend)
            tabs.setdefault(b, []).append(
                top_down(f"{method} ({r['run']}) · {b}", ["world/leader/**", f"world/{run}/**"], floor)
            )
            tabs.setdefault(f"{b} · errors", []).append(
                plot(f"errors (m) {method} ({r['run']}) · {b}", f"metrics/formation/{run}", scenario.episode_steps)
            )
        rec.blueprint(list(tabs.items()))


def record_hardest(
    scenario: ScenarioConfig,
    formation: FormationConfig,
    tracking_rows: list[dict],
    formation_rows: list[dict],
    path: Path,
) -> None:
    """The hardest robustness case in one recording: a stage-1 tab (both starts) and a stage-2 tab (every
    method). ``tracking_rows`` / ``formation_rows``: the episodes (with traces) the sweeps ran for it."""
    t_rows = [r for r in tracking_rows if r["episode"] == 0]
    first: dict = {}  # the first episode of every method
    for r in formation_rows:
        if r["episode"] == 0:
            first.setdefault(r["method"], r)
    f_rows = list(first.values())
    names = list(formation.slots_m)
    shade = _shaded(t_rows, "controller")
    s1_views, s2_views = [], []
    with Recording(path, "evaluate-hardest") as rec:
        k, floor = _scene(rec, t_rows[0]["trace"]["target"], *(r["trace"]["pose"] for r in t_rows + f_rows))
        for r in t_rows:
            run = f"stage1/{_start_label(r['start'])}"
            c = _rgba(shade[r["controller"]])
            rec.body(f"world/{run}/{r['controller']}", k, r["trace"]["pose"][k], c)
            rec.scalars(f"metrics/stage1/{run}/{r['controller']}", k, r["trace"]["e_d"][k], c, name=r["controller"])
            title = f"stage 1 {_start_title(r['start'], scenario)} · hardest plant"
            if all(v.name != title for v in s1_views):
                s1_views.append(top_down(title, ["world/leader/**", f"world/{run}/**"], floor))
                s1_views.append(plot(f"position error (m) {title}", f"metrics/stage1/{run}", scenario.episode_steps))
        for r in f_rows:
            run = f"stage2/{r['method']}"
            _formation_run(rec, run, r["method"], r["trace"], names, k)
            title = f"stage 2 {r['method']} · hardest plant"
            s2_views.append(top_down(title, ["world/leader/**", f"world/{run}/**"], floor))
            s2_views.append(plot(f"errors (m) {title}", f"metrics/formation/{run}", scenario.episode_steps))
        rec.blueprint([("stage 1", s1_views), ("stage 2", s2_views)])
