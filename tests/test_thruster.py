"""Thruster model: calibration against T200 figures, closed forms, exact rotor
dynamics and the battery-coupled bank against solve_ivp, fault directions,
inflow, battery, one vehicle and n alike, seeded telemetry, bad input."""

from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from twin.errors import DivergenceError, FaultError, ModelError, ParameterError
from twin.faults import FAULT_KINDS, Fault, FaultSchedule
from twin.thruster import (
    REACTION_SIGN,
    TWO_PI,
    Battery,
    TelemetryNoise,
    ThrusterBank,
    ThrusterParams,
    command_for_thrust,
    command_to_duty,
    command_to_pwm,
    fault_parameters,
    pwm_to_command,
    severity_vector,
    steady_state,
    steady_state_on_battery,
    thrust_limits,
)

REPO = Path(__file__).resolve().parents[1]
KGF = 9.80665


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(REPO / "mjcf" / "auv.xml"))


@pytest.fixture(scope="module")
def p(model):
    return ThrusterParams.from_model(model)


# T200 table rows (maker's public data, Sept 2019): supply V, PWM µs, rpm, current A, force kgf.
T200_ROWS = [
    (12, 1900, 2994.557, 16.9117, 3.71416),
    (12, 1100, 2975.712, 17.0317, -2.90374),
    (12, 1700, 1796.49, 3.3, 1.27913),
    (12, 1300, 1815.13, 3.3, -1.02058),
    (16, 1896, 3527.23, 23.9, 5.22084),
    (16, 1616, 1408.65, 1.1, 0.77564),
    (16, 1296, 2156.96, 4.6, -1.48778),
]


def test_from_model_reads_numerics(p):
    assert p.rho == 1000.0
    assert 0.3 < p.R_ohm < 0.6 and 0.01 < p.K_e < 0.02


def test_from_model_names_missing_numeric():
    xml = "<mujoco><worldbody/><custom><numeric name='water_density' data='1000'/></custom></mujoco>"
    with pytest.raises(ModelError, match="thruster_R"):
        ThrusterParams.from_model(mujoco.MjModel.from_xml_string(xml))


@pytest.mark.parametrize("row", T200_ROWS)
def test_fitted_model_reproduces_t200_rows(p, row):
    v, pwm, rpm, amps, kgf = row
    st = steady_state(p, pwm_to_command(pwm), v)
    # Bounds = the largest errors of the fit over both tables (mjcf/THRUSTER.md):
    # 104 rpm, 1.0 A, 1.3 N.
    assert abs(abs(st["speed_rps"]) * 60 - rpm) < 105
    assert abs(st["current_A"] - amps) < 1.0
    assert abs(st["thrust_N"] - kgf * KGF) < 1.3


def test_dead_band_matches_the_table_zero_rpm_band(p):
    # The table reports < 300 rpm as 0 between 1464 and 1536 µs at 12 V.
    inside = steady_state(p, pwm_to_command(np.arange(1468, 1533, 4)), 12.0)
    outside = steady_state(p, pwm_to_command(np.array([1440, 1452, 1548, 1560])), 12.0)
    assert np.all(np.abs(inside["speed_rps"]) * 60 < 300)
    assert np.all(np.abs(outside["speed_rps"]) * 60 > 300)


def test_physics_holds_between_the_fitted_voltages(p):
    u = np.linspace(0.2, 1.0, 9)
    n12, n14, n16 = (steady_state(p, u, v)["speed_rps"] for v in (12.0, 14.0, 16.0))
    assert np.all(n12 < n14) and np.all(n14 < n16)


def test_steady_state_satisfies_motor_and_torque_balance(p):
    u = np.array([-1.0, -0.4, 0.3, 0.8, 1.0])
    va = np.array([0.1, -0.2, 0.05, 0.3, -0.1])
    st = steady_state(p, u, 14.0, va)
    d = command_to_duty(u, p)
    w = st["omega_rad_s"]
    i_motor = (d * 14.0 - p.K_e * w) / p.R_ohm
    np.testing.assert_allclose(st["current_A"], d * i_motor, rtol=1e-12)
    # J dω/dt = K I_m − Q − Q_c sgn ω − B_v ω = 0 (relative to the motor torque).
    resid = p.K_e * i_motor - st["torque_Nm"] - p.Q_c * np.sign(w) - p.B_v * w
    np.testing.assert_allclose(resid / (p.K_e * i_motor), 0.0, atol=1e-10)


def _rhs(p, u, V, va, sigma=1.0):
    """Rotor ODE with the propeller at σ times the motor speed (σ < 1: idling, a slipping hub)."""
    d = float(command_to_duty(u, p))

    def f(t, y):
        w = y[0]
        s = 1.0 if w >= 0 else -1.0
        n = sigma * abs(w) / TWO_PI
        kq = p.K_Q_fwd if s > 0 else p.K_Q_rev
        q = s * kq * p.rho * p.D**4 * n * (n * p.D - s * va / p.J0_Q)
        i_m = (d * V - p.K_e * w) / p.R_ohm if d != 0 else 0.0
        return [(p.K_e * i_m - q - p.Q_c * np.sign(w) - p.B_v * w) / p.J_rotor]

    return f


@pytest.mark.parametrize("w0,u,va", [(0, 1.0, 0.0), (0, 0.25, 0.1), (300, -1.0, 0.0),
                                     (300, 0.0, 0.0), (-200, 0.5, -0.2), (100, 0.0, 2.5)])
@pytest.mark.parametrize("dt", [0.002, 0.02, 0.1])
def test_rotor_step_is_exact_against_solve_ivp(p, w0, u, va, dt):
    ref = solve_ivp(_rhs(p, u, 13.0, va), (0, dt), [w0], method="LSODA", rtol=1e-11, atol=1e-9).y[0, -1]
    bank = ThrusterBank(p, battery=Battery(13.0, 0.0, 0.0))
    bank.omega[:] = w0
    bank.step(0.0, dt, np.full((1, 6), u), np.full((1, 6), va))
    # Closed-form solution vs a tolerance-1e-11 integrator: agreement to 1e-6 rad/s.
    assert abs(bank.omega[0, 0] - ref) < 1e-6 * max(1.0, abs(ref))


@pytest.mark.parametrize("slip", [0.5, 0.9])
@pytest.mark.parametrize("w0,u,va", [(0, 0.6, 0.2), (300, -0.4, 0.1)])
def test_idling_rotor_is_a_slipping_propeller_against_solve_ivp(p, slip, w0, u, va):
    # Idling at severity s: the propeller turns at (1 − s) times the motor
    # (the ODE above with σ = 1 − s), the coupling passing its torque to the motor.
    dt = 0.05
    ref = solve_ivp(_rhs(p, u, 13.0, va, 1.0 - slip), (0, dt), [w0], method="LSODA", rtol=1e-11, atol=1e-9).y[0, -1]
    sched = FaultSchedule((Fault("idling", 0, slip, onset_s=0.0),))
    bank = ThrusterBank(p, battery=Battery(13.0, 0.0, 0.0), schedules=sched)
    bank.omega[:] = w0
    bank.step(0.0, dt, np.full((1, 6), u), np.full((1, 6), va))
    # Same closed-form-vs-integrator tolerance as the healthy rotor.
    assert abs(bank.omega[0, 0] - ref) < 1e-6 * max(1.0, abs(ref))


@pytest.mark.parametrize("slip", [0.3, 0.6, 0.9])
def test_idling_thrust_and_load_are_the_healthy_propeller_at_the_slipped_speed(p, slip):
    # At the motor speed n, an idling thruster's thrust and shaft torque are
    # exactly those of a healthy propeller turning at (1 − s)·n in the same inflow.
    u, V, va = np.array([0.3, 0.8, -0.6]), 14.0, 0.25
    idle = steady_state(p, u, V, va, np.stack([severity_vector("idling", slip)] * 3))
    n_p = (1.0 - slip) * idle["speed_rps"]
    sign, a = np.sign(n_p), np.abs(n_p)
    kt = np.where(sign > 0, p.K_T_fwd, p.K_T_rev)
    kq = np.where(sign > 0, p.K_Q_fwd, p.K_Q_rev)
    # The healthy open-water law (module docstring) at n_p; a reverse-running propeller sees −inflow.
    thrust = sign * kt * p.rho * p.D**3 * a * (a * p.D - sign * va / p.J0_T)
    torque = sign * kq * p.rho * p.D**4 * a * (a * p.D - sign * va / p.J0_Q)
    np.testing.assert_allclose(idle["thrust_N"], thrust, rtol=1e-12)
    np.testing.assert_allclose(idle["torque_Nm"], torque, rtol=1e-12)
    # Torque balance on the motor: K·I_m = Q + Q_c·sgn ω + B_v·ω with I_m = I/d (supply → motor current).
    d = command_to_duty(u, p)
    motor_torque = p.K_e * idle["current_A"] / d
    load = idle["torque_Nm"] + p.Q_c * np.sign(idle["omega_rad_s"]) + p.B_v * idle["omega_rad_s"]
    np.testing.assert_allclose(motor_torque, load, rtol=1e-9)


def test_bank_converges_to_steady_state_and_large_dt_equals_small(p):
    bat = Battery(13.0, 0.05, 0.05)
    u = np.array([[0.9, -0.6, 0.3, 0.0, -1.0, 0.5]])
    a, b = ThrusterBank(p, battery=bat), ThrusterBank(p, battery=bat)
    a.step(0.0, 1.0, u, 0.05)
    for k in range(100):
        b.step(k * 0.01, 0.01, u, 0.05)
    # One 1 s step (ten 0.1 s sub-steps) and a hundred 10 ms steps both end at
    # the coupled steady state after 1 s ≈ 50 rotor time constants: measured
    # 2e-15 apart; 1e-6 leaves room for the last sub-step's coupling error.
    np.testing.assert_allclose(a.omega, b.omega, rtol=1e-6, atol=1e-6)
    st = steady_state_on_battery(p, u, bat, 0.05)
    np.testing.assert_allclose(b.last.thrust_N, st["thrust_N"], rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(b.last.supply_V, st["supply_V"], rtol=1e-9)


@pytest.mark.parametrize("kind", ["motor_fault", "entwined", "blade_damage", "stuck", "idling"])
def test_a_faulty_bank_settles_at_the_faulty_steady_state(p, kind):
    # The schedule's severity reaches the rotor dynamics as it reaches the closed form.
    bat = Battery(13.0, 0.05, 0.05)
    u = np.array([[0.9, -0.6, 0.5, 0.3, -1.0, 0.7]])
    bank = ThrusterBank(p, battery=bat, schedules=FaultSchedule((Fault(kind, 2, 0.6, onset_s=0.0, ramp_s=0.5),)))
    for k in range(30):
        out = bank.step(0.1 * k, 0.1, u, 0.05)
    sev = np.zeros((1, 6, len(FAULT_KINDS)))
    sev[0, 2] = severity_vector(kind, 0.6)
    st = steady_state_on_battery(p, u, bat, 0.05, sev)
    # 2.5 s after the ramp ended the rotors have settled (measured 2e-12 apart);
    # 1e-7 leaves room for the fixed point's tol_V.
    np.testing.assert_allclose(out.speed_rps, st["speed_rps"], rtol=1e-7, atol=1e-9)
    np.testing.assert_allclose(out.current_A, st["current_A"], rtol=1e-7, atol=1e-9)


def test_bank_and_steady_state_satisfy_kirchhoff_on_the_battery(p):
    bat = Battery(14.0, 0.1, 0.2)
    u = np.array([[1.0, 0.5, -0.7, 0.2, 0.0, -1.0]])
    bank = ThrusterBank(p, battery=bat)
    bank.omega[:] = [[200.0, 120.0, -150.0, 30.0, 10.0, -100.0]]
    out = bank.step(0.0, 0.02, u, 0.1)
    st = steady_state_on_battery(p, u, bat, 0.1)
    # The bank's battery solve is exact (rounding); the steady state's fixed point stops at tol_V = 1e-9 V.
    for v, v_bus, i, w, tol in ((out.voltage_V, out.supply_V, out.current_A, bank.omega, 1e-12),
                                (st["voltage_V"], st["supply_V"], st["current_A"], st["omega_rad_s"], 1e-9)):
        d = command_to_duty(u, p)
        np.testing.assert_allclose(i, d * (d * v - p.K_e * w) / p.R_ohm, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(v_bus, bat.open_circuit_V - bat.internal_ohm * i.sum(-1), rtol=tol)
        np.testing.assert_allclose(v, v_bus[:, None] - bat.lead_ohm * i, rtol=tol)


def _coupled_rhs(p, bat, u, va):
    """Six rotors on one battery: the supply currents I and bus voltage from
    Kirchhoff's laws as a linear solve (R I_j = d_j²(V_bus − R_lead I_j) − d_j K ω_j,
    V_bus = V_oc − R_int ΣI), then each rotor's torque balance."""
    d = command_to_duty(u, p)

    def f(t, w):
        M = np.zeros((7, 7))
        M[np.arange(6), np.arange(6)] = p.R_ohm + d * d * bat.lead_ohm
        M[:6, 6] = -d * d
        M[6, :6], M[6, 6] = bat.internal_ohm, 1.0
        x = np.linalg.solve(M, np.append(-d * p.K_e * w, bat.open_circuit_V))
        v = x[6] - bat.lead_ohm * x[:6]
        s = np.where(w >= 0, 1.0, -1.0)
        n = np.abs(w) / TWO_PI
        q = s * np.where(s > 0, p.K_Q_fwd, p.K_Q_rev) * p.rho * p.D**4 * n * (n * p.D - s * va / p.J0_Q)
        i_m = np.where(d != 0, (d * v - p.K_e * w) / p.R_ohm, 0.0)
        return (p.K_e * i_m - q - p.Q_c * np.sign(w) - p.B_v * w) / p.J_rotor

    return f


@pytest.mark.parametrize("dt", [0.01, 0.02, 0.05, 0.1, 0.4])
def test_battery_coupled_bank_step_against_solve_ivp(p, dt):
    # From rest to a command step: the bus sags most, the coupling matters most.
    bat = Battery(13.0, 0.05, 0.05)
    u = np.array([1.0, -1.0, 0.8, -0.6, 0.4, 1.0])
    va = np.full(6, 0.1)
    bank = ThrusterBank(p, 1, battery=bat)
    bank.step(0.0, dt, u, va)
    ref = solve_ivp(_coupled_rhs(p, bat, u, va), (0, dt), np.zeros(6), method="LSODA", rtol=1e-10, atol=1e-8).y[:, -1]
    # Each rotor is exact at a constant voltage; the error is the predictor and
    # blended corrector's (ThrusterBank.step) approximation of the voltage's
    # path over the step. Bound 2.5 rad/s, 0.8 % of full speed (≈ 300 rad/s).
    # With a fixed weight the blend fails it: w = 1/2 (trapezoidal) at dt = 0.1 s,
    # w = 0 (the predicted end voltage) at 0.02 s.
    assert np.max(np.abs(bank.omega[0] - ref)) < 2.5


def test_inflow_lowers_thrust_at_fixed_command(p):
    va = np.linspace(-0.3, 0.3, 13)
    fwd = steady_state(p, 0.6, 12.0, va)["thrust_N"]
    rev = steady_state(p, -0.6, 12.0, va)["thrust_N"]
    assert np.all(np.diff(fwd) < 0)          # water into the forward propeller: less thrust
    assert np.all(np.diff(np.abs(rev)) > 0)  # reverse propeller sees −inflow
    assert fwd[-1] < 0.97 * fwd[6]


def test_command_for_thrust_inverts_steady_state(p):
    T = np.array([-25.0, -5.0, -0.5, 0.5, 3.0, 20.0, 33.0])
    va = np.array([0.1, -0.1, 0.0, 0.2, -0.05, 0.15, 0.0])
    u = command_for_thrust(p, T, 12.0, va)
    np.testing.assert_allclose(steady_state(p, u, 12.0, va)["thrust_N"], T, rtol=1e-9, atol=1e-9)
    assert command_for_thrust(p, 0.0, 12.0) == 0.0
    t_min, t_max = thrust_limits(p, 12.0)
    assert abs(t_max - 3.71416 * KGF) < 1.3 and abs(t_min + 2.90374 * KGF) < 1.3
    assert command_for_thrust(p, 2 * t_max, 12.0) == 1.0


def test_pwm_command_conversions(p):
    np.testing.assert_allclose(pwm_to_command([1100, 1500, 1900, 2000]), [-1, 0, 1, 1])
    np.testing.assert_allclose(command_to_pwm(pwm_to_command([1200.0, 1640.0])), [1200.0, 1640.0])
    assert command_to_duty(0.0, p) == 0.0 and command_to_duty(1.0, p) == 1.0


# Expected direction of (speed, current, thrust, voltage) as severity grows at a fixed command.
DIRECTIONS = {
    "motor_fault": (-1, -1, -1, +1),
    "entwined": (-1, +1, -1, -1),
    "blade_damage": (+1, -1, -1, +1),
    "stuck": (-1, +1, -1, -1),
    "idling": (+1, -1, -1, +1),
}


@pytest.mark.parametrize("kind", list(DIRECTIONS))
@pytest.mark.parametrize("command", [0.25, 0.7, -0.5])
def test_fault_moves_every_channel_monotonically(p, kind, command):
    s = np.linspace(0.0, 1.0, 21)
    sev = np.stack([severity_vector(kind, x) for x in s])[:, None, :]
    st = steady_state_on_battery(p, np.full((s.size, 1), command), Battery(13.0, 0.0, 1.0), 0.02, sev)
    channels = (np.abs(st["speed_rps"][:, 0]), st["current_A"][:, 0], np.abs(st["thrust_N"][:, 0]),
                st["voltage_V"][:, 0])
    # Each channel must move by at least 2 % (voltage: 10 mV on the 1 Ω bench source).
    least = (0.02 * channels[0][0], 0.02 * channels[1][0], 0.02 * channels[2][0], 0.01)
    for name, x, sign, dx in zip(("speed", "current", "thrust", "voltage"), channels, DIRECTIONS[kind], least):
        step = sign * np.diff(x)
        assert np.all(step >= -1e-9 * np.abs(x).max()), f"{kind} {name} not monotone"
        assert sign * (x[-1] - x[0]) > dx, f"{kind} {name} barely moves"


def test_fault_parameters_follow_the_documented_laws(p):
    s = np.linspace(0.0, 1.0, 5)
    sev = np.zeros((5, len(FAULT_KINDS)))
    for kind in ("motor_fault", "entwined", "blade_damage", "stuck", "idling"):
        sev[:, FAULT_KINDS.index(kind)] = s
    e = fault_parameters(p, sev)
    k = 1.0 - 0.82 * s
    kt, kq = (1 - 0.3 * s) * (1 - 0.7 * s), (1 + 2 * s) * (1 - 0.65 * s)
    expected = dict(K=p.K_e * k, R=p.R_ohm / k**2, KT_f=p.K_T_fwd * kt, KT_r=p.K_T_rev * kt, KQ_f=p.K_Q_fwd * kq,
                    KQ_r=p.K_Q_rev * kq, Qc=p.Q_c + 2.0 * s**4, Bv=np.full(5, p.B_v), sigma=1.0 - s)
    for key, x in expected.items():
        np.testing.assert_allclose(e[key], x, rtol=1e-14, err_msg=key)
    healthy = fault_parameters(p)
    assert healthy == {key: float(x[0]) for key, x in expected.items()}


def test_severity_zero_is_exactly_healthy(p):
    u = np.linspace(-1, 1, 11)
    healthy = steady_state(p, u, 12.5, 0.03)
    zero = steady_state(p, u, 12.5, 0.03, np.zeros((11, len(FAULT_KINDS))))
    for k in healthy:
        assert np.array_equal(healthy[k], zero[k])


@pytest.mark.parametrize("command", [0.25, 1.0, -1.0])
def test_stuck_and_motor_fault_deliver_no_thrust(p, command):
    healthy = abs(steady_state(p, command, 12.0)["thrust_N"])
    stuck = steady_state(p, command, 12.0, 0.0, severity_vector("stuck"))
    motor = steady_state(p, command, 12.0, 0.0, severity_vector("motor_fault"))
    assert stuck["thrust_N"] == 0.0 and stuck["speed_rps"] == 0.0
    # Stall current d²V/R at the locked rotor.
    d = command_to_duty(command, p)
    assert stuck["current_A"] == pytest.approx(d * d * 12.0 / p.R_ohm)
    # The motor-fault residual (18 % of K, 3 % of R⁻¹) leaves under 2 % of the healthy thrust.
    assert abs(motor["thrust_N"]) < 0.02 * healthy
    idle = steady_state(p, command, 12.0, 0.0, severity_vector("idling"))
    assert idle["thrust_N"] == 0.0


def test_bank_applies_schedule_at_onset_and_ramp(p):
    sched = FaultSchedule((Fault("entwined", 2, 1.0, onset_s=1.0, ramp_s=1.0),))
    bank = ThrusterBank(p, 2, schedules=[sched, None])
    assert np.all(bank.severities(0.5) == 0.0)
    assert bank.severities(1.5)[0, 2, FAULT_KINDS.index("entwined")] == pytest.approx(0.5)
    assert bank.severities(3.0)[0, 2, FAULT_KINDS.index("entwined")] == 1.0
    assert np.all(bank.severities(3.0)[1] == 0.0)
    for k in range(40):
        out = bank.step(k * 0.1, 0.1, 0.5, 0.0)
    assert out.speed_rps[0, 2] < 0.9 * out.speed_rps[1, 2]
    assert out.current_A[0, 2] > out.current_A[1, 2]
    # The healthy thrusters of vehicle 0 differ from vehicle 1's only through the shared bus.
    others = [0, 1, 3, 4, 5]
    assert out.supply_V[0] != out.supply_V[1]
    np.testing.assert_allclose(out.speed_rps[0, others], out.speed_rps[1, others], rtol=1e-2)


def test_telemetry_noise_is_seeded_and_sized(p):
    def run(seed, noise):
        b = ThrusterBank(p, 200, noise=noise, rng=np.random.default_rng(seed))
        b.step(0.0, 0.5, 0.4, 0.0)
        return b, b.telemetry()

    b, quiet = run(1, TelemetryNoise(0.0, 0.0, 0.0))
    np.testing.assert_array_equal(quiet["speed_rps"], b.last.speed_rps)
    _, t1 = run(7, TelemetryNoise())
    _, t2 = run(7, TelemetryNoise())
    for k in t1:
        np.testing.assert_array_equal(t1[k], t2[k])
    # 1200 samples: the sample std is within 10 % of σ = 0.2 r/s.
    assert np.std(t1["speed_rps"] - b.last.speed_rps) == pytest.approx(0.2, rel=0.1)


def test_telemetry_draws_standard_normals_in_order_and_hands_out_fresh_arrays(p):
    bank = ThrusterBank(p, 2, noise=TelemetryNoise(0.03, 0.02, 0.5), rng=np.random.default_rng(42))
    bank.step(0.0, 0.1, np.linspace(-1, 1, 6), 0.05)
    rng = np.random.default_rng(42)
    tel = bank.telemetry()
    z = rng.standard_normal((3, 2, 6))
    nz = bank.noise
    # Element for element the same sums: byte-identical recordings and data sets under a seed.
    np.testing.assert_array_equal(tel["voltage_V"], bank.last.voltage_V + nz.voltage_V * z[0])
    np.testing.assert_array_equal(tel["current_A"], bank.last.current_A + nz.current_A * z[1])
    np.testing.assert_array_equal(tel["speed_rps"], bank.last.speed_rps + nz.speed_rps * z[2])
    assert bank.rng.bit_generator.state == rng.bit_generator.state
    # The run loop records what telemetry returned: the next draw must not change it.
    kept = {k: v.copy() for k, v in tel.items()}
    bank.telemetry()
    for k in kept:
        np.testing.assert_array_equal(tel[k], kept[k])
    # A replaced output and noise are what the next call reads.
    bank.noise = TelemetryNoise(0.0, 0.0, 0.0)
    bank.last.speed_rps = np.full((2, 6), 7.0)
    np.testing.assert_array_equal(bank.telemetry()["speed_rps"], np.full((2, 6), 7.0))


def test_a_bank_of_n_vehicles_is_n_banks_of_one(p):
    # Each vehicle on its own battery and schedule: row v of a 3-vehicle bank
    # is the 1-vehicle bank of vehicle v, bit for bit (one code path).
    scheds = [FaultSchedule((Fault("entwined", 2, 0.8, onset_s=0.1, ramp_s=0.3), Fault("stuck", 2, 0.5))),
              None, FaultSchedule((Fault("idling", 5, 0.7, onset_s=0.2),))]
    rng = np.random.default_rng(4)
    u, va = rng.uniform(-1, 1, (3, 6)), rng.uniform(-0.3, 0.3, (3, 6))
    many = ThrusterBank(p, 3, scheds)
    ones = [ThrusterBank(p, 1, s) for s in scheds]
    for k in range(8):
        out = many.step(0.1 * k, 0.1, u if k % 2 else -u, va)
        for v, b in enumerate(ones):
            one = b.step(0.1 * k, 0.1, (u if k % 2 else -u)[v], va[v])
            for f in ("thrust_N", "torque_Nm", "speed_rps", "current_A", "voltage_V", "supply_V"):
                np.testing.assert_array_equal(getattr(out, f)[v], getattr(one, f)[0])
            np.testing.assert_array_equal(many.severities(0.1 * k)[v], b.severities(0.1 * k)[0])


def test_the_expectation_twin_is_a_healthy_bank_on_the_same_commands(p):
    # expectation=True steps a healthy, noise-free twin of every vehicle in
    # the same call: the vehicles' outputs are those of a bank without it and
    # the twin's those of a separate healthy bank, bit for bit.
    scheds = [FaultSchedule((Fault("entwined", 2, 0.8, onset_s=0.1),)), None]
    rng = np.random.default_rng(5)
    u, va = rng.uniform(-1, 1, (2, 6)), rng.uniform(-0.3, 0.3, (2, 6))
    both = ThrusterBank(p, 2, scheds, expectation=True)
    plain, healthy = ThrusterBank(p, 2, scheds), ThrusterBank(p, 2, None)
    assert plain.expected is None and both.expected.supply_V.shape == (2,)
    for k in range(6):
        cmd = u if k % 2 else -u
        out, ref, exp = both.step(0.1 * k, 0.1, cmd, va), plain.step(0.1 * k, 0.1, cmd, va), healthy.step(0.1 * k, 0.1, cmd, va)
        for f in ("thrust_N", "torque_Nm", "speed_rps", "current_A", "voltage_V", "supply_V"):
            np.testing.assert_array_equal(getattr(out, f), getattr(ref, f))
            np.testing.assert_array_equal(getattr(both.expected, f), getattr(exp, f))
        np.testing.assert_array_equal(both.omega, plain.omega)
    # The twin departs from the vehicle at the faulty thruster only.
    differs = both.expected.speed_rps != out.speed_rps
    assert differs[0, 2] and differs.sum() <= 6 and not differs[1].any()


def test_shapes_of_the_one_vehicle_calls(p):
    # The control stack's call: thrust (1, 6), bus voltage (1, 1), inflow (1, 6).
    u = command_for_thrust(p, np.full((1, 6), 5.0), np.array([[12.5]]), np.zeros((1, 6)))
    assert u.shape == (1, 6) and np.all(u > 0)
    assert command_for_thrust(p, 5.0, 12.5).shape == () and steady_state(p, 0.3, 12.0)["thrust_N"].shape == ()
    out = ThrusterBank(p).step(0.0, 0.1, [0.1, -0.2, 0.3, -0.4, 0.5, -0.6], 0.0)
    assert out.thrust_N.shape == (1, 6) and out.supply_V.shape == (1,)


def test_reaction_torque_gear_in_counter_rotating_pairs(model, p):
    gear = np.array([model.actuator(n).gear[3] for n in ("F1", "F2", "F3", "F4", "F5", "F6")])
    np.testing.assert_allclose(np.abs(gear), p.K_Q_fwd * p.D / p.K_T_fwd, rtol=1e-5)
    np.testing.assert_array_equal(np.sign(gear), REACTION_SIGN)


def test_bad_input_messages(p):
    with pytest.raises(FaultError, match="unknown fault kind 'bent'; valid kinds: normal, motor_fault"):
        Fault("bent", 0)
    with pytest.raises(FaultError, match="unknown fault kind 'bent'; valid kinds"):
        severity_vector("bent")
    with pytest.raises(FaultError, match="thruster 7 is not on the vehicle"):
        Fault("stuck", 7)
    with pytest.raises(FaultError, match=r"severity 1.5 is outside \[0, 1\]"):
        Fault("stuck", 0, severity=1.5)
    with pytest.raises(FaultError, match=r"fault severity is outside \[0, 1\]"):
        steady_state(p, 0.5, 12.0, 0.0, np.full(len(FAULT_KINDS), -0.1))
    with pytest.raises(FaultError, match="onset_s -1.0 is negative"):
        Fault("stuck", 0, onset_s=-1.0)
    with pytest.raises(ParameterError, match=r"supply_V=0.0 must be > 0"):
        steady_state(p, 0.5, 0.0)
    with pytest.raises(ParameterError, match="must be > 0"):
        thrust_limits(p, -12.0)
    with pytest.raises(ParameterError, match="dt=0.0 must be > 0"):
        ThrusterBank(p).step(0.0, 0.0, 0.0, 0.0)
    with pytest.raises(FaultError, match="schedules has 1 entries; expected one per vehicle"):
        ThrusterBank(p, 2, schedules=[FaultSchedule()])
    bank = ThrusterBank(p, 1)
    with pytest.raises(ParameterError, match="thruster command must be finite"):
        bank.step(0.0, 0.1, [0.1, np.nan, 0, 0, 0, 0], 0.0)
    with pytest.raises(ParameterError, match=r"command and inflow_mps must broadcast to \(1, 6\)"):
        bank.step(0.0, 0.1, np.zeros(5), 0.0)
    with pytest.raises(DivergenceError, match="thruster rotor speed is not finite"):
        bank.step(0.0, 0.1, 0.5, np.nan)
    assert np.all(bank.omega == 0.0)  # a refused step leaves the state alone
    with pytest.raises(ParameterError, match="thrust_N must be finite"):
        command_for_thrust(p, [1.0, np.inf], 12.0)
    with pytest.raises(ParameterError, match=r"supply_V=0.0 must be > 0"):
        command_for_thrust(p, 1.0, 0.0)
