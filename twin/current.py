"""Ocean-current fields behind one interface: ``velocity(t, position)``.

``position`` is NED (..., 3) in m, ``t`` the simulated time in s; the result
is the water velocity in NED (..., 3) in m/s. Fields are deterministic
functions of (t, position): a random field draws its realisation from the
``numpy.random.Generator`` it is built with, so the same seed gives the same
current whatever the order of the queries.

Every field also has a compiled form for the engines' numba loops:
``compiled(t_end)`` returns ``(kind, params, table)``, a kind code and two
float arrays, valid for times up to ``t_end``; ``current_at`` evaluates it
for one vehicle. ``velocity`` and ``current_at`` are the same arithmetic.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol, runtime_checkable

import numba
import numpy as np

from twin.errors import ParameterError


def _check(name: str, value: float, *, positive: bool = False, nonnegative: bool = False) -> float:
    value = float(value)
    if not np.isfinite(value):
        raise ParameterError(f"current parameter {name} = {value} is not finite")
    if positive and value <= 0:
        raise ParameterError(f"current parameter {name} = {value} must be > 0")
    if nonnegative and value < 0:
        raise ParameterError(f"current parameter {name} = {value} must be ≥ 0")
    return value


def horizontal_velocity(speed, direction_rad) -> np.ndarray:
    """Current flowing *towards* ``direction_rad`` (rad from north, clockwise) at
    ``speed`` m/s → NED velocity (..., 3) with no vertical part."""
    speed = np.asarray(speed, dtype=float)
    direction_rad = np.asarray(direction_rad, dtype=float)
    return np.stack([speed * np.cos(direction_rad), speed * np.sin(direction_rad), np.zeros_like(speed * direction_rad)], axis=-1)


# Kind codes of the compiled form (``compiled``, ``current_at``).
UNIFORM = 0  # params = [v_N, v_E, v_D]
PER_VEHICLE = 1  # table (n, 3): vehicle i's NED velocity
DEPTH_PROFILE = 2  # params = [V_surface, direction, h, exponent]
SAMPLED = 3  # params = [dt_s]; table (m, 2): speed, direction at t = k dt_s


@numba.njit(cache=True, inline="always")
def current_at(kind, params, table, t, vehicle, position, out):
    """out (3,) = the current (m/s, NED) at time t (s) and NED position (3,)
    (m) for vehicle index ``vehicle`` of a batch, from a field's compiled
    form (``compiled``): the equations of the fields' ``velocity``."""
    if kind == UNIFORM:
        out[0], out[1], out[2] = params[0], params[1], params[2]
    elif kind == PER_VEHICLE:
        out[0], out[1], out[2] = table[vehicle, 0], table[vehicle, 1], table[vehicle, 2]
    elif kind == DEPTH_PROFILE:
        h = params[2]
        z = min(max(position[2], 0.0), h)
        speed = params[0] * ((h - z) / h) ** params[3]
        out[0], out[1], out[2] = speed * np.cos(params[1]), speed * np.sin(params[1]), 0.0
    else:  # SAMPLED: linear interpolation between samples
        k = max(t, 0.0) / params[0]
        i = min(int(k), table.shape[0] - 2)
        f = k - i
        speed = (1 - f) * table[i, 0] + f * table[i + 1, 0]
        direction = (1 - f) * table[i, 1] + f * table[i + 1, 1]
        out[0], out[1], out[2] = speed * np.cos(direction), speed * np.sin(direction), 0.0


_NO_TABLE = np.zeros((1, 3))


@runtime_checkable
class CurrentField(Protocol):
    """The current-field interface: ``velocity(t, position)`` is the
    current (m/s, NED) at time t (s) and NED positions (..., 3) (m),
    shape (..., 3); ``describe()`` a one-line summary; ``compiled(t_end)``
    the (kind, params, table) that ``current_at`` evaluates for t ≤ t_end
    (read only; a field constant in time returns the same one every call).
    Engines call ``compiled`` before each advance."""

    def velocity(self, t: float, position: np.ndarray) -> np.ndarray: ...

    def describe(self) -> str: ...

    def compiled(self, t_end: float) -> tuple[int, np.ndarray, np.ndarray]: ...


@dataclass(frozen=True)
class UniformCurrent(CurrentField):
    """A current constant in space and time, NED components (m/s)."""

    velocity_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @classmethod
    def from_speed_direction(cls, speed_mps: float, direction_rad: float, vertical_mps: float = 0.0) -> "UniformCurrent":
        _check("speed_mps", speed_mps, nonnegative=True)
        _check("direction_rad", direction_rad)
        v = horizontal_velocity(speed_mps, direction_rad)
        return cls((float(v[0]), float(v[1]), float(vertical_mps)))

    @classmethod
    def random(cls, rng: np.random.Generator, max_speed_mps: float = 0.08, min_speed_mps: float = 0.0) -> "UniformCurrent":
        """The seed's case (§4): speed uniform in [min, max] m/s, direction uniform."""
        _check("max_speed_mps", max_speed_mps, nonnegative=True)
        if min_speed_mps > max_speed_mps:
            raise ParameterError(f"current min_speed_mps {min_speed_mps} exceeds max_speed_mps {max_speed_mps}")
        return cls.from_speed_direction(rng.uniform(min_speed_mps, max_speed_mps), rng.uniform(-np.pi, np.pi))

    def velocity(self, t, position):
        v = np.empty(np.shape(position) if np.ndim(position) > 1 else 3)
        v[...] = self.velocity_ned
        return v

    def describe(self) -> str:
        return f"uniform {np.linalg.norm(self.velocity_ned):.3f} m/s"

    def compiled(self, t_end: float = 0.0):
        return self._compiled

    @cached_property
    def _compiled(self):  # constant in time: built once per field
        return UNIFORM, np.array(self.velocity_ned, dtype=float), _NO_TABLE


@dataclass
class GaussMarkovCurrent(CurrentField):
    """Speed and direction as first-order Gauss–Markov processes (Fossen 2021 §8.1,
    Eq. 8.7): V̇ + μ V = w, w white with intensity ``sigma``, V kept in
    [min, max] by reflection; the direction wanders the same way around its
    mean. Sampled on a grid of ``dt_s`` and linearly interpolated, extended on
    demand; the realisation depends only on the generator's seed, provided
    nothing else draws from that generator once the field is built (the
    engines' ``compiled`` draws ahead to the end of each advance).

    mean_speed_mps, time_constant_s (1/μ), sigma (m/s/√s) for the speed;
    direction_rad mean, direction_sigma (rad/√s) for the direction.
    """

    mean_speed_mps: float
    rng: np.random.Generator
    time_constant_s: float = 300.0
    sigma: float = 0.002
    min_speed_mps: float = 0.0
    max_speed_mps: float = 0.08
    direction_rad: float = 0.0
    direction_sigma: float = 0.01
    dt_s: float = 1.0
    _samples: np.ndarray = field(default=None, repr=False, compare=False)  # (capacity, 2): speed, direction
    _count: int = field(default=0, repr=False, compare=False)

    def __post_init__(self):
        _check("mean_speed_mps", self.mean_speed_mps, nonnegative=True)
        _check("time_constant_s", self.time_constant_s, positive=True)
        _check("sigma", self.sigma, nonnegative=True)
        _check("dt_s", self.dt_s, positive=True)
        _check("direction_sigma", self.direction_sigma, nonnegative=True)
        if not (0 <= self.min_speed_mps <= self.mean_speed_mps <= self.max_speed_mps):
            raise ParameterError(
                "Gauss–Markov current needs 0 ≤ min_speed_mps ≤ mean_speed_mps ≤ max_speed_mps, got "
                f"{self.min_speed_mps}, {self.mean_speed_mps}, {self.max_speed_mps}"
            )
        self._samples = np.zeros((64, 2))
        self._samples[0] = self.mean_speed_mps, self.direction_rad
        self._count = 1

    def _extend(self, n: int) -> None:
        """Draw samples until there are ``n``; the k-th sample depends only
        on the generator's seed and k, not on when it is drawn."""
        if n <= self._count:
            return
        if n > len(self._samples):
            grown = np.zeros((max(n, 2 * len(self._samples)), 2))
            grown[:self._count] = self._samples[:self._count]
            self._samples = grown
        # Exact discretisation of the OU process over dt_s.
        a = np.exp(-self.dt_s / self.time_constant_s)
        s_v = self.sigma * np.sqrt(self.time_constant_s / 2 * (1 - a * a))
        s_d = self.direction_sigma * np.sqrt(self.time_constant_s / 2 * (1 - a * a))
        lo, hi = self.min_speed_mps, self.max_speed_mps
        samples = self._samples
        for k in range(self._count, n):
            v = self.mean_speed_mps + a * (samples[k - 1, 0] - self.mean_speed_mps) + s_v * self.rng.standard_normal()
            if hi > lo:  # reflect into [lo, hi]
                while v < lo or v > hi:
                    v = 2 * lo - v if v < lo else 2 * hi - v
            else:
                v = lo
            d = self.direction_rad + a * (samples[k - 1, 1] - self.direction_rad) + s_d * self.rng.standard_normal()
            samples[k] = v, d
        self._count = n

    def speed_direction(self, t: float) -> tuple[float, float]:
        t = max(float(t), 0.0)
        k = t / self.dt_s
        i = int(k)
        self._extend(i + 2)
        f = k - i
        s = self._samples
        v = (1 - f) * s[i, 0] + f * s[i + 1, 0]
        d = (1 - f) * s[i, 1] + f * s[i + 1, 1]
        return float(v), float(d)

    def compiled(self, t_end: float):
        """The samples up to ``t_end`` (s) and one beyond, for ``current_at``."""
        self._extend(int(max(float(t_end), 0.0) / self.dt_s) + 3)
        return SAMPLED, np.array([self.dt_s]), self._samples[:self._count]

    def velocity(self, t, position):
        position = np.asarray(position, dtype=float)
        v, d = self.speed_direction(t)
        return np.broadcast_to(horizontal_velocity(v, d), position.shape).copy()

    def describe(self) -> str:
        return f"Gauss–Markov mean {self.mean_speed_mps:.3f} m/s, τ {self.time_constant_s:g} s"


@dataclass(frozen=True)
class DepthProfileCurrent(CurrentField):
    """A current that weakens towards the seabed by the 1/7 power law of a
    bottom boundary layer (Soulsby 1997, Dynamics of Marine Sands, §3.3):

    V(z) = V_surface · ((h − z)/h)^(1/7) for 0 ≤ z ≤ h (z depth, m), 0 below h.

    ``surface_speed_mps`` towards ``direction_rad``; ``seabed_depth_m`` = h."""

    surface_speed_mps: float
    direction_rad: float
    seabed_depth_m: float = 30.0
    exponent: float = 1.0 / 7.0

    def __post_init__(self):
        _check("surface_speed_mps", self.surface_speed_mps, nonnegative=True)
        _check("seabed_depth_m", self.seabed_depth_m, positive=True)
        _check("exponent", self.exponent, positive=True)

    def speed_at_depth(self, z) -> np.ndarray:
        z = np.clip(np.asarray(z, dtype=float), 0.0, self.seabed_depth_m)
        return self.surface_speed_mps * ((self.seabed_depth_m - z) / self.seabed_depth_m) ** self.exponent

    def velocity(self, t, position):
        position = np.asarray(position, dtype=float)
        return horizontal_velocity(self.speed_at_depth(position[..., 2]), np.full(position.shape[:-1], self.direction_rad))

    def describe(self) -> str:
        return f"depth profile {self.surface_speed_mps:.3f} m/s at the surface, seabed {self.seabed_depth_m:g} m"

    def compiled(self, t_end: float = 0.0):
        return self._compiled

    @cached_property
    def _compiled(self):  # constant in time: built once per field
        return (DEPTH_PROFILE, np.array([self.surface_speed_mps, self.direction_rad, self.seabed_depth_m, self.exponent]),
                _NO_TABLE)


class BatchUniformCurrent(CurrentField):
    """One uniform current per vehicle of a batch (the tuner's and the
    comparisons' draws): ``velocity`` returns the (n, 3) NED velocities
    (m/s) whatever t and the positions (n, 3)."""

    def __init__(self, velocities_ned: np.ndarray):
        self.v = np.atleast_2d(np.asarray(velocities_ned, dtype=float))
        self._compiled = PER_VEHICLE, np.zeros(1), np.ascontiguousarray(self.v)

    def velocity(self, t, position):
        return self.v

    def describe(self) -> str:
        speed = np.linalg.norm(self.v[:, :2], axis=1)
        return f"uniform per vehicle: {len(self.v)} vehicles at {speed.min():.3f}–{speed.max():.3f} m/s"

    def compiled(self, t_end: float = 0.0):
        return self._compiled
