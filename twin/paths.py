"""Horizontal paths at constant depth: the seed's paths and an obstacle planner.

A :class:`Path` is a polyline of NED points ``(x, y)`` (x north, y east, m)
followed at a constant depth ``z`` (m, positive down). Stations ``s`` are arc
length along the polyline from its first point (m); headings are NED azimuths
ψ = atan2(dy, dx) (rad, 0 = north, π/2 = east).

Constructors
    :func:`sine_path`       seed Eq. 23 (1441 points, 829.76 m)
    :func:`circle_path`     seed Eq. 24 (801 points, 251.33 m; optional lead-in)
    :func:`rectangle_path`  seed Eq. 25 corners (339.41 m)
    :func:`waypoint_path`   any list of points
    :func:`plan_path`       shortest collision-free path among circular
                            obstacles (tangent graph + Dijkstra)
    :func:`seed_obstacle_field`  start, target and obstacles for the seed's
                            obstacle case (positions are ours; see there)

Cross-track sign: ``e > 0`` when the point lies to the RIGHT (starboard) of
the path direction, i.e. along the right normal n = (−sin ψ, cos ψ).
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numba
import numpy as np

from twin.errors import PathError

# BlueROV2 frame 0.457 m × 0.338 m (mjcf/auv.xml box 0.2285 × 0.169 half-sizes):
# the half-diagonal is the radius of the circle that holds the hull whatever
# its heading relative to an obstacle.
VEHICLE_HALF_DIAGONAL_M = math.hypot(0.457 / 2, 0.338 / 2)
# Margin on top of the hull radius for the seed obstacle case: the seed's
# tracking error there has mean 0.78 m and std 0.18 m (Table 2).
DEFAULT_MARGIN_M = 1.0
DEFAULT_CLEARANCE_M = VEHICLE_HALF_DIAGONAL_M + DEFAULT_MARGIN_M

# Arcs of a planned path are sampled as chords; the chord sagitta (how far a
# chord cuts inside its arc) is kept below this, and arcs are planned this much
# further out, so the sampled polyline still keeps the full clearance.
_ARC_SAGITTA_M = 0.002


class Projection(NamedTuple):
    """Closest-point projection of query points onto a path; shapes (...,).

    station   station of the closest path point, in [0, length] (m)
    along     along-track coordinate, = station except before the start
              (< 0) or past the end (> length) where the end segment is
              extended (m)
    e         signed cross-track error, + to the right of the path (m)
    normal    (..., 2) unit right normal n with e's gradient: ė = n · ṗ
    psi_path  path-tangential heading at the projection (rad, NED azimuth)
    segment   index of the segment the projection fell on
    """

    station: np.ndarray
    along: np.ndarray
    e: np.ndarray
    normal: np.ndarray
    psi_path: np.ndarray
    segment: np.ndarray


@dataclass(frozen=True, eq=False)
class Path:
    """A horizontal polyline path at constant depth.

    points  (k, 2) NED x, y of the waypoints (m), k ≥ 2, no two consecutive
            points equal
    depth   z of the whole path (m, NED, positive down)
    name    a label for tables and recordings
    """

    points: np.ndarray
    depth: float = 0.0
    name: str = "waypoints"
    stations: np.ndarray = field(init=False, repr=False, compare=False)
    segment_lengths: np.ndarray = field(init=False, repr=False, compare=False)
    tangents: np.ndarray = field(init=False, repr=False, compare=False)
    normals: np.ndarray = field(init=False, repr=False, compare=False)
    headings: np.ndarray = field(init=False, repr=False, compare=False)
    geometry: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        try:
            pts = np.array(self.points, dtype=float)
        except (TypeError, ValueError):
            raise PathError("points: must be a (k, 2) array of NED x, y in metres") from None
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise PathError(f"points: expected shape (k, 2) of NED x, y, got {pts.shape}")
        if pts.shape[0] < 2:
            raise PathError(f"points: a path needs at least two points, got {pts.shape[0]}")
        if not np.all(np.isfinite(pts)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(pts), axis=1))[0])
            raise PathError(f"points: point {bad} is not finite (NaN or Inf); give finite x, y")
        try:
            depth = float(self.depth)
        except (TypeError, ValueError):
            raise PathError(f"depth: must be a number of metres, got {self.depth!r}") from None
        if not math.isfinite(depth):
            raise PathError(f"depth: must be finite, got {depth}")
        delta = np.diff(pts, axis=0)
        lengths = np.hypot(delta[:, 0], delta[:, 1])
        if np.any(lengths == 0.0):
            bad = int(np.flatnonzero(lengths == 0.0)[0])
            raise PathError(
                f"points: points {bad} and {bad + 1} are the same ({pts[bad, 0]:g}, {pts[bad, 1]:g}); "
                "remove repeated consecutive points"
            )
        tangents = delta / lengths[:, None]
        normals = np.stack([-tangents[:, 1], tangents[:, 0]], axis=1)
        stations = np.concatenate([[0.0], np.cumsum(lengths)])
        for name, value in (
            ("points", pts),
            ("stations", stations),
            ("segment_lengths", lengths),
            ("tangents", tangents),
            ("normals", normals),
            ("headings", np.arctan2(tangents[:, 1], tangents[:, 0])),
        ):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        object.__setattr__(self, "depth", depth)
        # What the compiled projection reads (see project_point).
        object.__setattr__(self, "geometry", (self.points, self.stations, self.segment_lengths, self.tangents,
                                              self.normals, self.headings))

    # ----------------------------------------------------------------- basics
    @property
    def length(self) -> float:
        """Total arc length of the polyline (m)."""
        return float(self.stations[-1])

    @property
    def n_points(self) -> int:
        return int(self.points.shape[0])

    @property
    def xyz(self) -> np.ndarray:
        """(k, 3) NED waypoints with z = depth (m)."""
        return np.column_stack([self.points, np.full(self.n_points, self.depth)])

    def _segment_of(self, s: np.ndarray) -> np.ndarray:
        """:func:`segment_of` of every station in s (m), same shape."""
        s = np.asarray(s, dtype=float)
        return _segments_of(self.stations, s.ravel()).reshape(s.shape)

    def point_at(self, s) -> np.ndarray:
        """NED x, y (m) at station s (m), shape (..., 2); s is clamped to
        [0, length]."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = self._segment_of(s)
        return self.points[i] + (s - self.stations[i])[..., None] * self.tangents[i]

    def heading_at(self, s) -> np.ndarray:
        """Tangent heading ψ (rad, NED azimuth) of the segment holding station
        s; at a vertex, the outgoing segment's heading."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        return self.headings[self._segment_of(s)]

    # ------------------------------------------------------------- projection
    def project(self, xy, station_guess=None, *, ahead: float = 10.0, behind: float = 2.0,
                jump: float = 5.0) -> Projection:
        """Closest-point projection of NED points ``xy`` (..., 2) onto the path.

        Without ``station_guess`` the search is global (every segment). With
        it (shape (...,), m), only segments overlapping stations
        [guess − behind, guess + ahead] are searched, so a path that comes
        back near itself (circle, rectangle, a crossing) is not
        short-circuited; the global answer replaces the local one only where
        it is closer by more than ``jump`` metres (the vehicle has really lost
        the local branch). The global search runs only for those points whose
        local distance exceeds ``jump``, so it costs nothing while every vehicle
        stays within ``jump`` of its branch.

        The closest point is c; the cross-track error is the signed distance
        |p − c| (continuous across vertices), sign + on the right of the
        path. Where c is an interior vertex (p in the wedge outside a turn)
        the normal is (p − c)/|p − c| and ψ_path the heading perpendicular to
        it (the heading of the arc around the vertex), so ψ_path and e stay
        continuous around the outside of a corner. Before the first point and
        past the last, e is the lateral offset from the extended end segment
        (continuous, no sign flip behind the start). On the INSIDE of a turn
        the closest segment switches on the bisector: e stays continuous but
        ψ_path jumps by the turn angle (90° at a rectangle corner, ≤ 1.8° on
        the sine path's chords) and ė by |ṗ| times that angle.
        """
        p = np.asarray(xy, dtype=float)
        if p.shape[-1:] != (2,):
            raise PathError(f"xy: expected NED x, y in the last axis (..., 2), got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise PathError("xy: positions must be finite (NaN or Inf found)")
        batch = p.shape[:-1]
        g = None
        if station_guess is not None:
            if ahead < 0 or behind < 0 or jump < 0:
                raise PathError("ahead, behind, jump: search distances must be >= 0 metres")
            try:
                g = np.broadcast_to(np.asarray(station_guess, dtype=float), batch).reshape(-1)
            except ValueError:
                raise PathError(
                    f"station_guess: shape {np.shape(station_guess)} does not match the positions' {batch}"
                ) from None
            if not np.all(np.isfinite(g)):
                raise PathError("station_guess: must be finite stations in metres")
        out = self._project(p.reshape(-1, 2), g, float(ahead), float(behind), float(jump))
        return Projection(*(a.reshape(batch + a.shape[1:]) for a in out))

    def _project(self, p, g, ahead, behind, jump):
        """``project`` of checked inputs: p (n, 2) finite, g (n,) finite
        stations or None (global), search distances ≥ 0. Returns the
        Projection fields as a tuple of (n,) and (n, 2) arrays."""
        local = g is not None
        guess = g if local else np.zeros(len(p))
        return _project_points(p, guess, local, ahead, behind, jump, self.geometry)


# ------------------------------------------------- projection of one point
# Compiled; ``geo`` is ``Path.geometry``: (points (k, 2), stations (k,),
# segment_lengths, tangents (k−1, 2), normals (k−1, 2), headings (k−1,)).


@numba.njit(cache=True, _nrt=False)  # allocates nothing: no reference counts
def segment_of(stations, s):
    """Index of the segment holding station s (m): the last i with
    stations[i] ≤ s, within [0, k − 2] (a vertex belongs to the segment that
    starts there, the end point to the last segment)."""
    i = np.searchsorted(stations, s, "right") - 1
    return min(max(i, 0), stations.size - 2)


@numba.njit(cache=True)
def _segments_of(stations, s):
    out = np.empty(s.size, dtype=np.int64)
    for i in range(s.size):
        out[i] = segment_of(stations, s[i])
    return out


@numba.njit(cache=True, _nrt=False)  # allocates nothing: no reference counts
def distance2_to_segment(x, y, k, points, tangents, lengths):
    """Squared distance (m²) from the point (x, y) to segment k:
    |r − τ t|² with r = p − a_k, τ = clip(r · t, 0, L_k)."""
    rx = x - points[k, 0]
    ry = y - points[k, 1]
    tx, ty = tangents[k, 0], tangents[k, 1]
    tau = min(max(rx * tx + ry * ty, 0.0), lengths[k])
    dx = rx - tau * tx
    dy = ry - tau * ty
    return dx * dx + dy * dy


@numba.njit(cache=True, _nrt=False)  # allocates nothing: no reference counts
def nearest_segment(x, y, lo, hi, points, tangents, lengths):
    """The segment among lo..hi (inclusive) closest to (x, y), and its squared
    distance (m²); a tie goes to the first."""
    best = lo
    best_d2 = distance2_to_segment(x, y, lo, points, tangents, lengths)
    for k in range(lo + 1, hi + 1):
        d2 = distance2_to_segment(x, y, k, points, tangents, lengths)
        if d2 < best_d2:
            best, best_d2 = k, d2
    return best, best_d2


@numba.njit(cache=True, _nrt=False)  # allocates nothing: no reference counts
def closest_segment(x, y, guess, local, ahead, behind, jump, geo):
    """The segment the point (x, y) projects onto. Global (every segment)
    unless ``local``; then the segments holding stations
    [guess − behind, guess + ahead] (m), replaced by the global answer only
    when that is closer by more than ``jump`` (m), looked for only when the
    window's distance exceeds ``jump``."""
    points, stations, lengths, tangents, _, _ = geo
    last = lengths.size - 1
    if not local:
        return nearest_segment(x, y, 0, last, points, tangents, lengths)[0]
    length = stations[-1]
    lo = segment_of(stations, min(max(guess - behind, 0.0), length))
    hi = segment_of(stations, min(max(guess + ahead, 0.0), length))
    seg, d2 = nearest_segment(x, y, lo, hi, points, tangents, lengths)
    if d2 > jump * jump:
        seg_g, d2_g = nearest_segment(x, y, 0, last, points, tangents, lengths)
        if math.sqrt(d2_g) < math.sqrt(d2) - jump:
            seg = seg_g
    return seg


@numba.njit(cache=True, _nrt=False)  # allocates nothing: no reference counts
def project_point(x, y, guess, local, ahead, behind, jump, geo):
    """Closest-point projection of the NED point (x, y) (m), see
    :meth:`Path.project`: (station, along, e, n_x, n_y, ψ_path, segment).

    On segment k (start a, tangent t, right normal n, length L, station s_k),
    with r = p − a and τ = r · t: e = r · n, station = s_k + clip(τ, 0, L),
    along = s_k + τ, ψ_path = ψ_k. When the clamp stops τ at an interior
    vertex v and p lies in the wedge outside the turn
    ((p − v) · t_in ≥ 0 ≥ (p − v) · t_out), v is the closest point:
    e = ±|p − v| (sign of (p − v) · b, b the normals' bisector), n = ±(p − v)/|p − v|
    (b when p = v), ψ_path = atan2(−n_x, n_y) and station = along = s_v."""
    points, stations, lengths, tangents, normals, headings = geo
    seg = closest_segment(x, y, guess, local, ahead, behind, jump, geo)
    r0 = x - points[seg, 0]
    r1 = y - points[seg, 1]
    n0, n1 = normals[seg, 0], normals[seg, 1]
    tau = r0 * tangents[seg, 0] + r1 * tangents[seg, 1]
    e = r0 * n0 + r1 * n1
    psi = headings[seg]
    station = stations[seg] + min(max(tau, 0.0), lengths[seg])
    along = stations[seg] + tau
    if tau < 0.0 and seg > 0:
        v = seg
    elif tau > lengths[seg] and seg < lengths.size - 1:
        v = seg + 1
    else:
        return station, along, e, n0, n1, psi, seg
    # Only the wedge outside the turn has the vertex as its closest point;
    # elsewhere (a window edge cut the neighbour off) keep the lateral offset.
    v0 = x - points[v, 0]
    v1 = y - points[v, 1]
    if v0 * tangents[v - 1, 0] + v1 * tangents[v - 1, 1] < 0.0 or v0 * tangents[v, 0] + v1 * tangents[v, 1] > 0.0:
        return station, along, e, n0, n1, psi, seg
    b0 = normals[v - 1, 0] + normals[v, 0]
    b1 = normals[v - 1, 1] + normals[v, 1]
    if not math.hypot(b0, b1) > 1e-9:  # a 180° reversal has no bisector: the incoming side
        b0, b1 = normals[v - 1, 0], normals[v - 1, 1]
    b = math.hypot(b0, b1)
    b0, b1 = b0 / b, b1 / b
    sign = 1.0 if v0 * b0 + v1 * b1 >= 0.0 else -1.0
    d = math.hypot(v0, v1)
    if d > 0.0:
        n0, n1 = sign * v0 / d, sign * v1 / d
    else:
        n0, n1 = b0, b1
    return stations[v], stations[v], sign * d, n0, n1, math.atan2(-n0, n1), seg


@numba.njit(cache=True)
def _project_points(p, guess, local, ahead, behind, jump, geo):
    n = p.shape[0]
    station, along, e = np.empty(n), np.empty(n), np.empty(n)
    normal, psi, seg = np.empty((n, 2)), np.empty(n), np.empty(n, dtype=np.int64)
    for i in range(n):
        (station[i], along[i], e[i], normal[i, 0], normal[i, 1], psi[i],
         seg[i]) = project_point(p[i, 0], p[i, 1], guess[i], local, ahead, behind, jump, geo)
    return station, along, e, normal, psi, seg


# --------------------------------------------------------------- seed paths
def sine_path(depth: float = 0.0) -> Path:
    """Seed Eq. 23: x = t, y = 80 sin(πt/80), t ∈ [0 : 0.25 : 360] (1441
    points, 829.76 m), NED metres."""
    t = np.linspace(0.0, 360.0, 1441)
    return Path(np.column_stack([t, 80.0 * np.sin(np.pi * t / 80.0)]), depth, "sine")


def circle_path(depth: float = 0.0, lead_in=None) -> Path:
    """Seed Eq. 24: x = 55 + 40 cos t, y = 40 sin t, t ∈ [π : −π/400 : −π]
    (801 points, 251.33 m), starting and ending at (15, 0) heading east.

    ``lead_in`` (x, y): a start point prepended to the circle; the seed starts
    the vehicle at (5, −5), which adds 11.18 m to (15, 0).
    """
    t = np.pi - np.arange(801) * (np.pi / 400.0)
    pts = np.column_stack([55.0 + 40.0 * np.cos(t), 40.0 * np.sin(t)])
    pts[-1] = pts[0]  # t = −π closes the loop exactly (avoid 1e-15 offsets)
    if lead_in is not None:
        start = np.asarray(lead_in, dtype=float)
        if start.shape != (2,) or not np.all(np.isfinite(start)):
            raise PathError(f"lead_in: expected a finite NED (x, y) point, got {lead_in!r}")
        pts = np.vstack([start, pts])
    return Path(pts, depth, "circle")


def rectangle_path(depth: float = 0.0) -> Path:
    """Seed Eq. 25 corners (10,20)→(50,60)→(−30,140)→(−70,100)→(10,20), NED
    metres: a 40√2 × 80√2 m rectangle rotated 45°, 339.41 m around."""
    corners = [(10.0, 20.0), (50.0, 60.0), (-30.0, 140.0), (-70.0, 100.0), (10.0, 20.0)]
    return Path(np.array(corners), depth, "rectangle")


def waypoint_path(points, depth: float = 0.0, name: str = "waypoints") -> Path:
    """Any polyline of NED (x, y) points (m) at depth z (m)."""
    return Path(points, depth, name)


SEED_PATHS = {"sine": sine_path, "circle": circle_path, "rectangle": rectangle_path}


def seed_path(name: str, depth: float = 0.0) -> Path:
    """One of the seed's paths by name: 'sine', 'circle', 'rectangle'
    (the obstacle case is :func:`seed_obstacle_field`)."""
    if name not in SEED_PATHS:
        raise PathError(f"path: unknown seed path {name!r}; choose one of {', '.join(SEED_PATHS)}")
    return SEED_PATHS[name](depth=depth)


# ---------------------------------------------------------------- obstacles
@dataclass(frozen=True)
class Obstacle:
    """A vertical circular cylinder: centre NED (x, y) and radius (m)."""

    x: float
    y: float
    radius: float

    def __post_init__(self):
        for name in ("x", "y", "radius"):
            value = getattr(self, name)
            try:
                value = float(value)
            except (TypeError, ValueError):
                raise PathError(f"obstacle {name}: must be a number of metres, got {value!r}") from None
            if not math.isfinite(value):
                raise PathError(f"obstacle {name}: must be finite, got {value}")
            object.__setattr__(self, name, value)
        if self.radius <= 0.0:
            raise PathError(f"obstacle radius: must be > 0 m, got {self.radius:g}")


@dataclass(frozen=True)
class ObstacleField:
    """A planning problem: NED start and target (x, y) (m), obstacles, and the
    clearance (m) the path keeps from every obstacle edge."""

    start: tuple[float, float]
    target: tuple[float, float]
    obstacles: tuple[Obstacle, ...]
    clearance: float = DEFAULT_CLEARANCE_M

    def plan(self, depth: float = 0.0) -> Path:
        return plan_path(self.start, self.target, self.obstacles, self.clearance, depth=depth)


def seed_obstacle_field() -> ObstacleField:
    """The seed's obstacle case (§4, Fig. 16): (0, 0) → (100, 100) NED among
    circular obstacles.

    The seed gives neither the obstacle positions nor their radii; these seven
    are OURS: a barrier of three across the diagonal at (50, 50) plus four
    scattered ones, placed so that the shortest path with the default
    clearance is 150.57 m, like the seed's 150.54 m tracked length.
    """
    obstacles = (
        Obstacle(22.0, 18.0, 5.0),
        Obstacle(38.0, 62.0, 7.4),  # the three middle ones overlap (once
        Obstacle(50.0, 50.0, 8.0),  # inflated) into a barrier across the
        Obstacle(62.0, 38.0, 7.4),  # straight line
        Obstacle(40.0, 75.0, 5.0),
        Obstacle(78.0, 84.0, 5.0),
        Obstacle(88.0, 62.0, 4.0),
    )
    return ObstacleField((0.0, 0.0), (100.0, 100.0), obstacles, DEFAULT_CLEARANCE_M)


def _point(value, name):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise PathError(f"{name}: expected a NED (x, y) point in metres, got {value!r}") from None
    if arr.shape != (2,):
        raise PathError(f"{name}: expected a NED (x, y) point in metres, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise PathError(f"{name}: must be finite, got ({arr[0]}, {arr[1]})")
    return arr


def _segment_clear(a, b, centres, radii, skip=()):
    """True when segment a–b stays at least radii from every centre (within
    a relative 1e-9 for the circles it is tangent to)."""
    d = b - a
    dd = float(d @ d)
    r = centres - a
    tau = np.clip(r @ d / dd, 0.0, 1.0) if dd > 0 else np.zeros(len(centres))
    gap = np.hypot(*(r - tau[:, None] * d).T) - radii
    gap[list(skip)] = np.inf
    return bool(np.all(gap >= -1e-9 * (1.0 + radii)))


def _arc_clear(i, phi0, sweep, centres, radii):
    """True when the arc on circle i from angle phi0 sweeping ``sweep`` (rad,
    signed: + counter-clockwise in the x-y plane) stays outside every other
    circle. The distance from a point at angle φ on circle i to centre j grows
    with |φ − θ_j| (θ_j the bearing of centre j), so the arc's closest point
    to j is at the arc angle nearest θ_j."""
    c, big_r = centres[i], radii[i]
    for j in range(len(radii)):
        if j == i:
            continue
        v = centres[j] - c
        dist = math.hypot(v[0], v[1])
        theta = math.atan2(v[1], v[0])
        rel = (theta - phi0) * (1.0 if sweep >= 0 else -1.0) % (2.0 * math.pi)
        span = abs(sweep)
        if rel <= span:
            off = 0.0
        else:
            off = min(rel - span, 2.0 * math.pi - rel)
        closest = math.sqrt(max(big_r**2 + dist**2 - 2.0 * big_r * dist * math.cos(off), 0.0))
        if closest < radii[j] * (1.0 - 1e-9):
            return False
    return True


def plan_path(start, target, obstacles, clearance: float = DEFAULT_CLEARANCE_M, *,
              depth: float = 0.0, spacing: float = 0.25) -> Path:
    """Shortest collision-free path from ``start`` to ``target`` (NED x, y, m)
    among circular ``obstacles``, keeping ``clearance`` (m) from every edge.

    Method: each obstacle is inflated to R = radius + clearance (+ 2 mm for
    chord sagitta). The shortest path among disks is made of straight
    tangent segments and arcs of the inflated circles, joined tangentially
    (the tangent or visibility graph, cf. LaValle, Planning Algorithms §6.2;
    Chen & Wang's shortest paths among disks). Nodes are tangent points
    with a turning sense (clockwise / counter-clockwise) so an arc always
    continues the way its tangent arrived; segments and arcs that enter
    another inflated circle are dropped; Dijkstra finds the shortest.

    The result is G1 (heading continuous): its curvature is 0 on segments and
    1/R on arcs, so the heading turns at most 1/(min radius + clearance) rad
    per metre — no extra smoothing is needed. Arcs are sampled with chords
    no longer than ``spacing`` (m); straight segments are sampled at
    ``spacing`` too. A final check measures every sampled segment against
    every obstacle and raises PathError if one comes closer than clearance.
    """
    p0 = _point(start, "start")
    p1 = _point(target, "target")
    try:
        clearance = float(clearance)
    except (TypeError, ValueError):
        raise PathError(f"clearance: must be a number of metres, got {clearance!r}") from None
    if not math.isfinite(clearance) or clearance < 0.0:
        raise PathError(f"clearance: must be >= 0 m (vehicle half-size + margin), got {clearance:g}")
    if not (math.isfinite(spacing) and spacing > 0.0):
        raise PathError(f"spacing: must be > 0 m, got {spacing:g}")
    obs = []
    for k, o in enumerate(obstacles):
        if not isinstance(o, Obstacle):
            raise PathError(f"obstacles[{k}]: expected an Obstacle(x, y, radius), got {type(o).__name__}")
        obs.append(o)
    if np.allclose(p0, p1, atol=0.0, rtol=0.0):
        raise PathError("target: equals start; give two different points")
    centres = np.array([[o.x, o.y] for o in obs]).reshape(-1, 2)
    edges = np.array([o.radius for o in obs]) + clearance
    radii = edges + _ARC_SAGITTA_M
    for name, q in (("start", p0), ("target", p1)):
        if len(obs):
            gap = np.hypot(*(centres - q).T) - edges
            k = int(np.argmin(gap))
            if gap[k] < 0.0:
                raise PathError(
                    f"{name}: ({q[0]:g}, {q[1]:g}) is within clearance {clearance:g} m of obstacle {k} "
                    f"at ({obs[k].x:g}, {obs[k].y:g}) radius {obs[k].radius:g} m; move it or lower clearance"
                )
            if gap[k] < _ARC_SAGITTA_M:
                radii[k] = edges[k] + 0.5 * gap[k]  # the point touches the inflated circle: shrink the margin
    pieces = _tangent_graph_path(p0, p1, centres, radii)
    if pieces is None:
        raise PathError(
            f"obstacles: no collision-free path from ({p0[0]:g}, {p0[1]:g}) to ({p1[0]:g}, {p1[1]:g}) "
            f"with clearance {clearance:g} m; remove obstacles or lower clearance"
        )
    pts = _sample_pieces(pieces, centres, radii, spacing)
    path = Path(pts, depth, "planned")
    _check_clearance(path, centres, edges, clearance)
    return path


@numba.njit(cache=True)
def _gaps(centres, edges, geo):
    """(segments, obstacles) distance (m) from each path segment to each
    obstacle's edge, by :func:`distance2_to_segment` from its centre."""
    points, _, lengths, tangents, _, _ = geo
    gap = np.empty((lengths.size, edges.size))
    for k in range(lengths.size):
        for j in range(edges.size):
            gap[k, j] = math.sqrt(distance2_to_segment(centres[j, 0], centres[j, 1], k, points, tangents,
                                                       lengths)) - edges[j]
    return gap


def _check_clearance(path: Path, centres, edges, clearance):
    if len(edges) == 0:
        return
    gap = _gaps(np.ascontiguousarray(centres, dtype=float), np.ascontiguousarray(edges, dtype=float), path.geometry)
    if np.min(gap) < -1e-9:
        s, k = np.unravel_index(np.argmin(gap), gap.shape)
        raise PathError(
            f"obstacles: planned path comes {clearance + gap[s, k]:.3f} m from obstacle {k}, "
            f"less than clearance {clearance:g} m (planner bug); report it"
        )


def _tangents_from_point(q, c, big_r):
    """Tangent points on circle (c, R) seen from external point q: list of
    (point, angle on the circle)."""
    v = q - c
    d = math.hypot(v[0], v[1])
    alpha = math.acos(min(big_r / d, 1.0))
    base = math.atan2(v[1], v[0])
    return [(c + big_r * np.array([math.cos(a), math.sin(a)]), a) for a in (base + alpha, base - alpha)]


def _bitangents(ci, ri, cj, rj):
    """The (up to four) common tangents of two circles as (point on i, point on
    j) pairs: outer (same side) and inner (crossing) tangents."""
    v = cj - ci
    d = math.hypot(v[0], v[1])
    if d == 0.0:
        return []
    v = v / d
    out = []
    for sj in (1.0, -1.0):  # +1 outer, −1 inner
        c = (ri - sj * rj) / d
        if c * c > 1.0:
            continue
        h = math.sqrt(max(1.0 - c * c, 0.0))
        for k in (1.0, -1.0):
            n = np.array([v[0] * c - k * h * v[1], v[1] * c + k * h * v[0]])
            out.append((ci + ri * n, cj + sj * rj * n))
    return out


def _sense(c, point, direction):
    """Turning sense on the circle centred c at ``point`` for travel along
    ``direction``: +1 counter-clockwise, −1 clockwise (x-y plane)."""
    r = point - c
    return 1 if r[0] * direction[1] - r[1] * direction[0] > 0.0 else -1


def _tangent_graph_path(p0, p1, centres, radii):
    """Dijkstra on the tangent graph. Returns a list of pieces
    ('line', a, b) / ('arc', i, phi0, sweep) from p0 to p1, or None."""
    n_obs = len(radii)
    nodes = [("S", p0), ("G", p1)]  # node 0 start, 1 goal; then (circle, angle, sense)
    circle_nodes = [[] for _ in range(n_obs)]  # (angle, sense, node id)
    adj: dict[int, list] = {0: [], 1: []}

    def add_node(i, point, sense):
        c = centres[i]
        phi = math.atan2(point[1] - c[1], point[0] - c[0])
        nid = len(nodes)
        nodes.append(((i, phi, sense), point))
        circle_nodes[i].append((phi, sense, nid))
        adj[nid] = []
        return nid

    def add_line(u, v, a, b, skip):
        if _segment_clear(a, b, centres, radii, skip):
            adj[u].append((v, float(np.hypot(*(b - a))), ("line", a, b)))

    if _segment_clear(p0, p1, centres, radii):
        adj[0].append((1, float(np.hypot(*(p1 - p0))), ("line", p0, p1)))
    for i in range(n_obs):
        for t, _ in _tangents_from_point(p0, centres[i], radii[i]):
            add_line(0, add_node(i, t, _sense(centres[i], t, t - p0)), p0, t, (i,))
        for t, _ in _tangents_from_point(p1, centres[i], radii[i]):
            u = add_node(i, t, _sense(centres[i], t, p1 - t))
            add_line(u, 1, t, p1, (i,))
    for i in range(n_obs):
        for j in range(i + 1, n_obs):
            for ti, tj in _bitangents(centres[i], radii[i], centres[j], radii[j]):
                for (a, ia), (b, ib) in (((ti, i), (tj, j)), ((tj, j), (ti, i))):
                    d = b - a
                    u = add_node(ia, a, _sense(centres[ia], a, d))
                    v = add_node(ib, b, _sense(centres[ib], b, d))
                    add_line(u, v, a, b, (i, j))
    # Arcs: along each circle, each sense, from every node to the next one.
    for i in range(n_obs):
        for sense in (1, -1):
            ring = sorted((phi, nid) for phi, s, nid in circle_nodes[i] if s == sense)
            if len(ring) < 2:
                continue
            if sense < 0:
                ring = ring[::-1]
            for (phi_a, a), (phi_b, b) in zip(ring, ring[1:] + ring[:1]):
                sweep = (phi_b - phi_a) * sense % (2.0 * math.pi) * sense
                if _arc_clear(i, phi_a, sweep, centres, radii):
                    adj[a].append((b, abs(sweep) * radii[i], ("arc", i, phi_a, sweep)))
    dist = {0: 0.0}
    prev: dict[int, tuple] = {}
    heap = [(0.0, 0)]
    done = set()
    while heap:
        d, u = heapq.heappop(heap)
        if u in done:
            continue
        done.add(u)
        if u == 1:
            break
        for v, w, piece in adj[u]:
            nd = d + w
            if nd < dist.get(v, math.inf):
                dist[v] = nd
                prev[v] = (u, piece)
                heapq.heappush(heap, (nd, v))
    if 1 not in done:
        return None
    pieces = []
    u = 1
    while u != 0:
        u, piece = prev[u]
        pieces.append(piece)
    return pieces[::-1]


def _sample_pieces(pieces, centres, radii, spacing):
    pts = [pieces[0][1] if pieces[0][0] == "line" else None]
    for piece in pieces:
        if piece[0] == "line":
            _, a, b = piece
            length = float(np.hypot(*(b - a)))
            m = max(1, math.ceil(length / spacing))
            for f in np.arange(1, m + 1) / m:
                pts.append(a + f * (b - a))
        else:
            _, i, phi0, sweep = piece
            big_r = radii[i]
            # step bounded by the spacing and by the sagitta R(1 − cos(δ/2))
            step = min(spacing / big_r, 2.0 * math.acos(1.0 - min(_ARC_SAGITTA_M / big_r, 1.0)))
            m = max(1, math.ceil(abs(sweep) / step))
            for f in np.arange(1, m + 1) / m:
                phi = phi0 + f * sweep
                pts.append(centres[i] + big_r * np.array([math.cos(phi), math.sin(phi)]))
    pts = np.array(pts)
    # Zero-length tangent segments (circles that touch) repeat a point.
    keep = np.concatenate([[True], np.hypot(*np.diff(pts, axis=0).T) > 1e-9])
    return pts[keep]
