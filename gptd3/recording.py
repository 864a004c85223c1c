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
import zlib
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from gptd3.io import atomic_path

TIMELINE = "step"
RECORD_STRIDE_DEFAULT = 5
"""Physics steps between recorded samples (20 Hz at dt = 0.01 s): smooth to watch, small to share."""
PALETTE = {
    "leader": (31, 119, 180),
    "pid": (255, 127, 14),
    "kanayama": (148, 103, 189),
    "td3_1": (44, 160, 44),
    "gptd3": (214, 39, 40),
    "ddpg": (140, 86, 75),
    "td3": (227, 119, 194),
    "classical": (127, 127, 127),
    "follower_1": (255, 127, 14),
    "follower_2": (44, 160, 44),
    "follower_3": (214, 39, 40),
    "follower_4": (148, 103, 189),
    "target": (0, 0, 0),
}


def color_of(name: str) -> tuple[int, int, int]:
    """Stable colour for a controller or robot name (prefix match, e.g. ``td3_1_s3`` -> td3_1)."""
    for key in sorted(PALETTE, key=len, reverse=True):
        if name.startswith(key):
            return PALETTE[key]
    rng = np.random.default_rng(zlib.crc32(name.encode()))  # str hash() changes between processes
    return tuple(int(c) for c in rng.integers(40, 220, 3))


class Recording:
    """One ``.rrd`` file, written through an explicit :class:`rerun.RecordingStream`.

    The stream is saved to a temporary file before anything is logged and renamed into place by
    :meth:`close`, so a failed stage leaves no half-written recording. Use as a context manager.

    Args:
        path: Destination ``.rrd``.
        name: Recording name shown in the viewer; also seeds a stable recording id.
    """

    def __init__(self, path: str | Path, name: str) -> None:
        self.path = Path(path)
        self._atomic = atomic_path(self.path)
        self._tmp = self._atomic.__enter__()
        rid = uuid.uuid5(uuid.NAMESPACE_URL, f"gptd3/{name}")
        self.rec = rr.RecordingStream("gptd3", recording_id=rid, send_properties=False)
        self.rec.save(self._tmp)
        self.rec.send_recording_name(name)
        self.entities: list[str] = []

    def __enter__(self) -> Recording:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        self.close(ok=exc_type is None)

    def close(self, ok: bool = True) -> None:
        """Flush and move the file into place (or drop it when ``ok`` is false)."""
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
        self.entities.append(entity)

    def points(self, entity: str, steps: np.ndarray, xy: np.ndarray, color, radius: float = 0.008) -> None:
        """A moving point without heading (e.g. a target), one per step."""
        self.rec.log(entity, rr.Points2D.from_fields(colors=[color], radii=[radius]), static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
            columns=rr.Points2D.columns(positions=np.asarray(xy, dtype=float)),
        )
        self.entities.append(entity)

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
        self.entities.append(entity)

    def scalars(self, entity: str, steps: np.ndarray, values: np.ndarray, color, name: str | None = None) -> None:
        """One scalar series on the ``step`` timeline."""
        self.rec.log(entity, rr.SeriesLines(colors=[color], names=[name or entity.rsplit("/", 2)[-2]]), static=True)
        self.rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, sequence=np.asarray(steps, dtype=np.int64))],
            columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float)),
        )
        self.entities.append(entity)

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
