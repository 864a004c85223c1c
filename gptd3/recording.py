"""Rerun recordings of evaluated episodes: all Rerun logging of the project lives here.

Open a file with ``rerun reports/recordings/<file>.rrd`` (rerun-sdk 0.41; ``.rrd`` files are not
compatible across Rerun versions, so the SDK is pinned exactly).

Entity-path schema::

    world/leader                  leader pose on the "step" timeline (point + heading arrow)
    world/leader/path             the whole leader path (static line strip)
    world/<run>/<robot>           a robot's pose over time (point + heading arrow)
    world/<run>/<robot>/path      its whole path (static line strip)
    world/<run>/<robot>/target    its target point over time (the leader in stage 1, its slot in stage 2)
    world/<run>/links             formation links between followers (stage 2)
    metrics/<run>/<robot>/<name>  scalar series (error, reward, ...) on the "step" timeline

``<run>`` groups one evaluated episode, e.g. ``origin/gp/td3_1_s0``. Time is the physics step k on the
``step`` sequence timeline. Whole trajectories are sent with ``send_columns`` (one call per entity and
component group), the static scene is logged once, and a blueprint (2-D views + time series) is
saved in the file.
"""

from __future__ import annotations

import uuid
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gptd3 import palette
from gptd3.io import atomic_path

TIMELINE = "step"
RECORD_STRIDE_DEFAULT = 5
"""Physics steps between recorded samples (20 Hz at dt = 0.01 s): smooth to watch, small to share."""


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

    # ------------------------------------------------------------------ static scene
    def path_strip(self, entity: str, xy: np.ndarray, color, radius: float = 0.004) -> None:
        """A whole path as one static line strip."""
        self.rec.log(
            entity, rr.LineStrips2D([np.asarray(xy, dtype=np.float32)], colors=[color], radii=radius), static=True
        )

    # ------------------------------------------------------------------ time series
    def trajectory(
        self,
        entity: str,
        steps: np.ndarray,
        pose: np.ndarray,
        color,
        label: str | None = None,
        radius: float = 0.012,
        arrow_m: float = 0.06,
    ) -> None:
        """A robot's pose over time: a point and a heading arrow per step, plus its static path.

        Args:
            entity: ``world/<run>/<robot>``.
            steps: ``(T,)`` physics steps.
            pose: ``(T, 3)`` or ``(T, 2)`` (no heading arrow then).
        """
        steps = np.asarray(steps, dtype=np.int64)
        pose = np.asarray(pose, dtype=float)
        self.rec.log(
            entity,
            rr.Points2D.from_fields(colors=[color], radii=[radius], labels=[label] if label else None),
            static=True,
        )
        index = [rr.TimeColumn(TIMELINE, sequence=steps)]
        self.rec.send_columns(entity, indexes=index, columns=rr.Points2D.columns(positions=pose[:, :2]))
        if pose.shape[1] > 2:
            head = arrow_m * np.column_stack([np.cos(pose[:, 2]), np.sin(pose[:, 2])])
            self.rec.log(f"{entity}/heading", rr.Arrows2D.from_fields(colors=[color], radii=[radius / 4]), static=True)
            self.rec.send_columns(
                f"{entity}/heading", indexes=index, columns=rr.Arrows2D.columns(origins=pose[:, :2], vectors=head)
            )
        self.path_strip(f"{entity}/path", pose[:, :2], (*color, 110), radius=radius / 5)

    def points(self, entity: str, steps: np.ndarray, xy: np.ndarray, color, radius: float = 0.008) -> None:
        """A moving point without heading (e.g. a target), one per step."""
        self.rec.log(entity, rr.Points2D.from_fields(colors=[color], radii=[radius]), static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
            columns=rr.Points2D.columns(positions=np.asarray(xy, dtype=float)),
        )

    def links(self, entity: str, steps: np.ndarray, segments: np.ndarray, color=(90, 90, 90)) -> None:
        """Line segments that change over time, e.g. formation links: ``segments`` is ``(T, S, 2, 2)``."""
        steps = np.asarray(steps, dtype=np.int64)
        segs = np.asarray(segments, dtype=np.float32)
        self.rec.log(entity, rr.LineStrips2D.from_fields(colors=[color], radii=[0.002]), static=True)
        n_seg = segs.shape[1]
        flat = segs.reshape(-1, 2, 2)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=steps)],
            columns=rr.LineStrips2D.columns(strips=list(flat)).partition([n_seg] * len(steps)),
        )

    def scalars(self, entity: str, steps: np.ndarray, values: np.ndarray, color, name: str | None = None) -> None:
        """One scalar series on the ``step`` timeline."""
        self.rec.log(entity, rr.SeriesLines(colors=[color], names=[name or entity.rsplit("/", 2)[-2]]), static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )

    def blueprint(self, world_views: Sequence[tuple[str, Sequence[str]]], series: Sequence[tuple[str, str]]) -> None:
        """Save the layout: a grid of 2-D views beside a column of time-series views.

        Args:
            world_views: ``(title, [entity-path query, ...])`` per 2-D view.
            series: ``(title, origin)`` per time-series view.
        """
        views2d = [
            rrb.Spatial2DView(name=title, origin="world", contents=list(contents)) for title, contents in world_views
        ]
        ts = [rrb.TimeSeriesView(name=title, origin=origin) for title, origin in series]
        bp = rrb.Blueprint(
            rrb.Horizontal(rrb.Grid(*views2d), rrb.Vertical(*ts), column_shares=[3, 2]),
            collapse_panels=False,
        )
        self.rec.send_blueprint(bp)


def read_back(path: str | Path) -> dict[str, int]:
    """Rows per entity path in a ``.rrd`` file (temporal chunks only), without a viewer."""
    from rerun.chunk import RrdReader

    rows: dict[str, int] = {}
    for chunk in RrdReader(str(path)).stream():
        if chunk.is_static:
            continue
        rows[str(chunk.entity_path)] = rows.get(str(chunk.entity_path), 0) + chunk.num_rows
    return rows


# --------------------------------------------------------------------------------------------------
# Layouts of the pipeline's recordings
# --------------------------------------------------------------------------------------------------


def color(name: str) -> tuple[int, int, int]:
    """Rerun colour of a family, method or robot (from :mod:`gptd3.palette`)."""
    return palette.rgb(palette.color_of(name))


def record_tracking(rows: list[dict], cfg, path: Path, name: str = "stage1") -> None:
    """Stage-1 episodes into one ``.rrd`` (see :func:`tracking_layout`)."""
    with Recording(path, name) as rec:
        tracking_layout(rec, rows, cfg)


def _start_label(start) -> str:
    return start if isinstance(start, str) else "start_" + "_".join(f"{v:g}" for v in start[:2])


def tracking_layout(rec: Recording, rows: list[dict], cfg) -> None:
    """Stage-1 episodes: a 2-D view per (start, backend) + error and reward series.

    ``rows``: episode rows of :func:`gptd3.evaluation.tracking.evaluate` with traces; the first noise
    realisation of each controller is recorded.
    """
    from gptd3.scenario import stage1_target

    leader = stage1_target(cfg)
    k = np.arange(0, leader.steps + 1, RECORD_STRIDE_DEFAULT)
    views, seen = [], set()
    rec.path_strip("world/leader/path", leader.pos, color("leader"))
    rec.trajectory("world/leader", k, leader.pose[k], color("leader"), label="leader (= target)")
    for r in rows:
        if r["episode"] != 0:
            continue  # one noise realisation per controller is enough to look at
        run = f"{_start_label(r['start'])}/{r['backend']}"
        tr = r["trace"]
        ent = f"{run}/{r['controller']}"
        c = color(r["family"])
        rec.trajectory(f"world/{ent}/{cfg.stage1.eval_robot}", k, tr["pose"][k], c, label=r["controller"])
        rec.scalars(f"metrics/error/{ent}", k, tr["e_d"][k], c, name=f"{r['controller']} {run}")
        kc = np.arange(1, len(tr["reward"]) + 1) * cfg.scenario.control_every
        rec.scalars(f"metrics/reward/{ent}", kc, tr["reward"], c, name=f"{r['controller']} {run}")
        if run not in seen:
            seen.add(run)
            rec.points(f"world/{run}/target", k, leader.pos[k], color("target"), radius=0.006)
            views.append((run, ["world/leader/**", f"world/{run}/**"]))
    rec.blueprint(views, [("position error e_d (m)", "metrics/error"), ("reward per control step", "metrics/reward")])


def _links(pose: np.ndarray) -> np.ndarray:
    """Segments between every pair of followers: ``(T, N, 3)`` poses -> ``(T, pairs, 2, 2)``."""
    n = pose.shape[1]
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    return np.stack([np.stack([pose[:, i, :2], pose[:, j, :2]], axis=1) for i, j in pairs], axis=1)


def record_formation(rows: list[dict], cfg, path: Path, name: str = "stage2") -> None:
    """The first run of every method on each backend: leader, followers, slot targets, links, series."""
    leader_pos = rows[0]["trace"]["leader"]
    k = np.arange(0, len(leader_pos), RECORD_STRIDE_DEFAULT)
    names = list(cfg.formation.slots_m)
    ce = cfg.scenario.control_every
    shown: dict = {}
    for r in rows:
        if r["episode"] == 0:
            shown.setdefault((r["method"], r["backend"]), r)
    heading = np.unwrap(np.arctan2(*np.gradient(leader_pos, axis=0)[:, ::-1].T))
    views = []
    with Recording(path, name) as rec:
        rec.path_strip("world/leader/path", leader_pos, color("leader"))
        rec.trajectory("world/leader", k, np.column_stack([leader_pos, heading])[k], color("leader"), label="leader")
        for (method, backend), r in shown.items():
            tr = r["trace"]
            run = f"{backend}/{method}"
            for i, a in enumerate(names):
                c = color(a)
                rec.trajectory(f"world/{run}/{a}", k, tr["pose"][k, i], c, label=a)
                rec.points(f"world/{run}/{a}/target", k, tr["target"][k, i], (*c, 120), radius=0.007)
                rec.scalars(f"metrics/e_d/{run}/{a}", k, tr["e_d"][k, i], c, name=f"{a} {run}")
                rec.scalars(f"metrics/e_c/{run}/{a}", k, tr["e_c"][k, i], c, name=f"{a} {run}")
                kc = np.arange(1, len(tr["reward"]) + 1) * ce
                rec.scalars(f"metrics/reward/{run}/{a}", kc, tr["reward"][:, i], c, name=f"{a} {run}")
            rec.links(f"world/{run}/links", k, _links(tr["pose"][k]))
            views.append((f"{method} ({backend}, {r['run']})", ["world/leader/**", f"world/{run}/**"]))
        rec.blueprint(
            views,
            [
                ("leader-centric error e_d (m)", "metrics/e_d"),
                ("follower-centric error e_c (m)", "metrics/e_c"),
                ("reward per control step", "metrics/reward"),
            ],
        )


def record_hardest(cfg, tracking_rows: list[dict], formation_rows: list[dict], path: Path) -> None:
    """The hardest robustness case, stage 1 (both starts) and stage 2 (every method), in one recording.

    ``tracking_rows`` / ``formation_rows``: the episodes (with traces) the robustness sweeps ran for it.
    """
    from gptd3.scenario import stage1_target

    leader = stage1_target(cfg)
    k = np.arange(0, leader.steps + 1, RECORD_STRIDE_DEFAULT)
    names = list(cfg.formation.slots_m)
    views = []
    with Recording(path, "evaluate-hardest") as rec:
        rec.path_strip("world/leader/path", leader.pos, color("leader"))
        rec.trajectory("world/leader", k, leader.pose[k], color("leader"), label="leader")
        for r in tracking_rows:
            if r["episode"]:
                continue
            c = color(r["family"])
            rec.trajectory(
                f"world/stage1/{r['start']}/{r['controller']}", k, r["trace"]["pose"][k], c, label=r["controller"]
            )
            rec.scalars(
                f"metrics/stage1_error/{r['start']}/{r['controller']}",
                k,
                r["trace"]["e_d"][k],
                c,
                name=f"{r['controller']} from {r['start']}",
            )
        views += [
            (f"stage 1 from {s} (hardest plant)", ["world/leader/**", f"world/stage1/{s}/**"])
            for s in dict.fromkeys(r["start"] for r in tracking_rows)
        ]
        shown = set()
        for r in formation_rows:
            if r["episode"] or r["method"] in shown:
                continue
            shown.add(r["method"])
            tr = r["trace"]
            for i, a in enumerate(names):
                rec.trajectory(f"world/stage2/{r['method']}/{a}", k, tr["pose"][k, i], color(a), label=a)
                rec.scalars(
                    f"metrics/stage2_e_c/{r['method']}/{a}", k, tr["e_c"][k, i], color(a), name=f"{a} {r['method']}"
                )
            views.append(
                (f"stage 2 {r['method']} (hardest plant)", ["world/leader/**", f"world/stage2/{r['method']}/**"])
            )
        rec.blueprint(
            views,
            [
                ("stage-1 position error (m)", "metrics/stage1_error"),
                ("stage-2 follower-centric error (m)", "metrics/stage2_e_c"),
            ],
        )
