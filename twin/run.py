"""The closed loop: engine-agnostic, two rates, n vehicles at once.

Per control step (``control_dt_s``, an integer multiple of the physics step):

    engine state (η, ν) ─► thruster telemetry (V, I, r/s) ─► diagnosis
    (a ``LoopMonitor``: PFCM, oracle, or none → effectiveness k per
    thruster) ─► control stack (``twin.control.stack``: guidance, fuzzy
    Δψ, autopilots, allocation → thruster commands) ─► thruster bank (rotor
    dynamics, faults, battery: the thrust each thruster really delivers) ─►
    engine (an ``Engine``, ``physics_steps`` steps).

When the diagnosed effectiveness leaves no way to do the mission
(``mission_capability``), the stack stops the thrusters and the buoyant
vehicle floats up (seed §4); the run ends when it reaches the surface.

``ClosedLoop`` is the stateful shell; ``run_scenario`` builds one from a
``Scenario`` and returns a ``RunResult`` (named series, seed Eq. 18 metrics
from ``twin.metrics``, events); ``run_batch_errors`` runs n vehicles and
returns their figures. A recorder, if given, receives the control steps
in blocks of ``RECORD_BLOCK`` as they happen, and every step before an
event or a failure first, so an interrupted run leaves everything simulated
so far.
"""

from __future__ import annotations

import time as wallclock

import numpy as np

from twin.control.allocation import rows_differ
from twin.control.fuzzy import FuzzyController
from twin.control.stack import ARRIVAL_RADIUS_M, ControlStack, StepInfo, current_and_inflow, inflow_matrix
from twin.control.tuned import default_tuned_params, load_tuned_params
from twin.diagnosis.base import LoopMonitor
from twin.diagnosis.online import PfcmMonitor
from twin.diagnosis.oracle import FaultUnawareMonitor, OracleMonitor
from twin.engines.analytic import AnalyticEngine
from twin.engines.base import Engine
from twin.engines.mujoco import MujocoEngine
from twin.errors import ParameterError
from twin.faults import THRUSTER_NAMES
from twin.metrics import track_length, tracking_statistics
from twin.result import Event, RunResult
from twin.thruster import ThrusterBank, ThrusterParams
from twin.vehicle import fleet_model, load_vehicle

SURFACED_DEPTH_M = 0.3
RECORD_BLOCK = 64  # control steps handed to a recorder at once (run_scenario)


def make_engine(kind: str, model, vehicle, current, n: int, physics_dt: float, mjcf=None) -> Engine:
    """The MuJoCo twin (n > 1: a fleet model of ``mjcf``, ``twin.vehicle.fleet_model``) or the batch analytic engine."""
    if kind == "mujoco":
        if n > 1:
            if mjcf is None:
                raise ParameterError("a MuJoCo batch needs the MJCF path to build its fleet model (mjcf=...)")
            model = fleet_model(mjcf, n)
        return MujocoEngine(model, vehicle, current, dt=physics_dt, n=n)
    if kind == "analytic":
        return AnalyticEngine(vehicle, current, n_vehicles=n, dt=physics_dt)
    raise ParameterError(f"engine {kind!r} is not one of mujoco, analytic")


SERIES = ("eta", "nu", "current_mps", "tau", "command", "thrust_N", "voltage_V", "current_A", "speed_rps",
          "cross_track_error_m", "heading_ref_rad", "fuzzy_output", "diagnosis_class", "typicality", "effectiveness")


class ClosedLoop:
    """n vehicles of one scenario on one engine: ``control()`` computes one
    control step (returns the step's named values, each with a leading n
    and each a fresh array, not changed later, and the events it raised), ``advance()`` applies the thrust over the
    control period. ``current`` overrides the scenario's field (a batch of
    per-vehicle currents for the tuner); ``fuzzy_means`` (n, 14 or 21) gives each
    vehicle its own membership means; ``schedules`` (n FaultSchedules)
    gives each vehicle its own faults instead of the scenario's."""

    def __init__(self, scenario, *, engine: str | None = None, n: int = 1, current=None, fuzzy_means=None,
                 seed: int | None = None, schedules=None):
        self.scenario = scenario
        self.seed = scenario.seed if seed is None else seed
        rng = np.random.default_rng(self.seed)
        self.model, self.vehicle = load_vehicle(scenario.mjcf)
        self.params = ThrusterParams.from_model(self.model)
        sim = scenario.simulation
        self.n = n
        self.dt = sim.control_dt_s
        self.k_steps = sim.physics_steps_per_control
        self.current = scenario.current.build(rng) if current is None else current
        self.path, self.obstacles = scenario.path.build()
        self.engine = make_engine(engine or sim.engine, self.model, self.vehicle, self.current, n, sim.physics_dt_s,
                                  mjcf=scenario.mjcf)
        self.engine.reset(np.tile(scenario.initial.eta, (n, 1)), np.tile(scenario.initial.nu, (n, 1)))
        self.schedules = [scenario.faults] * n if schedules is None else list(schedules)
        if len(self.schedules) != n:
            raise ParameterError(f"schedules has {len(self.schedules)} entries; expected one per vehicle ({n})")
        # With PFCM the bank also steps a healthy, noise-free twin on the same
        # commands: the monitor's expectation (the oracle needs none).
        self.bank = ThrusterBank(self.params, n, self.schedules, rng=np.random.default_rng(rng.integers(2**63)),
                                 expectation=scenario.diagnosis.kind == "pfcm")
        self.stack = ControlStack(self.vehicle, self.params, self.path, scenario.speed_mps, n,
                                  fuzzy=load_controller(scenario), fuzzy_means=fuzzy_means,
                                  speed_reference=scenario.controller.speed_reference)
        self.monitor = make_monitor(scenario, self.params, self.bank, self.schedules)
        self.k = np.ones((n, 6))
        self._inflow = inflow_matrix(self.vehicle)
        self.surfacing = np.zeros(n, dtype=bool)
        self._any_surfacing = False
        self.last_command = np.zeros((n, 6))
        self._thrust = np.zeros((n, 6))
        self._onsets = [Event(f.onset_s, "fault_onset", THRUSTER_NAMES[f.thruster],
                              f"{f.kind} severity {f.severity:.2f}" + (f" ramped over {f.ramp_s:g} s" if f.ramp_s else ""),
                              fault_kind=f.kind, severity=float(f.severity))
                        for f in scenario.faults.onsets()]

    @property
    def time(self) -> float:
        return self.engine.time

    def control(self) -> tuple[dict, StepInfo, list[Event]]:
        eng, n = self.engine, self.n
        events: list[Event] = []
        eta, nu, R = eng.state()
        t = eng.time
        while self._onsets and self._onsets[0].time_s <= t + 1e-9:
            events.append(self._onsets.pop(0))
        v_c, nu_c, inflow = current_and_inflow(t, eta, R, nu, *self.current.compiled(t), self._inflow)
        telemetry = self.bank.telemetry()
        supply = self.bank.last.supply_V
        # What the monitor sees: noisy telemetry of the last interval, the
        # command that produced it, and the healthy model's expectation.
        telemetry.update(supply_V=supply, command=self.last_command, inflow_mps=inflow)
        h = self.bank.expected
        if h is not None:
            telemetry.update(expected_speed_rps=h.speed_rps, expected_current_A=h.current_A,
                             expected_voltage_V=h.voltage_V)
        events += self.monitor.update(t, telemetry)
        if rows_differ(self.monitor.k, self.k):
            rows = np.flatnonzero(np.any(self.monitor.k != self.k, axis=1))
            for v in rows:
                changed = np.flatnonzero(self.monitor.k[v] != self.k[v])
                if n == 1:
                    events.append(Event(t, "reallocation", None, "effectiveness " + ", ".join(
                        f"{THRUSTER_NAMES[i]} {self.monitor.k[v, i]:.2f}" for i in changed)))
            self.k = self.monitor.k.copy()
            for v in _unique_rows(self.k, rows):
                verdict = self.stack.capability(self.k[v], float(supply[v]))
                same = np.all(self.k == self.k[v], axis=1) & ~self.surfacing
                if not verdict.capable and same.any():
                    self.surfacing |= same
                    self._any_surfacing = True
                    events.append(Event(t, "surfacing", None, verdict.reason))
        info = self.stack.step(eta, nu, self.k, supply, inflow, self.dt, nu_c)
        command = np.where(self.surfacing[:, None], 0.0, info.command) if self._any_surfacing else info.command
        out = self.bank.step(t, self.dt, command, inflow)
        self.last_command = command
        self._thrust = out.thrust_N
        row = {
            "eta": eta, "nu": nu, "current_mps": v_c, "tau": info.tau, "command": command,
            "thrust_N": out.thrust_N, "voltage_V": telemetry["voltage_V"], "current_A": telemetry["current_A"],
            "speed_rps": telemetry["speed_rps"], "cross_track_error_m": info.e, "heading_ref_rad": info.heading_ref,
            "fuzzy_output": info.fuzzy_output, "diagnosis_class": self.monitor.classes.copy(),
            "typicality": self.monitor.typicality.copy(), "effectiveness": self.k,
        }
        return row, info, events

    def advance(self) -> None:
        """Hold the thrust of the last ``control()`` over one control period.

        The bank's thrust at the end of the interval is applied throughout:
        the rotor (time constant ≈ 0.05 s) settles well within 0.1 s."""
        self.engine.set_thrust(self._thrust)
        self.engine.step(self.k_steps)


def _unique_rows(k: np.ndarray, rows) -> list[int]:
    """One representative row per distinct effectiveness among ``rows``."""
    seen, out = set(), []
    for v in rows:
        key = tuple(k[v])
        if key not in seen:
            seen.add(key)
            out.append(int(v))
    return out


def run_scenario(scenario, *, engine: str | None = None, recorder=None, time_limit_s: float | None = None,
                 progress=None, seed: int | None = None) -> RunResult:
    """Run one scenario on one vehicle; see the module docstring.

    ``progress(t, wall_s, e_mean)`` is called about once per simulated 10 s.
    Any exception (a DivergenceError with the state, Ctrl-C) carries the
    result so far as ``exc.run_result``; the recorder has every step before it."""
    loop = ClosedLoop(scenario, engine=engine, seed=seed)
    sim = scenario.simulation
    limit = min(sim.time_limit_s, time_limit_s) if time_limit_s is not None else sim.time_limit_s
    dt = loop.dt
    if recorder is not None:
        recorder.log_scene(loop.path.xyz, loop.obstacles, loop.path.depth)
    logged: list[Event] = []
    series: dict[str, list] = {name: [] for name in SERIES}  # per step, each value (1, ...): fresh arrays
    times: list[float] = []
    completed = surfaced = False
    t0 = wallclock.perf_counter()
    next_progress = 10.0
    e_abs_sum = 0.0  # Σ|e| so far, for the progress line's mean
    handed = 0  # steps handed to the recorder so far

    def hand_over():
        """The steps not yet recorded go to the recorder as one block."""
        nonlocal handed
        if recorder is not None and handed < len(times):
            recorder.append_block(np.asarray(times[handed:]),
                                  {name: np.concatenate(series[name][handed:]) for name in SERIES})
        handed = len(times)

    def emit(ev: Event):
        logged.append(ev)
        if recorder is not None:
            hand_over()  # the event follows the steps before it
            recorder.add_event(ev)

    try:
        while True:
            t = loop.time
            row, info, events = loop.control()
            for ev in events:
                emit(ev)
            times.append(t)
            for name in SERIES:
                series[name].append(row[name])
            if len(times) - handed >= RECORD_BLOCK:
                hand_over()
            if loop.surfacing[0] and row["eta"][0, 2] <= SURFACED_DEPTH_M:
                surfaced = True
                emit(Event(t, "surfaced", None, f"at the surface after {t:.1f} s"))
                break
            if info.done[0] and sim.stop == "end_of_path" and not loop.surfacing[0]:
                completed = bool(info.arrived[0])
                if completed:
                    emit(Event(t, "completed", None, f"end of path reached at {t:.1f} s"))
                else:
                    emit(Event(t, "off_path_end", None, f"end of path reached at {t:.1f} s {abs(info.e[0]):.1f} m off the"
                                                         f" path (arrival radius {ARRIVAL_RADIUS_M:g} m)"))
                break
            if t + dt > limit + 1e-9:
                if sim.stop == "time_limit" and not loop.surfacing[0]:
                    completed = True
                emit(Event(t, "time_limit", None, f"time limit {limit:g} s reached"))
                break
            loop.advance()
            if progress is not None:
                e_abs_sum += abs(float(info.e[0]))
                if loop.time >= next_progress:
                    next_progress += 10.0
                    progress(loop.time, wallclock.perf_counter() - t0, e_abs_sum / len(times))
        hand_over()
    except BaseException as exc:
        # Ctrl-C, a divergence, any failure: hand what was simulated to the
        # caller, and to the recorder (unless it is what failed).
        try:
            hand_over()
        except Exception:
            pass
        result = _build_result(scenario, loop, times, series, logged, t0, completed, surfaced)
        if not isinstance(exc, KeyboardInterrupt) and _caused_by_interrupt(exc):
            # Ctrl-C inside compiled code reaches Python as a SystemError.
            interrupt = KeyboardInterrupt()
            interrupt.run_result = result
            raise interrupt from exc
        exc.run_result = result
        raise
    return _build_result(scenario, loop, times, series, logged, t0, completed, surfaced)


def _caused_by_interrupt(exc: BaseException) -> bool:
    """Whether a KeyboardInterrupt is in the exception's cause or context chain."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def run_batch_errors(scenario, *, n: int, current=None, fuzzy_means=None, time_limit_s: float | None = None,
                     engine: str = "analytic", seed: int | None = None, schedules=None,
                     end_station_m: float | None = None, abandon_error_m: float | None = None) -> dict:
    """Run n vehicles of one scenario at once (batch analytic engine) and
    return per-vehicle figures, each (n,), as ``run_metrics`` defines them
    for a single run, over each vehicle's run until it completes the path,
    surfaces or meets the time limit: ``mean_error_m`` (seed Eq. 18),
    ``std_error_m``, ``min_error_m``, ``max_error_m`` (signed),
    ``max_abs_error_m``, ``path_length_m``, ``completed``, ``surfaced``,
    ``sim_time_s``. ``end_station_m`` ends each vehicle's run, as completed
    if within the arrival radius, where its guidance station passes that arc
    length (m): a leading stretch of the path stands for the whole.
    ``abandon_error_m`` ends a vehicle's run, not completed and flagged in
    ``abandoned``, once |e| exceeds it (m): a lost vehicle need not be flown
    to the time limit."""
    loop = ClosedLoop(scenario, engine=engine, n=n, current=current, fuzzy_means=fuzzy_means, seed=seed,
                      schedules=schedules)
    sim = scenario.simulation
    limit = min(sim.time_limit_s, time_limit_s) if time_limit_s is not None else sim.time_limit_s
    active = np.ones(n, dtype=bool)
    kept, errors, positions = [], [], []  # per control step: who is still running, e, xy
    start = loop.time
    done_at = np.full(n, np.nan)
    completed = np.zeros(n, dtype=bool)
    abandoned = np.zeros(n, dtype=bool)
    while True:
        t = loop.time
        row, info, _ = loop.control()
        e = info.e
        abs_e = np.abs(e)
        kept.append(active.copy())
        errors.append(e.copy())
        positions.append(row["eta"][:, :2].copy())
        ended = info.done & (sim.stop == "end_of_path") & ~loop.surfacing
        if end_station_m is not None:
            ended |= (loop.stack.guidance.station >= end_station_m) & ~loop.surfacing
            info.arrived[:] = ended & (abs_e <= ARRIVAL_RADIUS_M)
        if abandon_error_m is not None:
            lost = active & ~ended & (abs_e > abandon_error_m)
            abandoned |= lost
            ended = ended | lost
        finished = active & (ended | (loop.surfacing & (row["eta"][:, 2] <= SURFACED_DEPTH_M)))
        completed |= finished & info.arrived & ~loop.surfacing
        done_at[finished] = t
        active &= ~finished
        if not active.any() or t + loop.dt > limit + 1e-9:
            break
        loop.advance()
    done_at[active] = loop.time
    if sim.stop == "time_limit":
        completed |= active & ~loop.surfacing
    mask = np.array(kept)
    stats = tracking_statistics(np.array(errors), mask)
    return stats | {"path_length_m": track_length(np.array(positions), mask),
                    "completed": completed & ~abandoned, "abandoned": abandoned,
                    "surfaced": loop.surfacing.copy(), "sim_time_s": done_at - start}


def _build_result(scenario, loop: ClosedLoop, times, series, logged, t0, completed, surfaced) -> RunResult:
    wall = wallclock.perf_counter() - t0
    result = RunResult(scenario=scenario.name, engine=loop.engine.name, seed=loop.seed, time_s=np.asarray(times),
                       series={k: np.concatenate(v) if v else np.zeros(0) for k, v in series.items()},
                       events=list(logged))
    result.metrics.update(run_metrics(result, wall, completed, surfaced))
    result.metrics["desired_path_length_m"] = float(loop.path.length)
    return result


def run_metrics(result: RunResult, wall_s: float, completed: bool, surfaced: bool) -> dict:
    """The run's figures: seed Eq. 18 and §4's (``twin.metrics``: tracked
    path length, mean |e|, std |e|, min and max signed e) with what ran,
    for how long and how it ended."""
    e = np.asarray(result.series.get("cross_track_error_m", np.zeros(0)), dtype=float).reshape(-1)
    eta = np.asarray(result.series.get("eta", np.zeros((0, 6))), dtype=float).reshape(-1, 6)  # (0, 6) before a step
    sim_time = float(result.time_s[-1] - result.time_s[0]) if len(result.time_s) > 1 else 0.0
    stats = tracking_statistics(e)
    return {
        "scenario": result.scenario,
        "engine": result.engine,
        "seed": result.seed,
        "sim_time_s": sim_time,
        "wall_time_s": wall_s,
        "real_time_factor": sim_time / wall_s if wall_s > 0 else 0.0,
        "path_length_m": track_length(eta[:, :2]),
        "mean_error_m": stats["mean_error_m"],
        "std_error_m": stats["std_error_m"],
        "min_error_m": stats["min_error_m"],
        "max_error_m": stats["max_error_m"],
        "completed": bool(completed),
        "surfaced": bool(surfaced),
    }


def load_controller(scenario) -> FuzzyController:
    """The fuzzy controller the scenario names: the hand-set ("traditional")
    means, or tuned ones (a file written by ``twin tune``)."""
    ctl = scenario.controller
    if ctl.kind == "traditional":
        return FuzzyController()
    params = load_tuned_params(ctl.params_file) if ctl.kind == "file" else default_tuned_params()
    return FuzzyController(params)


def make_monitor(scenario, params: ThrusterParams, bank: ThrusterBank, schedules) -> LoopMonitor:
    """The scenario's diagnosis: the oracle, none (fault-unaware), or the
    PFCM monitor, for the schedules' vehicles."""
    if scenario.diagnosis.kind == "none":
        return FaultUnawareMonitor(len(schedules))
    if scenario.diagnosis.kind == "oracle":
        return OracleMonitor(params, bank.severities, len(schedules), scenario.diagnosis.latency_s,
                             bank.battery.open_circuit_V, schedules)
    return PfcmMonitor(params, scenario.seed, n=len(schedules))
