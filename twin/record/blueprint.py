"""The recording's default view layout: the 3D scene framed on the whole path and a
vehicle-following 3D view side by side, the event log below them, the time series
to the right.

Eyes (world frame NED, ``/world``): the scene view looks at the centre of the
scene bounds from the south, 50° above the horizon, from 2.8 times the
bounds' half-diagonal (so north is away from the eye, east to the right);
the follow view looks from behind and above the vehicle's first pose (along
its heading) and tracks ``VehicleGeometry.follow_entity``: Rerun's tracking
follows the tracked entity's own bounds and picks the starting distance
from their size.
"""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb
from rerun.encodings import TimeRange

ELEVATION_RAD = np.radians(50.0)
# Eye distance / scene half-diagonal: the scene's bounding sphere spans ±21° from the eye,
# inside the narrower (horizontal) field of view of a 3D view as tall as it is wide or taller.
FRAME_DISTANCE = 2.8
FOLLOW_BEHIND_M, FOLLOW_ABOVE_M = 2.5, 1.0
UP_NED = (0.0, 0.0, -1.0)


def _series_view(name: str, *contents: str) -> rrb.TimeSeriesView:
    """A time series view whose x axis spans the whole recording (not a window around the cursor)."""
    whole = TimeRange(start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.infinite())
    return rrb.TimeSeriesView(name=name, origin="/", contents=list(contents),
                              axis_x=rrb.archetypes.TimeAxis(view_range=whole))


def scene_eye(bounds) -> rrb.EyeControls3D:
    """The eye framing ``bounds`` ((2, 3) NED lower and upper corners, m)."""
    lo, hi = np.asarray(bounds, dtype=float)
    centre = (lo + hi) / 2
    distance = FRAME_DISTANCE * max(float(np.linalg.norm(hi - lo)) / 2, 1.0)
    direction = np.array([-np.cos(ELEVATION_RAD), 0.0, -np.sin(ELEVATION_RAD)])  # south, up
    return rrb.EyeControls3D(kind="Orbital", position=centre + distance * direction, look_target=centre, eye_up=UP_NED)


def follow_eye(track_entity: str, start_eta=None) -> rrb.EyeControls3D:
    """The eye tracking ``/<track_entity>``, looking from behind and above ``start_eta`` (6,) (NED m, rad) if given.

    Rerun then sets the distance from the tracked entity's bounds."""
    if start_eta is None:
        return rrb.EyeControls3D(tracking_entity=f"/{track_entity}", eye_up=UP_NED)
    eta = np.asarray(start_eta, dtype=float)
    p, psi = eta[:3], eta[5]
    eye = p - FOLLOW_BEHIND_M * np.array([np.cos(psi), np.sin(psi), 0.0]) + [0.0, 0.0, -FOLLOW_ABOVE_M]
    return rrb.EyeControls3D(kind="Orbital", position=eye, look_target=p, eye_up=UP_NED,
                             tracking_entity=f"/{track_entity}")


def blueprint(body_entity: str, bounds=None, start_eta=None, track_entity: str | None = None) -> rrb.Blueprint:
    """The layout for a recording whose vehicle pose is at ``body_entity`` (``world/<body>``).

    ``bounds`` ((2, 3) NED corners, m: the path and obstacles) frames the scene
    view (None: the viewer's own framing); ``start_eta`` (the first η) places
    the follow view's eye; ``track_entity`` is what it tracks (an entity with
    bounds of its own that moves with the vehicle, such as
    ``VehicleGeometry.follow_entity``; default ``body_entity``). The scene view draws the screen-sized vehicle
    marker and the scene-sized current arrow (``world/current``), the follow
    view the body-sized current arrow instead, and the thrusters (their
    arrows and fault marks). The trail shows every segment up to the time
    cursor on both timelines; the time series span the whole recording. It
    opens following: at the recording's latest step.
    """
    trail_range = rrb.VisibleTimeRanges(
        [
            rrb.VisibleTimeRange(timeline, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative())
            for timeline in ("sim_time", "step")
        ]
    )
    body = f"/{body_entity}"
    scene = rrb.Spatial3DView(
        name="whole path (NED, z down)",
        origin="/world",
        # At this zoom the thrusters' arrows are too short to see and their six labels merge into one.
        contents=["/world/**", f"- {body}/current", f"- {body}/follow", f"- {body}/mjcf/thrusters",
                  f"- {body}/mjcf/thrust"],
        overrides={"/world/trail": trail_range},
        eye_controls=None if bounds is None else scene_eye(bounds),
    )
    follow = rrb.Spatial3DView(
        name="follow vehicle",
        origin="/world",
        contents=["/world/**", f"- {body}/marker", "- /world/current"],
        overrides={"/world/trail": trail_range},
        eye_controls=follow_eye(track_entity or body_entity, start_eta),
    )
    ts = _series_view
    series = rrb.Vertical(
        ts("cross-track error (m)", "/error/**"),
        rrb.Tabs(
            ts("voltage (V)", "/telemetry/voltage_V"),
            ts("current (A)", "/telemetry/current_A"),
            ts("speed (r/s)", "/telemetry/speed_rps"),
            name="telemetry",
        ),
        rrb.Tabs(
            ts("thrust (N)", "/thrust/thrust_N"),
            ts("command", "/thrust/command"),
            ts("tau (N, N·m)", "/control/tau"),
            name="thrust",
        ),
        rrb.Tabs(
            ts("diagnosis class", "/diagnosis/class"),
            ts("typicality", "/diagnosis/typicality"),
            rrb.TextDocumentView(name="classes", origin="/diagnosis/legend"),
            name="diagnosis",
        ),
        rrb.Tabs(
            ts("heading (rad)", "/control/heading_ref_rad", "/state/euler_rad"),
            ts("fuzzy output (rad)", "/control/fuzzy_output"),
            ts("state", "/state/nu", "/state/current_mps"),
            ts("other", "/series/**"),
            name="control",
        ),
    )
    views = rrb.Horizontal(scene, follow, column_shares=[3, 2])
    left = rrb.Vertical(views, rrb.TextLogView(name="events", origin="/events"), row_shares=[3, 1])
    # The recording opens on simulated time (not the step counter) at its
    # latest step ("following": the whole run of a file, the newest step of
    # a live stream), its panels collapsed as the other panels are.
    time_panel = rrb.TimePanel(timeline="sim_time", state="collapsed", play_state="following")
    return rrb.Blueprint(rrb.Horizontal(left, series, column_shares=[3, 2]), time_panel, collapse_panels=True)
