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
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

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
