"""Autopilots: surge and sway speed, depth, roll, pitch and heading.

One PID (speeds: PI) per degree of freedom for a batch of n vehicles
(n = 1 included; one compiled loop, ``autopilot_vehicles``), with the
output in the FRD body wrench τ = [X Y Z K M N]. The
setpoint row is [u_ref v_ref z_ref φ_ref θ_ref ψ_ref] (m/s, m/s, m NED depth,
rad): entry i drives τ_i.

Gains from the vehicle (``gains_from_vehicle``). Per DOF the decoupled
linear model m_i ẍ + d_i ẋ + c_i x = τ_i, with m_i = M_ii (M = M_RB + M_A),
d_i = D_L,ii and c_i the hydrostatic stiffness (roll, pitch:
c = z_g W − z_b B, Fossen 2021 §4.1; others 0), and a chosen natural
frequency ω_n, damping ratio ζ and integral ratio a (``ki_ratio``):

* positions (depth, roll, pitch, heading): PID with derivative on the
  measured rate,
      τ = K_r r − K_p y + K_i ∫(r − y) dt − K_d ẏ,
      K_p = m ω² (1 + 2ζa) − c,  K_d = m ω (2ζ + a) − d,  K_i = a m ω³,
      K_r = m ω²,
  which places the closed-loop poles at (s² + 2ζω s + ω²)(s + aω): the
  designed pair plus an integral pole a decade slower (a = 0.1). The
  reference gain K_r (a setpoint weight, Åström & Hägglund 2006 §3.4)
  puts the loop's zero on that slow pole, so a setpoint step follows
  ω²/(s² + 2ζω s + ω²) exactly, while a constant disturbance is still
  integrated away. With a = 0 this is the textbook K_p = m ω² − c,
  K_d = 2ζω m − d. The form actually computed is wrap-safe:
  τ = K_p e + K_i I − K_d ẏ with e = wrap(r − y) and the weight applied
  through the integral, I += e dt + (K_r − K_p)/K_i · wrap(Δr) at each
  setpoint change Δr (with K_i = 0: + (K_r − K_p) r directly, nonzero only
  for roll and pitch, = c r).
* speeds (surge, sway): PI with feed-forward of the damping at the reference,
  τ = d r + d_Q |r| r + K_p e + K_i ∫e:  K_p = 2ζω m − d,  K_i = m ω².
  For the linear plant the integral of the error then obeys
  m Ë + (d + K_p) Ė + K_i E = 0, the designed ω_n, ζ.

K_p and K_d are clipped at 0 where the plant alone is already stiffer or
more damped than the design (the design is then not met exactly).
Cross-couplings of M (the m z_g terms) and the quadratic damping are left
to the feedback.

Feed-forward. Heave carries the restoring force g_Z(η) = (B − W) cos θ cos φ
(Fossen 2021 Eq. 4.6, here ≈ 2 N down: the vehicle is buoyant). Depth uses
the measured ż = J1 row 3 · [u v w] and the Euler rates J2 [p q r] for the
derivative terms, so a setpoint step gives no derivative kick.

Anti-windup by conditional integration (clamping): the integral of an axis
does not grow by e dt while its output is saturated at ±τ_max and the error
would drive it further into saturation. Roll, pitch and heading errors and
setpoint changes are wrapped to (−π, π].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba
import numpy as np

from twin.errors import ParameterError
from twin.frames import wrap

SETPOINT_NAMES: tuple[str, ...] = ("u", "v", "z", "phi", "theta", "psi")
SPEED_AXES = np.array([True, True, False, False, False, False])
ANGLE_AXES = np.array([False, False, False, True, True, True])

# Design choices per DOF [u v z φ θ ψ] (rad/s): speeds at 1 rad/s, depth at
# 0.5 rad/s (the heave thrusters are few), roll/pitch at 4 rad/s (above the
# passive √(c/m) ≈ 2.8 rad/s, so K_p > 0), heading at 1 rad/s, a decade above
# the path-following loop that commands it.
DEFAULT_OMEGA_N = np.array([1.0, 1.0, 0.5, 4.0, 4.0, 1.0])
DEFAULT_ZETA = np.array([0.9, 0.9, 0.9, 0.9, 0.9, 0.9])
DEFAULT_KI_RATIO = 0.1
# Output limits [X Y Z K M N] (N, N·m): about half of what the healthy
# vehicle delivers at 12 V (−28/+36 N per thruster: surge ≈ 90 N, heave
# ≈ 56 N, roll ≈ 7 N·m, yaw ≈ 21 N·m), so the allocator keeps reserve.
DEFAULT_TAU_MAX = np.array([40.0, 40.0, 30.0, 4.0, 4.0, 10.0])


def _vec6(name: str, value, *, positive: bool = False) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(6, float(arr))
    if arr.shape != (6,):
        raise ParameterError(f"{name} must have 6 entries [{' '.join(SETPOINT_NAMES)}], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains NaN or Inf; pass finite values")
    bad = np.flatnonzero(arr <= 0) if positive else np.flatnonzero(arr < 0)
    if bad.size:
        i = bad[0]
        need = "> 0" if positive else "≥ 0"
        raise ParameterError(f"{name}[{i}] ({SETPOINT_NAMES[i]}) = {arr[i]:g} must be {need}")
    return arr


@dataclass(frozen=True)
class AutopilotGains:
    """Gains and limits per axis [u v z φ θ ψ] → τ [X Y Z K M N].

    kp, ki, kd, kr (6,) ≥ 0: proportional, integral, derivative (on the
    measured rate) and reference gains (units of τ per unit of error,
    error·s, rate, reference); kr = kp means no setpoint weight (the speed
    axes). tau_max (6,) ≥ 0 output limit; d_lin, d_quad (6,) ≥ 0 the damping
    of the speed feed-forward (u, v only); net_buoyancy = B − W (N) for the
    heave feed-forward; anti_windup enables conditional integration."""

    kp: np.ndarray
    ki: np.ndarray
    kd: np.ndarray
    tau_max: np.ndarray
    kr: np.ndarray | None = None
    d_lin: np.ndarray = field(default_factory=lambda: np.zeros(6))
    d_quad: np.ndarray = field(default_factory=lambda: np.zeros(6))
    net_buoyancy: float = 0.0
    anti_windup: bool = True

    def __post_init__(self):
        if self.kr is None:
            object.__setattr__(self, "kr", self.kp)
        for name in ("kp", "ki", "kd", "kr", "tau_max", "d_lin", "d_quad"):
            object.__setattr__(self, name, _vec6(name, getattr(self, name)))
        if not np.isfinite(self.net_buoyancy):
            raise ParameterError(f"net_buoyancy = {self.net_buoyancy!r} must be finite (N)")
        if np.any(self.kd[SPEED_AXES] > 0) or np.any(self.kr[SPEED_AXES] != self.kp[SPEED_AXES]):
            raise ParameterError("kd and kr of u, v must be 0 and kp: the speed loops are PI on the error")
        # Derived once: the setpoint weight through the integral (K_i > 0) or
        # directly (K_i = 0), and the speed feed-forward d r + d_Q |r| r.
        has_i = self.ki > 0
        weight = self.kr - self.kp
        object.__setattr__(self, "_shift", np.divide(weight, self.ki, out=np.zeros(6), where=has_i))
        object.__setattr__(self, "_ff_ref", np.where(has_i, 0.0, weight) + np.where(SPEED_AXES, self.d_lin, 0.0))
        object.__setattr__(self, "_ff_quad", np.where(SPEED_AXES, self.d_quad, 0.0))
        # What the compiled step reads, one (7, 6) table (see autopilot_vehicles).
        object.__setattr__(self, "_table", np.array([getattr(self, name) for name in (
            "kp", "ki", "kd", "tau_max", "_shift", "_ff_ref", "_ff_quad")], dtype=float))


def design_gains(
    m,
    d,
    *,
    c=0.0,
    omega_n=DEFAULT_OMEGA_N,
    zeta=DEFAULT_ZETA,
    ki_ratio=DEFAULT_KI_RATIO,
    tau_max=DEFAULT_TAU_MAX,
    d_quad=0.0,
    net_buoyancy: float = 0.0,
    anti_windup: bool = True,
) -> AutopilotGains:
    """Pole placement on m ẍ + d ẋ + c x = τ per axis (see the module docstring).

    m (6,) kg | kg·m² > 0; d (6,) ≥ 0 linear damping; c (6,) ≥ 0 stiffness;
    omega_n (6,) > 0 rad/s; zeta (6,) > 0; ki_ratio a (scalar or (6,)) ≥ 0,
    the integral pole at a·ω_n on the position axes; tau_max (6,) ≥ 0."""
    m = _vec6("m (mass per DOF)", m, positive=True)
    d = _vec6("d (linear damping)", d)
    c = _vec6("c (stiffness)", c)
    w = _vec6("omega_n", omega_n, positive=True)
    z = _vec6("zeta", zeta, positive=True)
    a = _vec6("ki_ratio", ki_ratio)
    pos = ~SPEED_AXES
    kp = np.maximum(np.where(pos, m * w**2 * (1 + 2 * z * a) - c, 2 * z * w * m - d), 0.0)
    return AutopilotGains(
        kp=kp,
        ki=np.where(pos, a * m * w**3, m * w**2),
        kd=np.maximum(np.where(pos, m * w * (2 * z + a) - d, 0.0), 0.0),
        kr=np.where(pos, m * w**2, kp),
        tau_max=_vec6("tau_max", tau_max),
        d_lin=d,
        d_quad=_vec6("d_quad", d_quad),
        net_buoyancy=float(net_buoyancy),
        anti_windup=anti_windup,
    )


def gains_from_vehicle(vehicle, **design) -> AutopilotGains:
    """``design_gains`` with m = diag(M_RB + M_A), d = D_L, d_Q = D_Q,
    c = (z_g W − z_b B) on roll and pitch, net buoyancy B − W, from a
    ``twin.vehicle.Vehicle``; keyword arguments override the design choices."""
    c_rp = vehicle.r_g[2] * vehicle.W - vehicle.r_b[2] * vehicle.B
    c = np.array([0.0, 0.0, 0.0, c_rp, c_rp, 0.0])
    return design_gains(
        np.diag(vehicle.M),
        vehicle.D_L,
        c=np.maximum(c, 0.0),
        d_quad=vehicle.D_Q,
        net_buoyancy=vehicle.B - vehicle.W,
        **design,
    )


@numba.njit(cache=True)
def derivative_rates(phi, theta, u, v, w, p, q, r):
    """(ż, φ̇, θ̇, ψ̇), the rates of the derivative terms: ż from J1's last
    row, the Euler rates from J2 (Fossen 2021 Eqs. 2.18, 2.41; seed Eqs.
    1–4), written out because only these four entries are needed."""
    sf, cf = math.sin(phi), math.cos(phi)
    st, ct = math.sin(theta), math.cos(theta)
    qr = q * sf + r * cf
    return -st * u + ct * sf * v + ct * cf * w, p + qr * st / ct, q * cf - r * sf, qr / ct


@numba.njit(cache=True)
def _rates(eta, nu):
    """[0, 0, ż, φ̇, θ̇, ψ̇] (n, 6) of :func:`derivative_rates`."""
    out = np.zeros((eta.shape[0], 6))
    for i in range(eta.shape[0]):
        out[i, 2], out[i, 3], out[i, 4], out[i, 5] = derivative_rates(eta[i, 3], eta[i, 4], nu[i, 0], nu[i, 1],
                                                                      nu[i, 2], nu[i, 3], nu[i, 4], nu[i, 5])
    return out


@numba.njit(cache=True)
def autopilot_vehicles(gains, net_buoyancy, anti_windup, setpoint, eta, nu, integral, dt, setpoint_prev):
    """τ (n, 6) and the new integral (n, 6) of n vehicles; per axis k
    (the module docstring): e = r − y (ν for u, v; η else; wrapped on φ, θ,
    ψ), I ← I + shift Δr, τ_u = τ_ff + K_p e + K_i I − K_d ẏ, τ = clip(τ_u,
    ±τ_max), I ← I + e dt unless clamped. ``gains`` is the (7, 6) table
    ``AutopilotGains._table``."""
    kp, ki, kd, tau_max, shift, ff_ref, ff_quad = gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], gains[6]
    n = eta.shape[0]
    tau = np.empty((n, 6))
    new = np.empty((n, 6))
    for i in range(n):
        phi, theta = eta[i, 3], eta[i, 4]
        rate = (0.0, 0.0) + derivative_rates(phi, theta, nu[i, 0], nu[i, 1], nu[i, 2], nu[i, 3], nu[i, 4], nu[i, 5])
        restoring = net_buoyancy * math.cos(phi) * math.cos(theta)  # g_Z(η), Fossen 2021 Eq. 4.6
        for k in range(6):
            r = setpoint[i, k]
            e = r - (nu[i, k] if k < 2 else eta[i, k])
            dr = r - setpoint_prev[i, k]
            if k >= 3:
                e = wrap(e)
                dr = wrap(dr)
            integ = integral[i, k] + shift[k] * dr  # the setpoint weight, through the integral at once
            ff = ff_ref[k] * r + ff_quad[k] * abs(r) * r
            if k == 2:
                ff += restoring
            tau_u = ff + kp[k] * e + ki[k] * integ - kd[k] * rate[k]
            tau[i, k] = min(max(tau_u, -tau_max[k]), tau_max[k])
            deeper = (tau_u > tau_max[k] and e > 0) or (tau_u < -tau_max[k] and e < 0)
            new[i, k] = integ if anti_windup and deeper else integ + e * dt
    return tau, new


def _check_rows(name: str, arr) -> np.ndarray:
    arr = np.asarray(arr, dtype=float)
    if arr.shape[-1:] != (6,):
        raise ParameterError(f"{name} must have 6 entries per vehicle (last axis), got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ParameterError(f"{name} contains NaN or Inf")
    return arr


def autopilot_step(gains: AutopilotGains, setpoint, eta, nu, integral, dt: float, setpoint_prev=None):
    """One control step for n vehicles: returns (τ (n, 6) FRD, new integral (n, 6)).

    setpoint (n, 6) [u v z φ θ ψ]_ref; eta, nu (n, 6) Fossen state; integral
    (n, 6) the integrator states; dt > 0 the control period (s);
    setpoint_prev (n, 6) the previous step's setpoint (None: unchanged).

    I ← I + (K_r − K_p)/K_i · wrap(Δr); τ_u = τ_ff + K_p e + K_i I − K_d ẏ;
    τ = clip(τ_u, ±τ_max); I ← I + e dt except where clamped (see the
    module docstring)."""
    if not (np.isfinite(dt) and dt > 0):
        raise ParameterError(f"dt = {dt!r} must be a positive control period (s)")
    eta = _check_rows("eta", eta)
    nu = _check_rows("nu", nu)
    if eta.ndim != 2 or nu.shape != eta.shape:
        raise ParameterError(f"eta and nu must both have shape (n, 6), got {eta.shape} and {nu.shape}")
    setpoint = _rows_of(eta, _check_rows("setpoint", setpoint), "setpoint")
    integral = _rows_of(eta, _check_rows("integral", integral), "integral")
    if setpoint_prev is not None:
        setpoint_prev = _rows_of(eta, _check_rows("setpoint_prev", setpoint_prev), "setpoint_prev")
    return _autopilot_step(gains, setpoint, eta, nu, integral, dt, setpoint_prev)


def _rows_of(eta, arr, name):
    """arr as (n, 6) rows of eta's n vehicles ((6,) is broadcast)."""
    if arr.shape not in (eta.shape, (6,)):
        raise ParameterError(f"{name} has shape {arr.shape}; expected (6,) or {eta.shape} like eta")
    return np.ascontiguousarray(np.broadcast_to(arr, eta.shape))


def _autopilot_step(gains, setpoint, eta, nu, integral, dt, setpoint_prev):
    """``autopilot_step`` of checked float (n, 6) arrays (setpoint_prev None:
    no setpoint change)."""
    return autopilot_vehicles(gains._table, gains.net_buoyancy, gains.anti_windup, setpoint, eta, nu, integral,
                               float(dt), setpoint if setpoint_prev is None else setpoint_prev)


class Autopilot:
    """The integrators of n vehicles around ``autopilot_step``."""

    def __init__(self, gains: AutopilotGains, n: int = 1):
        if not (isinstance(n, (int, np.integer)) and n >= 1):
            raise ParameterError(f"n = {n!r} must be a positive number of vehicles")
        self.gains = gains
        self.integral = np.zeros((int(n), 6))
        self.setpoint_prev: np.ndarray | None = None
        self._fresh: np.ndarray | None = None  # vehicles whose last setpoint was forgotten

    def step(self, setpoint, eta, nu, dt: float, *, check: bool = True) -> np.ndarray:
        """τ (n, 6) FRD for the current state; advances the integrators.

        check=False skips the input validation: setpoint, eta, nu must then
        be finite float arrays (n, 6) (setpoint also (6,)) and dt > 0 (e.g.
        inside ``twin.control.stack.ControlStack``)."""
        shape = self.integral.shape
        if check:
            setpoint = _check_rows("setpoint", setpoint)
            if setpoint.shape not in (shape, (6,)):
                raise ParameterError(f"setpoint has shape {setpoint.shape}; this autopilot drives {shape[0]} vehicles")
            if not (np.isfinite(dt) and dt > 0):
                raise ParameterError(f"dt = {dt!r} must be a positive control period (s)")
            eta = _check_rows("eta", eta)
            nu = _check_rows("nu", nu)
            for name, arr in (("eta", eta), ("nu", nu)):
                if arr.shape != shape:
                    raise ParameterError(f"{name} has shape {arr.shape}; this autopilot drives {shape[0]} vehicles")
        own = np.empty(shape)  # our own copy, kept as the next step's previous setpoint
        own[...] = setpoint
        setpoint = own
        prev = self.setpoint_prev
        if prev is not None and self._fresh is not None:
            prev = np.where(self._fresh[:, None], setpoint, prev)
        self._fresh = None
        tau, self.integral = _autopilot_step(self.gains, setpoint, eta, nu, self.integral, dt, prev)
        self.setpoint_prev = setpoint
        return tau

    def reset(self, mask=None) -> None:
        """Zero the integrators and forget the last setpoint (of the vehicles
        where ``mask`` is True): the next setpoint counts as no change."""
        if mask is None:
            self.integral[:] = 0.0
            self.setpoint_prev = None
            self._fresh = None
        else:
            mask = np.broadcast_to(np.asarray(mask, dtype=bool), (len(self.integral),))
            self.integral[mask] = 0.0
            self._fresh = mask.copy() if self._fresh is None else self._fresh | mask

