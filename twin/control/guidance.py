"""Path guidance: cross-track error, its rate, and a line-of-sight heading.

Everything here serves a batch of n vehicles (n = 1 included): positions
(n, 2) NED x, y (m), ground velocities (n, 2) NED ẋ, ẏ (m/s), headings (n,)
ψ (rad). The equations are compiled functions of one vehicle
(``los_course_of``, ``ilos_rate_of``, ``crab_angle_of``,
``twin.paths.project_point``) looped over the batch in one compiled call.
The pure function :func:`guide` does one evaluation; :class:`LosGuidance` is
the thin stateful shell that keeps each vehicle's station estimate (so the
projection searches locally forward, see :meth:`twin.paths.Path.project`),
the integral state of integral LOS, and a latched end-of-path flag.

Conventions (NED; Fossen 2021, Handbook of Marine Craft Hydrodynamics and
Motion Control, 2nd ed., ch. 12, LOS and ILOS path following):
    e        signed cross-track error (m), + when the vehicle is to the RIGHT
             (starboard) of the path direction: e = n · (p − c), with c the
             closest path point and n = (−sin ψ_p, cos ψ_p) the right normal
    ė        = n · ṗ, the component of the NED ground velocity along the
             right normal (exact derivative of e away from segment switches)
    ψ_path   path-tangential heading ψ_p at the projection (rad)
    ψ_los    lookahead-based LOS steering:
                 χ_d = ψ_p − atan((e + κ e_int) / Δ)
             with lookahead Δ (m). κ = 0 gives plain LOS. κ > 0 is integral
             LOS (Børhaug, Pavlov & Pettersen 2008; Fossen 2021 ch. 12):
                 ė_int = Δ e / (Δ² + (e + κ e_int)²)
             (e_int in s, κ in m/s), which removes the steady offset a
             constant current causes. With ``crab=True`` χ_d is taken as a
             desired COURSE and the measured crab angle
             β_c = atan2(ẏ, ẋ) − ψ is subtracted, ψ_d = χ_d − β_c, so the
             heading points the ground track (not the bow) at the LOS point;
             this compensates a current without integral state.
    station  arc length of the closest path point (m)
    done     the station is within ``done_distance`` (m) of the end, or the
             vehicle is past the end along the extended last segment
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from twin.errors import ParameterError, PathError
from twin.frames import wrap
from twin.paths import Path, project_point

DEFAULT_LOOKAHEAD_M = 5.0
DEFAULT_DONE_DISTANCE_M = 1.0
# Below this ground speed (m/s) the course, hence the crab angle, is noise.
CRAB_MIN_SPEED_MPS = 0.02


class GuidanceOutput(NamedTuple):
    """One guidance evaluation for n vehicles; every field has shape (n,).

    e (m), e_dot (m/s), psi_path (rad), psi_los (rad, heading reference),
    station (m), done (bool), e_int_dot (ILOS integrator rate, 1; zero when
    κ = 0).
    """

    e: np.ndarray
    e_dot: np.ndarray
    psi_path: np.ndarray
    psi_los: np.ndarray
    station: np.ndarray
    done: np.ndarray
    e_int_dot: np.ndarray


# ------------------------------------------------- the equations, one vehicle
@numba.njit(cache=True)
def los_course_of(psi_path, e, lookahead, e_int, kappa):
    """χ_d = ψ_p − atan((e + κ e_int) / Δ) (rad), wrapped to (−π, π]."""
    return wrap(psi_path - math.atan((e + kappa * e_int) / lookahead))


@numba.njit(cache=True)
def ilos_rate_of(e, e_int, lookahead, kappa):
    """ė_int = Δ e / (Δ² + (e + κ e_int)²) (Børhaug et al. 2008)."""
    s = e + kappa * e_int
    return lookahead * e / (lookahead * lookahead + s * s)


@numba.njit(cache=True)
def crab_angle_of(vx, vy, heading, min_speed):
    """β_c = atan2(ẏ, ẋ) − ψ (rad), wrapped; 0 when |ṗ| ≤ min_speed (m/s)."""
    if not math.hypot(vx, vy) > min_speed:
        return 0.0
    return wrap(math.atan2(vy, vx) - heading)


@numba.njit(cache=True)
def ground_velocity_of(phi, theta, psi, u, v, w):
    """[ẋ ẏ] = the first two rows of J1(Θ) [u v w] (Fossen 2021 Eq. 2.18)."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (cp * ct * u + (-sp * cf + cp * st * sf) * v + (sp * sf + cp * cf * st) * w,
            sp * ct * u + (cp * cf + sf * st * sp) * v + (-cp * sf + st * sp * cf) * w)


# ------------------------------------------------------- the batch, compiled
@numba.njit(cache=True)
def guide_vehicles(geo, p, v, guess, local, e_int, heading, crab, lookahead, kappa, done_distance,
                    ahead, behind, jump):
    """Guidance of n vehicles: the projection, ė = n · ṗ, χ_d (less β_c when
    ``crab``), the ILOS rate (κ > 0) and the end test. Returns the rows
    (e, ė, ψ_path, ψ_los, station, ė_int) as one (6, n) array, and done (n,)."""
    n = p.shape[0]
    length = geo[1][-1]
    out = np.zeros((6, n))
    e, e_dot, psi_path, psi_los, station, rate = out[0], out[1], out[2], out[3], out[4], out[5]
    done = np.empty(n, dtype=np.bool_)
    for i in range(n):
        vx, vy = v[i, 0], v[i, 1]
        station[i], along, e[i], n0, n1, psi_path[i], _ = project_point(p[i, 0], p[i, 1], guess[i], local, ahead,
                                                                        behind, jump, geo)
        e_dot[i] = n0 * vx + n1 * vy
        chi = los_course_of(psi_path[i], e[i], lookahead, e_int[i], kappa)
        if crab:
            chi = wrap(chi - crab_angle_of(vx, vy, heading[i], CRAB_MIN_SPEED_MPS))
        psi_los[i] = chi
        if kappa > 0.0:
            rate[i] = ilos_rate_of(e[i], e_int[i], lookahead, kappa)
        done[i] = station[i] >= length - done_distance or along > length
    return out, done


# ------------------------------------------------- the same, on any arrays
@numba.njit(cache=True)
def _los_courses(psi_path, e, lookahead, e_int, kappa):
    out = np.empty(psi_path.size)
    for i in range(out.size):
        out[i] = los_course_of(psi_path[i], e[i], lookahead, e_int[i], kappa)
    return out


@numba.njit(cache=True)
def _ilos_rates(e, e_int, lookahead, kappa):
    out = np.empty(e.size)
    for i in range(out.size):
        out[i] = ilos_rate_of(e[i], e_int[i], lookahead, kappa)
    return out


@numba.njit(cache=True)
def _crab_angles(vx, vy, heading, min_speed):
    out = np.empty(vx.size)
    for i in range(out.size):
        out[i] = crab_angle_of(vx[i], vy[i], heading[i], min_speed)
    return out


@numba.njit(cache=True)
def _ground_velocities(eta, nu):
    out = np.empty((eta.shape[0], 2))
    for i in range(eta.shape[0]):
        out[i, 0], out[i, 1] = ground_velocity_of(eta[i, 3], eta[i, 4], eta[i, 5], nu[i, 0], nu[i, 1], nu[i, 2])
    return out


def _flat(*arrays):
    """Broadcast to one shape; the flat float arrays and that shape."""
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in arrays))
    return [np.ascontiguousarray(a).ravel() for a in arrays], arrays[0].shape


def los_course(psi_path, e, lookahead: float, e_int=0.0, kappa: float = 0.0):
    """χ_d = ψ_p − atan((e + κ e_int) / Δ) (rad), wrapped to (−π, π]; the
    arguments broadcast."""
    (psi_path, e, e_int), shape = _flat(psi_path, e, e_int)
    return _los_courses(psi_path, e, float(lookahead), e_int, float(kappa)).reshape(shape)[()]


def ilos_rate(e, e_int, lookahead: float, kappa: float):
    """Integral-LOS state rate ė_int = Δ e / (Δ² + (e + κ e_int)²) (Børhaug
    et al. 2008, as in Fossen 2021 ch. 12). Bounded by 1/2 in magnitude, so
    the integrator cannot wind up faster than that."""
    (e, e_int), shape = _flat(e, e_int)
    return _ilos_rates(e, e_int, float(lookahead), float(kappa)).reshape(shape)[()]


def crab_angle(velocity, heading, min_speed: float = CRAB_MIN_SPEED_MPS):
    """β_c = atan2(ẏ, ẋ) − ψ (rad): ground course minus heading, zero where
    the ground speed |(ẋ, ẏ)| is not above ``min_speed`` (m/s); velocity
    (..., 2) NED, heading (...)."""
    v = np.asarray(velocity, dtype=float)
    (vx, vy, heading), shape = _flat(v[..., 0], v[..., 1], heading)
    return _crab_angles(vx, vy, heading, float(min_speed)).reshape(shape)[()]


def ground_velocity(eta, nu) -> np.ndarray:
    """Horizontal NED ground velocity [ẋ ẏ] (n, 2) (m/s) of vehicles with
    Fossen states eta, nu (n, 6): the first two rows of J1(Θ) [u v w]
    (Fossen 2021 Eq. 2.18, ``twin.frames.rotation_matrix``) written out, the
    input guidance needs. Unchecked (the caller's float state arrays)."""
    return _ground_velocities(eta, nu)


def _batch(name, value, n, last=None):
    arr = np.asarray(value, dtype=float)
    want = (n,) if last is None else (n, last)
    if arr.shape != want:
        raise ParameterError(f"{name}: expected shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name}: must be finite (NaN or Inf found)")
    return arr


def _check_gains(lookahead, kappa, done_distance):
    if not (np.isfinite(lookahead) and lookahead > 0.0):
        raise ParameterError(f"lookahead: must be > 0 m, got {lookahead!r}")
    if not (np.isfinite(kappa) and kappa >= 0.0):
        raise ParameterError(f"kappa: integral LOS gain must be >= 0 m/s, got {kappa!r}")
    if not (np.isfinite(done_distance) and done_distance >= 0.0):
        raise ParameterError(f"done_distance: must be >= 0 m, got {done_distance!r}")


def guide(path: Path, position, velocity, station_guess=None, *, lookahead: float = DEFAULT_LOOKAHEAD_M,
          kappa: float = 0.0, e_int=None, heading=None, crab: bool = False,
          done_distance: float = DEFAULT_DONE_DISTANCE_M, ahead: float = 10.0, behind: float = 2.0,
          jump: float = 5.0) -> GuidanceOutput:
    """Evaluate guidance for n vehicles (pure).

    position (n, 2) NED x, y (m); velocity (n, 2) NED ground velocity (m/s);
    station_guess (n,) m or None for a global projection (see
    :meth:`Path.project` for ``ahead``/``behind``/``jump``); e_int (n,) ILOS
    state (s), zeros if None; heading (n,) rad, required when ``crab``.
    """
    if not isinstance(path, Path):
        raise PathError(f"path: expected a twin.paths.Path, got {type(path).__name__}")
    _check_gains(lookahead, kappa, done_distance)
    p = np.asarray(position, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ParameterError(f"position: expected shape (n, 2) of NED x, y, got {p.shape}")
    n = p.shape[0]
    p = _batch("position", p, n, 2)
    v = _batch("velocity", velocity, n, 2)
    e_int = np.zeros(n) if e_int is None else _batch("e_int", e_int, n)
    if station_guess is not None:
        station_guess = _batch("station_guess", station_guess, n)
    if station_guess is not None and (ahead < 0 or behind < 0 or jump < 0):
        raise PathError("ahead, behind, jump: search distances must be >= 0 metres")
    if crab:
        if heading is None:
            raise ParameterError("heading: crab compensation needs the vehicles' headings (n,) in rad")
        heading = _batch("heading", heading, n)
    else:
        heading = None  # not read
    return _guide(path, p, v, station_guess, float(lookahead), float(kappa), e_int, heading, bool(crab),
                  float(done_distance), float(ahead), float(behind), float(jump))


def _guide(path, p, v, station_guess, lookahead, kappa, e_int, heading, crab, done_distance, ahead, behind, jump):
    """``guide`` of checked inputs (p, v (n, 2), e_int (n,), station_guess
    and heading (n,) or None, all finite); the fields are rows of one array."""
    local = station_guess is not None
    guess = station_guess if local else e_int  # unread when global
    rows, done = guide_vehicles(path.geometry, p, v, guess, local, e_int, e_int if heading is None else heading,
                                 crab, lookahead, kappa, done_distance, ahead, behind, jump)
    return GuidanceOutput(rows[0], rows[1], rows[2], rows[3], rows[4], done, rows[5])


class LosGuidance:
    """Stateful LOS guidance for n vehicles on one path.

    Keeps per vehicle: the station estimate (starts at ``station0``, default
    the path start, so a closed path is entered at its beginning and not at
    its end), the ILOS integral e_int (s), and ``done`` latched once true.
    ``ahead`` (m) must exceed the distance a vehicle travels along the path
    between two updates.
    """

    def __init__(self, path: Path, n_vehicles: int = 1, *, lookahead: float = DEFAULT_LOOKAHEAD_M,
                 kappa: float = 0.0, crab: bool = False, done_distance: float = DEFAULT_DONE_DISTANCE_M,
                 station0: float = 0.0, ahead: float = 10.0, behind: float = 2.0, jump: float = 5.0):
        if not isinstance(path, Path):
            raise PathError(f"path: expected a twin.paths.Path, got {type(path).__name__}")
        if int(n_vehicles) != n_vehicles or n_vehicles < 1:
            raise ParameterError(f"n_vehicles: must be a positive integer, got {n_vehicles!r}")
        _check_gains(lookahead, kappa, done_distance)
        self.path = path
        self.n = int(n_vehicles)
        self.lookahead = float(lookahead)
        self.kappa = float(kappa)
        self.crab = bool(crab)
        self.done_distance = float(done_distance)
        self.search = dict(ahead=float(ahead), behind=float(behind), jump=float(jump))
        self.reset(station0)

    def reset(self, station0: float = 0.0) -> None:
        if not (np.isfinite(station0) and 0.0 <= station0 <= self.path.length):
            raise ParameterError(f"station0: must be within [0, {self.path.length:.2f}] m, got {station0!r}")
        self.station = np.full(self.n, float(station0))
        self.e_int = np.zeros(self.n)
        self.done = np.zeros(self.n, dtype=bool)

    def update(self, position, velocity, heading=None, dt: float = 0.0, *, check: bool = True) -> GuidanceOutput:
        """One control step: evaluate :func:`guide` from the kept station,
        then advance the station and (Euler, step ``dt`` s) the ILOS state.

        check=False skips the input validation: position, velocity must then
        be finite float arrays (n, 2), heading (n,) (when ``crab``) and dt a
        finite number ≥ 0 (e.g. inside ``twin.run.ControlStack``, which
        builds them from the engine's state)."""
        if check:
            if not (np.isfinite(dt) and dt >= 0.0):
                raise ParameterError(f"dt: must be >= 0 s, got {dt!r}")
            out = guide(self.path, position, velocity, self.station, lookahead=self.lookahead, kappa=self.kappa,
                        e_int=self.e_int, heading=heading, crab=self.crab, done_distance=self.done_distance,
                        **self.search)
        else:
            s = self.search
            out = _guide(self.path, position, velocity, self.station, self.lookahead, self.kappa, self.e_int,
                         heading, self.crab, self.done_distance, s["ahead"], s["behind"], s["jump"])
        self.station = out.station.copy()
        self.e_int = self.e_int + dt * out.e_int_dot
        self.done = self.done | out.done
        return GuidanceOutput(out.e, out.e_dot, out.psi_path, out.psi_los, out.station, self.done.copy(), out.e_int_dot)
