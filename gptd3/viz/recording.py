"""Rerun recordings of evaluated episodes: all Rerun logging of the project lives here.

Open a file with ``rerun reports/recordings/<file>.rrd`` (rerun-sdk 0.41; ``.rrd`` files are not
compatible across Rerun versions, so the SDK is pinned exactly).

What a reviewer sees: top-down views of the floor in metres, x to the right and y up as in the report's
figures, with a 0.1 m grid and a 1 m scale bar; each robot as a disc of its true size (the Khepera's 55 mm)
with a heading arrow; paths and formation links thick enough to see at the default zoom; one colour per
controller family or formation method, with its seeds (or followers) as shades of it; no labels over
the robots (the view titles and plot legends name the runs); at most six views per tab; error plots,
one per scenario, that open on the whole episode.

Entity-path schema::

    world/scale                   the 1 m scale bar (static)
    world/leader                  the leader's body over time (disc), with world/leader/heading, /path
    world/<run>/<robot>           a robot's body over time, with <robot>/heading and its whole <robot>/path
    world/<run>/<robot>/target    its slot target over time (stage 2)
    world/<run>/links             formation links between followers (stage 2)
    metrics/<plot>/<series>       scalar series on the "step" timeline, one plot per origin

``<run>`` groups one evaluated scenario, e.g. ``origin/gp``. Time is the physics step k on the ``step``
sequence timeline. Whole trajectories are sent with ``send_columns``, the static scene is logged once,
and a blueprint is saved in the file. :func:`check_recording` reads a file back and lists what is wrong
with it (a test runs it on every recording the pipeline writes).
"""

from __future__ import annotations

import uuid
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from gptd3.core.config import FormationConfig, ScenarioConfig
from gptd3.core.io import atomic_path
from gptd3.viz import palette

TIMELINE = "step"
RECORD_STRIDE_DEFAULT = 5
"""Physics steps between recorded samples (20 Hz at dt = 0.01 s): smooth to watch, small to share."""
BODY_RADIUS_M = 0.0275
"""Khepera I body radius (55 mm across)."""
BODY_HEIGHT_M = 0.03
PATH_RADIUS_M = 0.003
GRID_SPACING_M = 0.1
MAX_VIEWS_PER_TAB = 6


def color(name: str, alpha: int = 255) -> tuple[int, int, int, int]:
    """Rerun colour of a family, method or robot (from :mod:`gptd3.viz.palette`)."""
    return (*palette.rgb(palette.color_of(name)), alpha)


def _rgba(hex_color: str, alpha: int = 255) -> tuple[int, int, int, int]:
    return (*palette.rgb(hex_color), alpha)


def _xyz(xy: np.ndarray, z: float = 0.0) -> np.ndarray:
    xy = np.asarray(xy, dtype=np.float32)
    return np.concatenate([xy[..., :2], np.full((*xy.shape[:-1], 1), z, dtype=np.float32)], axis=-1)


class Recording:
    """One ``.rrd`` file, written through an explicit :class:`rerun.RecordingStream`.

    The stream is saved to a temporary file before anything is logged and renamed into place by
    :meth:`close`, so a failed stage leaves no half-written recording. Use as a context manager. Without a
    path the stream stays in memory (e.g. for :class:`rerun.notebook.Viewer` in a notebook).

    Args:
        path: Destination ``.rrd``, or None.
        name: Recording name shown in the viewer; also seeds a stable recording id.
    """

    def __init__(self, path: str | Path | None, name: str) -> None:
        self.path = None if path is None else Path(path)
        rid = uuid.uuid5(uuid.NAMESPACE_URL, f"gptd3/{name}")
        self.rec = rr.RecordingStream("gptd3", recording_id=rid, send_properties=False)
        if self.path is not None:
            self._atomic = atomic_path(self.path)
            self._tmp = self._atomic.__enter__()
            self.rec.save(self._tmp)
        self.rec.send_recording_name(name)
        self.logged: set[str] = set()

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(ok=exc_type is None)

    def close(self, ok: bool = True) -> None:
        """Flush and move the file into place (or drop it when ``ok`` is false)."""
        if self.path is None:
            return
        self.rec.flush()
        self.rec.disconnect()
        if ok:
            self._atomic.__exit__(None, None, None)
        else:
            self._atomic.__exit__(RuntimeError, RuntimeError("recording aborted"), None)

    def _claim(self, entity: str) -> None:
        if entity in self.logged:
            raise ValueError(f"{entity}: logged twice in one recording")
        self.logged.add(entity)

    # ------------------------------------------------------------------ static scene
    def trail(self, entity: str, xy: np.ndarray, rgba, radius: float = PATH_RADIUS_M) -> None:
        """A whole path as one static line strip on the floor."""
        self._claim(entity)
        self.rec.log(entity, rr.LineStrips3D([_xyz(xy, 0.001)], colors=[rgba], radii=radius), static=True)

    def scale_bar(self, origin_xy: tuple[float, float], length_m: float = 1.0) -> None:
        """A labelled bar of ``length_m`` metres at ``origin_xy`` (``world/scale``)."""
        self._claim("world/scale")
        x, y = origin_xy
        ticks = [[[x + d, y - 0.03, 0.0], [x + d, y + 0.03, 0.0]] for d in (0.0, length_m)]
        self.rec.log(
            "world/scale",
            rr.LineStrips3D(
                [[[x, y, 0.0], [x + length_m, y, 0.0]], *ticks],
                colors=[(230, 230, 230)],
                radii=0.004,
                labels=[f"{length_m:g} m", "", ""],
                show_labels=True,
            ),
            static=True,
        )

    # ------------------------------------------------------------------ time series
    def body(self, entity: str, steps: np.ndarray, pose: np.ndarray, rgba, path: bool = True) -> None:
        """A robot over time: a disc of the Khepera's size with a heading arrow, and its whole path.

        Args:
            entity: ``world/<run>/<robot>``.
            steps: ``(T,)`` physics steps.
            pose: ``(T, 3)`` poses (x, y, theta).
        """
        self._claim(entity)
        steps = np.asarray(steps, dtype=np.int64)
        pose = np.asarray(pose, dtype=float)
        index = [rr.TimeColumn(TIMELINE, sequence=steps)]
        self.rec.log(
            entity,
            rr.Cylinders3D.from_fields(
                lengths=[BODY_HEIGHT_M], radii=[BODY_RADIUS_M], colors=[rgba], fill_mode="solid"
            ),
            static=True,
        )
        self.rec.send_columns(
            entity, indexes=index, columns=rr.Cylinders3D.columns(centers=_xyz(pose, BODY_HEIGHT_M / 2))
        )
        head = 1.6 * BODY_RADIUS_M * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2]), np.zeros(len(pose))])
        self.rec.log(f"{entity}/heading", rr.Arrows3D.from_fields(colors=[(255, 255, 255)], radii=[0.004]), static=True)
        self.rec.send_columns(
            f"{entity}/heading",
            indexes=index,
            columns=rr.Arrows3D.columns(origins=_xyz(pose, BODY_HEIGHT_M + 0.002), vectors=head),
        )
        if path:
            self.trail(f"{entity}/path", pose[:, :2], (*rgba[:3], 150))

    def points(self, entity: str, steps: np.ndarray, xy: np.ndarray, rgba, radius: float = 0.01) -> None:
        """A moving point without heading (e.g. a slot target), one per step."""
        self._claim(entity)
        self.rec.log(entity, rr.Points3D.from_fields(colors=[rgba], radii=[radius]), static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
            columns=rr.Points3D.columns(positions=_xyz(xy, 0.002)),
        )

    def links(self, entity: str, steps: np.ndarray, segments: np.ndarray, rgba=(150, 150, 160, 170)) -> None:
        """Line segments that change over time, e.g. formation links: ``segments`` is ``(T, S, 2, 2)``."""
        self._claim(entity)
        steps = np.asarray(steps, dtype=np.int64)
        segs = _xyz(np.asarray(segments, dtype=np.float32), 0.004)
        self.rec.log(entity, rr.LineStrips3D.from_fields(colors=[rgba], radii=[0.0025]), static=True)
        n_seg = segs.shape[1]
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=steps)],
            columns=rr.LineStrips3D.columns(strips=list(segs.reshape(-1, 2, 3))).partition([n_seg] * len(steps)),
        )

    def scalars(self, entity: str, steps: np.ndarray, values: np.ndarray, rgba, name: str, width: float = 1.5) -> None:
        """One scalar series on the ``step`` timeline."""
        self._claim(entity)
        self.rec.log(entity, rr.SeriesLines(colors=[rgba], names=[name], widths=[width]), static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )

    # ------------------------------------------------------------------ layout
    def blueprint(self, tabs: Sequence[tuple[str, list[rrb.View]]]) -> None:
        """Save the layout: one tab per ``(title, views)``.

        A tab whose views alternate world view, plot (``[view, plot, view, plot, ...]``, see
        :func:`paired`) shows one row per pair; any other tab shows its views in a grid. A tab holds at
        most six world views.
        """
        containers = []
        for title, views in tabs:
            n_world = sum(isinstance(v, rrb.Spatial3DView) for v in views)
            if n_world > MAX_VIEWS_PER_TAB:
                raise ValueError(f"tab {title!r}: {n_world} world views, at most {MAX_VIEWS_PER_TAB}")
            pairs = len(views) % 2 == 0 and all(
                isinstance(a, rrb.Spatial3DView) and isinstance(b, rrb.TimeSeriesView)
                for a, b in zip(views[::2], views[1::2], strict=True)
            )
            if pairs:
                rows = [
                    rrb.Horizontal(a, b, column_shares=[1, 1]) for a, b in zip(views[::2], views[1::2], strict=True)
                ]
                containers.append(rrb.Vertical(*rows, name=title))
            else:
                containers.append(rrb.Grid(*views, grid_columns=min(3, len(views)), name=title))
        self.rec.send_blueprint(
            rrb.Blueprint(
                rrb.Tabs(*containers), rrb.TimePanel(timeline=TIMELINE, state="expanded"), collapse_panels=True
            )
        )


# --------------------------------------------------------------------------------------------------
# Views
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Floor:
    """The part of the floor every top-down view frames (metres)."""

    x: tuple[float, float]
    y: tuple[float, float]

    @classmethod
    def around(cls, *xy: np.ndarray, margin: float = 0.15) -> Floor:
        pts = np.concatenate([np.asarray(a, dtype=float).reshape(-1, 2) for a in xy])
        lo, hi = pts.min(0) - margin, pts.max(0) + margin
        return cls((float(lo[0]), float(hi[0])), (float(lo[1]), float(hi[1])))

    @property
    def scale_origin(self) -> tuple[float, float]:
        return self.x[0] + 0.05, self.y[0] + 0.05


def top_down(name: str, contents: list[str], floor: Floor) -> rrb.Spatial3DView:
    """A view from above the floor, x to the right and y up, with a 0.1 m grid."""
    cx, cy = (floor.x[0] + floor.x[1]) / 2, (floor.y[0] + floor.y[1]) / 2
    # the camera's height frames the floor in a view about 1.6 to 2.2 times as wide as high (the viewer's
    # default vertical field of view shows about 0.85 x its height)
    height = max(1.25 * (floor.y[1] - floor.y[0]), 0.8 * (floor.x[1] - floor.x[0]))
    return rrb.Spatial3DView(
        name=name,
        origin="world",
        contents=["world/scale", *contents],
        background=(18, 18, 24),
        line_grid=rrb.archetypes.LineGrid3D(
            visible=True,
            spacing=GRID_SPACING_M,
            plane=rr.components.Plane3D.XY,
            stroke_width=1.0,
            color=(70, 70, 80, 255),
        ),
        eye_controls=rrb.archetypes.EyeControls3D(
            kind=rrb.Eye3DKind.Orbital,
            position=(cx, cy - 0.001, height),
            look_target=(cx, cy, 0.0),
            eye_up=(0.0, 1.0, 0.0),
        ),
    )


def plot(name: str, origin: str, episode_steps: int) -> rrb.TimeSeriesView:
    """A time-series view of ``origin/**`` that opens on the whole episode, legend in the top-right corner."""
    whole = rrb.TimeRange(
        start=rrb.TimeRangeBoundary.absolute(seq=0), end=rrb.TimeRangeBoundary.absolute(seq=episode_steps)
    )
    return rrb.TimeSeriesView(
        name=name,
        origin=origin,
        axis_x=rrb.TimeAxis(view_range=whole),
        plot_legend=rrb.PlotLegend(corner="RightTop", visible=True),
    )


# --------------------------------------------------------------------------------------------------
# Layouts of the pipeline's recordings
# --------------------------------------------------------------------------------------------------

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


# --------------------------------------------------------------------------------------------------
# Reading a recording back
# --------------------------------------------------------------------------------------------------


@dataclass
class RecordingContents:
    """What a ``.rrd`` holds: temporal rows and static logs per entity, components, and the saved views."""

    rows: dict[str, int] = field(default_factory=dict)
    static_logs: Counter = field(default_factory=Counter)
    components: dict[str, set[str]] = field(default_factory=dict)
    views: list[dict] = field(default_factory=list)


def read_back(path: str | Path) -> dict[str, int]:
    """Rows per entity path in a ``.rrd`` file (temporal chunks only), without a viewer."""
    return inspect_recording(path).rows


def inspect_recording(path: str | Path) -> RecordingContents:
    """Read a recording and its blueprint back without a viewer."""
    reader = RrdReader(str(path))
    out = RecordingContents()
    for chunk in reader.stream():
        ent = str(chunk.entity_path)
        names = set(chunk.to_record_batch().schema.names) - {"rerun.controls.RowId"}
        out.components.setdefault(ent, set()).update(n for n in names if ":" in n)
        if chunk.is_static:
            out.static_logs[ent] += chunk.num_rows  # static logs of one entity may share a chunk
        else:
            out.rows[ent] = out.rows.get(ent, 0) + chunk.num_rows
    views: dict[str, dict] = {}
    for bp in reader.blueprints():
        for chunk in reader.store(store=bp).stream():
            ent = str(chunk.entity_path)
            if not ent.startswith("/view/"):
                continue
            view = views.setdefault(ent.split("/")[2], {})
            batch = chunk.to_record_batch().to_pydict()
            for key in (
                "ViewBlueprint:display_name",
                "ViewBlueprint:class_identifier",
                "ViewBlueprint:space_origin",
                "ViewContents:query",
            ):
                if key in batch and batch[key]:
                    view[key.split(":")[1]] = batch[key][-1]
    out.views = list(views.values())
    return out


def _flat(value) -> list[str]:
    if isinstance(value, str):
        return [value]
    return [s for v in (value or []) for s in _flat(v)]


def _matches(entity: str, pattern: str) -> bool:
    """Rerun's entity-path query: ``a/b`` is that entity, ``a/b/**`` it and everything below it."""
    p = "/" + pattern.strip().lstrip("+").strip().lstrip("/")
    if p.endswith("/**"):
        return entity == p[:-3] or entity.startswith(p[:-3] + "/")
    return entity == p


def check_recording(path: str | Path) -> list[str]:
    """What is wrong with a recording: entities logged statically twice, robots without a body, and views
    (saved in its blueprint) that show nothing but the scale bar. Empty means nothing is."""
    rc = inspect_recording(path)
    problems = [f"{e}: logged statically {n} times" for e, n in rc.static_logs.items() if n > 1]
    for ent in rc.components:
        if ent.endswith("/heading"):
            body = rc.components.get(ent.rsplit("/", 1)[0], set())
            if not any(c.startswith("Cylinders3D:") for c in body):
                problems.append(f"{ent.rsplit('/', 1)[0]}: a robot without a body")
    entities = [e for e in rc.components if e.startswith(("/world", "/metrics")) and e != "/world/scale"]
    if not rc.views:
        problems.append("no views saved in the blueprint")
    for view in rc.views:
        origin = (_flat(view.get("space_origin")) or ["/"])[0].rstrip("/")
        queries = [q for line in _flat(view.get("query")) for q in line.splitlines() if not q.strip().startswith("-")]
        patterns = [q.replace("$origin", origin) for q in queries] or [f"{origin}/**"]
        if not any(_matches(e, p) for e in entities for p in patterns):
            problems.append(f"view {(_flat(view.get('display_name')) or ['?'])[0]!r}: shows nothing")
    return problems
