"""The control stack of one control step, for n vehicles: guidance →
fuzzy controller (seed Table 1) → autopilots → fault-aware allocation →
thruster commands.

    guidance (cross-track e, ė, path heading ψ_path) ─► fuzzy Δψ ─►
    autopilots (ψ_d = ψ_path + Δψ, speed, depth, roll, pitch → τ) ─►
    allocation (effectiveness k, healthy thrust limits → f) ─►
    commands (healthy inverse of the thruster model at the inflow)

The speed loops follow ``speed_reference``. "water" (the seed's setting,
the default): surge at the mission speed through the water, no sway, so
the current sets the vehicle off and only the fuzzy heading correction
brings it back. "ground" (a DVL-equipped variant): the surge and sway loops
track the ground velocity along the commanded course, and their integral
action absorbs the current.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np

from twin.control.allocation import Allocator, MissionRequirements, allocate_vehicles, mission_capability
from twin.control.autopilot import Autopilot, autopilot_vehicles, gains_from_vehicle
from twin.control.fuzzy import FuzzyController, mamdani
from twin.control.guidance import LosGuidance, guide_vehicles, ground_velocity_of
from twin.current import current_at
from twin.errors import ParameterError
from twin.hydro import body_current
from twin.thruster import ThrusterParams, check_inputs, healthy_command, raise_for_status, thrust_limits

SPEED_REFERENCES = ("ground", "water")
# The mission ends when the guidance reaches the path's end (its station, the
# closest path point, is there, however far off the path the vehicle is); it
# counts as completed only if the vehicle is then within this distance of the
# path. Nothing after the end is scored: a vehicle is not left to drift.
ARRIVAL_RADIUS_M = 3.0


@dataclass
class StepInfo:
    """What one control step computed, for the series and the recorder."""

    e: np.ndarray
    e_dot: np.ndarray
    heading_ref: np.ndarray
    fuzzy_output: np.ndarray
    tau: np.ndarray
    command: np.ndarray
    done: np.ndarray  # the path's end reached (the mission is over)
    arrived: np.ndarray  # ... and within ARRIVAL_RADIUS_M of the path there


KERNEL_STATION = 2  # index in ``ControlStack.kernel_args`` of the guidance stations (n,) m, updated in place


class ControlStack:
    """Guidance → fuzzy → autopilots → allocation → commands for n vehicles.

    ``fuzzy_means`` (n, 14) or (n, 21) gives each vehicle its own membership means (the
    tuner's candidates); None uses the controller's own."""

    def __init__(self, vehicle, thruster_params: ThrusterParams, path, speed_mps: float, n: int,
                 fuzzy: FuzzyController | None = None, fuzzy_means=None, station0: float = 0.0,
                 speed_reference: str = "water"):
        if not (np.isfinite(speed_mps) and speed_mps > 0):
            raise ParameterError(f"mission speed_mps = {speed_mps!r} must be > 0")
        self.vehicle = vehicle
        self.params = thruster_params
        self.path = path
        self.speed = float(speed_mps)
        self.n = n
        self.fuzzy = fuzzy if fuzzy is not None else FuzzyController()
        # Validated once here, so the hot path can skip it (check=False below).
        self.fuzzy_means = None if fuzzy_means is None else self.fuzzy.check_means(fuzzy_means)
        if self.fuzzy_means is not None and self.fuzzy_means.shape[0] != n:
            raise ParameterError(f"fuzzy_means has {self.fuzzy_means.shape[0]} rows; expected one per vehicle ({n})")
        if speed_reference not in SPEED_REFERENCES:
            raise ParameterError(f"speed_reference {speed_reference!r} is not one of {', '.join(SPEED_REFERENCES)}")
        self.speed_reference = speed_reference
        self.guidance = LosGuidance(path, n, station0=station0, ahead=10.0)
        self.autopilot = Autopilot(gains_from_vehicle(vehicle), n)
        self.allocator = Allocator(vehicle.allocation_matrix)
        self._limits = {}  # rounded supply voltage → (lo, hi), each (6,)
        self._rows_key = self._rows = None  # the vehicles' voltage bins → their limit rows
        self.requirements = MissionRequirements.from_vehicle(vehicle)
        self._fuzzy_rows = self.fuzzy.kernel_rows(self.fuzzy_means)  # what ``stack_step`` takes of the fuzzy controller
        self._no_prev = np.zeros((n, 6))
        g = self.guidance
        self._mission = (self.speed, float(path.depth), self.speed_reference == "water", ARRIVAL_RADIUS_M)
        self._guide_args = (path.geometry, g.lookahead, g.kappa, g.crab, g.done_distance, g.search["ahead"],
                            g.search["behind"], g.search["jump"])
        gains = self.autopilot.gains
        self._pilot_args = (gains._table, float(gains.net_buoyancy), bool(gains.anti_windup))
        self._plan = self._plan_args = None
        # The autopilots' last setpoint (n, 6) and whether there is one yet (1,): kept by ``stack_step``.
        self._setpoint_prev = np.zeros((n, 6))
        self._have_prev = np.zeros(1, dtype=np.bool_)

    def limits(self, supply_V: float):
        """Healthy thrust limits (N), each (6,), at one supply voltage, cached to 0.05 V."""
        key = round(float(supply_V) * 20) / 20
        if key not in self._limits:
            lo, hi = thrust_limits(self.params, key)
            self._limits[key] = (np.full(6, float(lo)), np.full(6, float(hi)))
        return self._limits[key]

    def limit_rows(self, supply_V: np.ndarray):
        """Each vehicle's healthy thrust limits at its own supply voltage (n,):
        lo, hi (n, 6) N (``limits``; the last rows are kept while the
        voltages stay in their 0.05 V bins)."""
        keys = round(float(supply_V[0]) * 20) if supply_V.size == 1 else tuple(np.round(supply_V * 20))
        if keys != self._rows_key:
            pairs = [self.limits(k / 20) for k in np.atleast_1d(keys)]
            self._rows = (np.array([lo for lo, _ in pairs]), np.array([hi for _, hi in pairs]))
            self._rows_key = keys
        return self._rows

    def capability(self, k_row: np.ndarray, supply_V: float):
        lo, hi = self.limits(supply_V)
        return mission_capability(self.vehicle.allocation_matrix, k_row, lo, hi, self.requirements)

    def step(self, eta, nu, k, supply_V, inflow, dt: float, nu_c=None) -> StepInfo:
        """One control step (``stack_step``, one compiled call); ``nu_c`` (n, 6)
        the current in body axes (read for the "water" speed reference).
        Inputs come from the engine and the loop, already float (n, 6); the
        components skip their input checks. Advances the guidance station,
        the ILOS and autopilot integrators and the allocator's warm start."""
        out = stack_step(eta, nu, self._no_prev if nu_c is None else nu_c, supply_V, inflow, float(dt),
                         self.kernel_args(k, supply_V))
        e, e_dot, chi, d_chi, tau, command, done, arrived, status = out
        raise_for_status(status, supply_V, "thrust_N")
        return StepInfo(e, e_dot, chi, d_chi, tau, command, done, arrived)

    def kernel_args(self, k, supply_V) -> tuple:
        """What ``stack_step`` takes of the stack under effectiveness k (n, 6) and
        supply voltages (n,): its constants, the allocation plan and limits for
        them, and the state arrays it updates in place. Valid while k and the
        supply voltages' 0.05 V bins (``limit_keys``) stay the same."""
        gd, ap = self.guidance, self.autopilot
        plan = self.allocator.plan_for(k, check=False)
        warm = self.allocator.warm_start(plan, self.n)
        lo, hi = self.limit_rows(supply_V)
        if ap._fresh is not None:
            raise ParameterError("the control stack does not reset single autopilots; reset the whole stack")
        if plan is not self._plan:  # the plan's arrays, as the kernel takes them, once per plan
            self._plan = plan
            self._plan_args = (plan.B_k, plan.A, plan.A_pinv, plan.E, plan.sqrt_q, plan.rows, plan.free_A,
                               plan.free_E, plan.free_known, plan.row_of(self.n))
        return (self._mission, self._guide_args, gd.station, gd.e_int, gd.done, self._fuzzy_rows, self._pilot_args,
                ap.integral, self._setpoint_prev, self._have_prev, self._plan_args, lo, hi, self.allocator.max_iter,
                warm, self.params._core)


@numba.njit(cache=True)
def stack_step(eta, nu, nu_c, supply_V, inflow, dt, stack):
    """The stack of the module docstring for n vehicles, in one compiled call,
    on a ``ControlStack.kernel_args`` tuple: mission, guide, station, e_int,
    done, fuzzy, pilot, integral, setpoint_prev, have_prev, plan, lo, hi,
    max_iter, warm, P.

    The constants come in tuples:
    mission = (speed m/s, depth m, water: the speed reference is "water",
    arrival radius m); guide = (path geometry, lookahead, κ, crab, done
    distance, search ahead, behind, jump); fuzzy = the fuzzy controller's
    kernel rows (``mamdani``); pilot = (gains table, B − W, anti-windup);
    plan = the allocation plan's (B_k, A, A⁺, E, Q^½, rows, free-set
    pseudo-inverses A, E, known, plan row per vehicle); warm = (f, working
    set, warm) of the allocator's stage A.

    Guidance (``guide_vehicles`` on the kept station; station, e_int (Euler
    over dt) and the latched done updated in place) → Δψ = −u of Table 1
    (``mamdani``) → ψ_d = ψ_path + Δψ and the speed setpoints of the speed
    reference (``water``: surge ``speed`` through the water, no sway; else
    the ground velocity along ψ_d in body axes; zero speed once done) →
    autopilots (``autopilot_vehicles``; integral updated in place) →
    allocation (``allocate_vehicles``, limits lo, hi (1, m) N) → the healthy
    inverse thruster model at the supply voltage and inflow (``healthy_command``).
    Returns e, ė, ψ_d, Δψ (n,), τ, command, setpoint (n, 6), done (a copy of
    the latched flags), arrived (done within ``arrival_radius`` m of the
    path) (n,) and the command status (0, or ``check_inputs``' code).
    setpoint_prev (n, 6) becomes this step's setpoint, have_prev (1,) True."""
    (mission, guide, station, e_int, done, fuzzy, pilot, integral, setpoint_prev, have_prev, plan, lo, hi, max_iter,
     warm, P) = stack
    speed, depth, water, arrival_radius = mission
    geo, lookahead, kappa, crab, done_distance, ahead, behind, jump = guide
    gains, net_buoyancy, anti_windup = pilot
    B_k, A, A_pinv, E, sqrt_q, rows, free_A, free_E, free_known, plan_row = plan
    warm_f, warm_side, warm_flag = warm
    n = eta.shape[0]
    p = np.empty((n, 2))
    v = np.empty((n, 2))
    for i in range(n):
        p[i, 0], p[i, 1] = eta[i, 0], eta[i, 1]
        v[i, 0], v[i, 1] = ground_velocity_of(eta[i, 3], eta[i, 4], eta[i, 5], nu[i, 0], nu[i, 1], nu[i, 2])
    g, now_done = guide_vehicles(geo, p, v, station, True, e_int, eta[:, 5].copy(), crab, lookahead, kappa,
                                  done_distance, ahead, behind, jump)
    e, e_dot, psi_path = g[0].copy(), g[1].copy(), g[2]
    u = np.empty(n)
    mamdani(e, e_dot, fuzzy, u)
    d_chi = -u
    chi = psi_path + d_chi
    setpoint = np.zeros((n, 6))
    nu_meas = nu.copy()
    for i in range(n):
        station[i] = g[4, i]
        e_int[i] += dt * g[5, i]
        done[i] = done[i] or now_done[i]
        s = 0.0 if done[i] else speed
        if water:
            setpoint[i, 0] = s
            nu_meas[i, 0] -= nu_c[i, 0]
            nu_meas[i, 1] -= nu_c[i, 1]
        else:
            setpoint[i, 0] = s * np.cos(chi[i] - eta[i, 5])
            setpoint[i, 1] = s * np.sin(chi[i] - eta[i, 5])
        setpoint[i, 2] = depth
        setpoint[i, 5] = chi[i]
    tau, new_integral = autopilot_vehicles(gains, net_buoyancy, anti_windup, setpoint, eta, nu_meas, integral, dt,
                                            setpoint_prev if have_prev[0] else setpoint)
    integral[:, :] = new_integral
    setpoint_prev[:, :] = setpoint
    have_prev[0] = True
    thrust = allocate_vehicles(B_k, A, A_pinv, E, sqrt_q, rows, free_A, free_E, free_known, plan_row, tau, lo, hi,
                                max_iter, warm_f, warm_side, warm_flag)[0]
    command = np.empty((n, thrust.shape[1]))
    V = np.empty(thrust.shape[1])
    status = 0
    for i in range(n):
        V[:] = supply_V[i]
        status = max(status, check_inputs(V, thrust[i]))
    if status == 0:
        for i in range(n):
            for j in range(thrust.shape[1]):
                command[i, j] = healthy_command(P, thrust[i, j], supply_V[i], inflow[i, j])
    arrived = np.empty(n, dtype=np.bool_)
    for i in range(n):
        arrived[i] = done[i] and abs(e[i]) <= arrival_radius
    return e, e_dot, chi, d_chi, tau, command, done.copy(), arrived, status


@numba.njit(cache=True)
def current_and_inflow(t, eta, R, nu, kind, cparams, table, A):
    """The current v_c (m/s, NED) at each vehicle's position at time t (s),
    from the field's compiled form (kind, cparams, table; vehicle k reads
    batch index k, ``twin.current.current_at``), in body axes
    ν_c = [Rᵀ v_c ; 0] (``twin.hydro.body_current``), and each thruster's
    axial inflow (ν − ν_c) A (m/s, positive when it moves the way it pushes)
    of n vehicles: eta, nu (n, 6), R (n, 3, 3) NED←FRD, A (6, m) from
    ``inflow_matrix``. Since a·(ω × r) = ω·(r × a), the inflow
    a_i · (v_r + ω × r_i) is ν_r · [a_i ; r_i × a_i].
    Returns v_c (n, 3), nu_c (n, 6), inflow (n, m)."""
    n, m = nu.shape[0], A.shape[1]
    v_c = np.empty((n, 3))
    nu_c = np.empty((n, 6))
    inflow = np.empty((n, m))
    for k in range(n):
        current_at(kind, cparams, table, t, k, eta[k, :3], v_c[k])
        body_current(R[k], v_c[k], nu_c[k])
        for j in range(m):
            s = 0.0
            for i in range(6):
                s += (nu[k, i] - nu_c[k, i]) * A[i, j]
            inflow[k, j] = s
    return v_c, nu_c, inflow


def inflow_matrix(vehicle) -> np.ndarray:
    """[a_i ; r_i × a_i] per thruster, (6, n_thrusters) (FRD)."""
    a, r = vehicle.thruster_directions, vehicle.thruster_positions
    return np.concatenate([a, np.cross(r, a)], axis=1).T
