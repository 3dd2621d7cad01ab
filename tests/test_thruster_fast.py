"""The one-vehicle float path of the thruster bank (and of command_for_thrust)
against the vectorised path, which is the reference: same equations, so the
two must agree to rounding on every branch (Riccati real and complex roots,
crossings through zero speed, stiction, dead band, windmilling inflow, every
fault kind, sub-steps); telemetry noise must be the same draws, element for
element. Also the accuracy of the battery-coupling scheme both paths share."""

import copy
from pathlib import Path

import mujoco
import numpy as np
import pytest

import twin.thruster as thruster
from twin.errors import DivergenceError, FaultError, ParameterError
from twin.faults import FAULT_KINDS, Fault, FaultSchedule
from twin.thruster import (
    Battery,
    TelemetryNoise,
    ThrusterBank,
    ThrusterParams,
    _command_for_thrust_batch,
    _fault_parameters_1,
    advance_rotor,
    command_for_thrust,
    command_to_duty,
    fault_parameters,
    supply_voltages,
)

REPO = Path(__file__).resolve().parents[1]
KINDS = [k for k in FAULT_KINDS if k != "normal"]
FIELDS = ("thrust_N", "torque_Nm", "speed_rps", "current_A", "voltage_V", "supply_V")
# Both paths evaluate the same formulas in nearly the same order; numpy's exp,
# log, tan may differ from libm's by an ulp or two, and the Riccati solution
# amplifies that near a crossing. Observed worst: 2.5e-14 of the scale.
REL = 1e-12


@pytest.fixture(scope="module")
def p():
    return ThrusterParams.from_model(mujoco.MjModel.from_xml_path(str(REPO / "mjcf" / "auv.xml")))


def close(x, ref, what):
    x, ref = np.asarray(x), np.asarray(ref)
    assert x.shape == ref.shape, what
    err = np.max(np.abs(x - ref)) if x.size else 0.0
    assert err <= REL * max(1.0, float(np.max(np.abs(ref)))), f"{what}: |fast − vectorised| = {err:.3e}"


@pytest.fixture
def branches(monkeypatch):
    """Counts of the float Riccati's branches taken (so the comparisons below cannot pass vacuously)."""
    seen = {"real": 0, "complex": 0, "crossed": 0, "from_rest": 0}
    inner = thruster._riccati_1

    def spy(x0, A, B, C, J, h):
        out = inner(x0, A, B, C, J, h)
        seen["real" if B * B + 4.0 * A * C > 1e-12 * B * B else "complex"] += 1
        seen["crossed"] += out[1] < h
        seen["from_rest"] += x0 == 0.0
        return out

    monkeypatch.setattr(thruster, "_riccati_1", spy)
    return seen


def random_schedule(rng, t_end):
    """Faults of every kind on random thrusters, ramping in during the run (two may share a thruster)."""
    faults = []
    for kind in KINDS:
        faults.append(Fault(kind, int(rng.integers(6)), float(rng.uniform(0.2, 1.0)),
                            onset_s=float(rng.uniform(0.0, t_end / 2)), ramp_s=float(rng.choice([0.0, t_end / 3]))))
    return FaultSchedule(tuple(faults))


def run_pair(p, rng, *, schedule=None, battery=Battery(), steps=60, dts=(0.001, 0.01, 0.025, 0.1, 0.13, 0.35),
             inflow_scale=0.3, reversals=True):
    fast = ThrusterBank(p, 1, schedule, rng=np.random.default_rng(5), battery=battery)
    ref = ThrusterBank(p, 1, schedule, rng=np.random.default_rng(5), battery=battery)
    t = 0.0
    u = rng.uniform(-1, 1, 6)
    for k in range(steps):
        dt = float(rng.choice(dts))
        if reversals and k % 3 == 2:
            u = -u  # the rotors cross zero speed
        else:
            u = rng.uniform(-1.3, 1.3, 6)
            u[rng.random(6) < 0.2] = 0.0                                   # rotor left to freewheel
            u[rng.random(6) < 0.1] = rng.uniform(-0.02, 0.02)              # inside the dead band
        va = rng.uniform(-inflow_scale, inflow_scale, (1, 6))
        a = fast.step(t, dt, u[None], va)
        b = ref._step_batch(t, dt, u[None], va)
        for f in FIELDS:
            close(getattr(a, f), getattr(b, f), f"step {k} (t={t:g}, dt={dt:g}) {f}")
        close(fast.omega, ref.omega, f"step {k} omega")
        ta, tb = fast.telemetry(), ref.telemetry()
        for f in ta:
            close(ta[f], tb[f], f"step {k} telemetry {f}")
        t += dt
    return fast, ref


@pytest.mark.parametrize("seed", range(3))
def test_fast_step_equals_vectorised_healthy(p, branches, seed):
    run_pair(p, np.random.default_rng(seed))
    assert branches["real"] and branches["complex"] and branches["crossed"] and branches["from_rest"]


@pytest.mark.parametrize("seed", range(4))
def test_fast_step_equals_vectorised_with_every_fault_kind(p, branches, seed):
    rng = np.random.default_rng(100 + seed)
    fast, _ = run_pair(p, rng, schedule=random_schedule(rng, 6.0))
    # The schedules were in effect (the run spans their onsets and ramps).
    assert np.count_nonzero(fast.severities(1e3)) >= 4
    assert branches["crossed"]


@pytest.mark.parametrize("kind", KINDS)
def test_fast_step_equals_vectorised_at_full_severity(p, kind):
    # s = 1: K_Q = 0 for idling (the A floor), a locked rotor for stuck, the motor residual.
    sched = FaultSchedule((Fault(kind, 1, 1.0), Fault(kind, 4, 0.5)))
    run_pair(p, np.random.default_rng(7), schedule=sched, steps=30)


@pytest.mark.parametrize("battery", [Battery(12.0, 0.0, 0.0), Battery(16.0, 0.2, 0.3), Battery(14.8, 0.02, 1.0)])
def test_fast_step_equals_vectorised_on_other_batteries(p, battery):
    run_pair(p, np.random.default_rng(11), battery=battery, steps=30)


def test_fast_step_equals_vectorised_with_windmilling_inflow_and_long_steps(p, branches):
    # |inflow| up to 3 m/s drives B < 0 (the propeller turbines) on freewheeling rotors;
    # dt up to 1 s takes up to ten sub-steps.
    run_pair(p, np.random.default_rng(13), inflow_scale=3.0, dts=(0.02, 0.1, 0.45, 1.0), steps=40)
    assert branches["real"] and branches["complex"]


def test_fast_step_from_a_set_rotor_state_and_scalar_inputs(p):
    fast, ref = ThrusterBank(p, 1), ThrusterBank(p, 1)
    for bank in (fast, ref):
        bank.omega[:] = [[300.0, -250.0, 0.0, 5.0, -1.0, 120.0]]
    a = fast.step(0.0, 0.05, 0.4, 0.1)      # scalars broadcast to the six thrusters
    b = ref._step_batch(0.0, 0.05, 0.4, 0.1)
    for f in FIELDS:
        close(getattr(a, f), getattr(b, f), f)
    a = fast.step(0.05, 0.05, [0.1, -0.2, 0.3, -0.4, 0.5, -0.6], np.zeros(6))  # (6,) inputs
    b = ref._step_batch(0.05, 0.05, [0.1, -0.2, 0.3, -0.4, 0.5, -0.6], np.zeros(6))
    for f in FIELDS:
        close(getattr(a, f), getattr(b, f), f)
    assert a.thrust_N.shape == (1, 6) and a.supply_V.shape == (1,)


def test_fast_telemetry_draws_the_same_noise_as_the_vectorised_formula(p):
    bank = ThrusterBank(p, 1, noise=TelemetryNoise(0.03, 0.02, 0.5), rng=np.random.default_rng(42))
    bank.step(0.0, 0.1, np.linspace(-1, 1, 6), 0.05)
    rng = copy.deepcopy(bank.rng)
    tel = bank.telemetry()
    z = rng.standard_normal((3, 1, 6))
    nz = bank.noise
    # Element for element the same sums: byte-identical recordings and data sets.
    np.testing.assert_array_equal(tel["voltage_V"], bank.last.voltage_V + nz.voltage_V * z[0])
    np.testing.assert_array_equal(tel["current_A"], bank.last.current_A + nz.current_A * z[1])
    np.testing.assert_array_equal(tel["speed_rps"], bank.last.speed_rps + nz.speed_rps * z[2])
    # Both paths leave the generator in the same state.
    assert bank.rng.bit_generator.state == rng.bit_generator.state


@pytest.mark.parametrize("n_vehicles", [1, 3])
def test_telemetry_hands_out_fresh_arrays(p, n_vehicles):
    # The noise is drawn into a buffer kept by the bank: what one call returned
    # must not change when the next call draws again (the run loop records it).
    bank = ThrusterBank(p, n_vehicles, rng=np.random.default_rng(8))
    bank.step(0.0, 0.1, 0.6, 0.0)
    first = bank.telemetry()
    kept = {k: v.copy() for k, v in first.items()}
    second = bank.telemetry()
    bank.last.voltage_V = bank.last.voltage_V.copy()  # the other formula, after a replaced output
    third = bank.telemetry()
    for k in kept:
        np.testing.assert_array_equal(first[k], kept[k])
        assert not np.array_equal(second[k], first[k]) and not np.array_equal(third[k], second[k])
        assert first[k].shape == (n_vehicles, 6)


def test_telemetry_follows_a_replaced_output_and_noise(p):
    bank = ThrusterBank(p, 1, rng=np.random.default_rng(3))
    out = bank.step(0.0, 0.1, 0.5, 0.0)
    bank.noise = TelemetryNoise(0.0, 0.0, 0.0)
    np.testing.assert_array_equal(bank.telemetry()["speed_rps"], out.speed_rps)
    out.speed_rps = np.full((1, 6), 7.0)
    np.testing.assert_array_equal(bank.telemetry()["speed_rps"], np.full((1, 6), 7.0))


def test_fault_parameters_1_equals_fault_parameters(p):
    rng = np.random.default_rng(0)
    sev = rng.uniform(0, 1, (50, len(FAULT_KINDS)))
    sev[::7] = 0.0
    sev[3::7] = 1.0
    ref = fault_parameters(p, sev)
    order = ("K", "R", "KT_f", "KT_r", "KQ_f", "KQ_r", "Qc", "Bv", "sigma")
    i = FAULT_KINDS.index
    for row, s in enumerate(sev):
        got = _fault_parameters_1(p, s[i("motor_fault")], s[i("entwined")], s[i("blade_damage")],
                                  s[i("stuck")], s[i("idling")])
        for k, g in zip(order, got):
            assert g == pytest.approx(float(ref[k][row]), rel=1e-15, abs=0.0), k


def test_fast_severities_match_the_schedule(p):
    sched = FaultSchedule((Fault("entwined", 2, 0.8, onset_s=1.0, ramp_s=2.0), Fault("entwined", 2, 0.5, onset_s=0.5),
                           Fault("stuck", 0, 0.6, onset_s=2.0)))
    bank = ThrusterBank(p, 1, sched)
    for t in (0.0, 0.5, 1.0, 1.7, 2.0, 2.9, 3.0, 10.0):
        s = bank.severities(t)[0]
        eff = fault_parameters(p, s)
        got = bank._effective_one(t)  # _thruster_1 tuples: K, R, Q_c, …, K_Q,f ρD⁴ at 11
        for th in range(6):
            assert got[th][1] == pytest.approx(float(eff["R"][th]), rel=1e-15)
            assert got[th][2] == pytest.approx(float(eff["Qc"][th]), rel=1e-15, abs=1e-300)
            assert got[th][11] == pytest.approx(float(eff["KQ_f"][th]) * p.rho * p.D**4, rel=1e-15)


@pytest.mark.parametrize("shapes", [((), (), ()), ((6,), (), (6,)), ((1, 6), (1, 1), (1, 6)), ((3,), (3,), ()),
                                    ((2, 1), (), (1, 3)), ((40,), (), (40,))])
def test_fast_command_for_thrust_equals_vectorised(p, shapes):
    rng = np.random.default_rng(1)
    sT, sV, sva = shapes
    T = rng.uniform(-45, 60, sT)          # beyond both thrust limits too
    V = rng.uniform(10, 16.5, sV)
    va = rng.uniform(-0.4, 0.4, sva)
    if T.ndim:
        T.flat[0] = 0.0
        T.flat[-1] = 1e-9
    got = command_for_thrust(p, T, V, va)
    ref = _command_for_thrust_batch(p, T, V, va)
    assert type(got) is type(ref) and got.shape == ref.shape
    np.testing.assert_allclose(got, ref, rtol=1e-13, atol=1e-15)


def test_fast_paths_raise_the_vectorised_messages(p):
    bank = ThrusterBank(p, 1)
    with pytest.raises(ParameterError, match="thruster command must be finite"):
        bank.step(0.0, 0.1, [0.1, np.nan, 0, 0, 0, 0], 0.0)
    with pytest.raises(ParameterError, match=r"command and inflow_mps must broadcast to \(1, 6\)"):
        bank.step(0.0, 0.1, np.zeros(5), 0.0)
    with pytest.raises(ParameterError, match="dt=-0.1 must be > 0"):
        bank.step(0.0, -0.1, 0.0, 0.0)
    with pytest.raises(DivergenceError, match="thruster rotor speed is not finite"):
        bank.step(0.0, 0.1, 0.5, np.nan)
    with pytest.raises(ParameterError, match="thrust_N must be finite"):
        command_for_thrust(p, [1.0, np.inf], 12.0)
    with pytest.raises(ParameterError, match=r"supply_V=0.0 must be > 0"):
        command_for_thrust(p, 1.0, 0.0)
    with pytest.raises(FaultError, match="expected one per vehicle"):
        ThrusterBank(p, 1, schedules=[None, None])


def _fine_hold(p, battery, u, va, dt, h):
    """Reference: terminal voltages held over tiny sub-steps h (→ the coupled ODE as h → 0)."""
    eff = fault_parameters(p, None)
    omega = np.zeros((1, 6))
    d = command_to_duty(u, p)
    for _ in range(int(round(dt / h))):
        v, _ = supply_voltages(battery, eff, d, omega)
        omega = advance_rotor(p, eff, omega, d, v, va, h)
    return omega


@pytest.mark.parametrize("dt", [0.01, 0.02, 0.05, 0.1, 0.4])
def test_battery_coupling_scheme_accuracy(p, dt):
    # From rest to a command step: the bus sags most, the coupling matters most.
    bat = Battery(13.0, 0.05, 0.05)
    u = np.array([[1.0, -1.0, 0.8, -0.6, 0.4, 1.0]])
    va = np.full((1, 6), 0.1)
    bank = ThrusterBank(p, 1, battery=bat)
    bank.step(0.0, dt, u, va)
    ref = _fine_hold(p, bat, u, va, dt, 2e-4)
    # The fine hold is first order in h; at h = 0.2 ms it is within 0.03 rad/s
    # of h = 0.1 ms here. Bound 2.5 rad/s, 0.8 % of full speed (≈ 300 rad/s);
    # measured 0.17, 0.66, 0.46, 1.89, 7e-5 rad/s. The former 25 ms voltage
    # hold: 1.8, 6.2, 7.2, 1.6, 6e-5. With a fixed weight the blend fails:
    # w = 1/2 (trapezoidal) misses by 13 rad/s at dt = 0.1 s, w = 0 (the
    # predicted end voltage) by 4.1 at 0.02 s.
    assert np.max(np.abs(bank.omega - ref)) < 2.5
