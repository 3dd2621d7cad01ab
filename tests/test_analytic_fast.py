"""The compiled analytic model against the Fossen equations written out in numpy.

``fossen_derivatives`` (kernels ``kinematics_into``, ``kinetics``) and
``AnalyticEngine`` (kernel ``rk4``, quaternion state, blocks of ``LANES``
vehicles one per vector lane) are compared with
``numpy_rhs`` below, an independent composition of
Fossen 2021 Eqs. 2.18, 2.41, 3.46, 4.6 and §6.4, 10.3 on matrices; and every
current field's compiled form with its ``velocity``.
"""

import dataclasses

import numpy as np
import pytest

from twin.current import BatchUniformCurrent, DepthProfileCurrent, GaussMarkovCurrent, UniformCurrent, current_at
from twin.engines.analytic import LANES, AnalyticEngine, fossen_derivatives
from twin.frames import kinematics, quaternion_from_euler, rotation_matrix
from twin.hydro import coriolis_matrix, skew
from twin.vehicle import load_vehicle

# Round-off: both sides sum the same terms in a different order; the largest
# terms are ~1e2 (N per kg), so 1e-12 relative (plus 1e-12 absolute near zero)
# is ~1e4 ulp of slack and still 10 orders below any physics error.
RTOL = ATOL = 1e-12


@pytest.fixture(scope="module")
def vehicle():
    return load_vehicle()[1]


def numpy_rhs(t, eta, nu, tau, vehicle, current):
    """(η̇, ν̇) for a batch with C(ν) and g(η) formed as matrices (Fossen 2021
    Eq. 3.46 and Eq. 4.6), J(η) from ``twin.frames``."""
    R = rotation_matrix(eta[:, 3], eta[:, 4], eta[:, 5])
    v_c = np.einsum("nji,nj->ni", R, current.velocity(t, eta[:, :3]))
    nu_c = np.concatenate([v_c, np.zeros_like(v_c)], axis=1)
    nu_r = nu - nu_c
    d = R[:, 2, :]
    f_g, f_b = vehicle.W * d, -vehicle.B * d
    g = -np.concatenate([f_g + f_b, np.cross(vehicle.r_g, f_g) + np.cross(vehicle.r_b, f_b)], axis=1)
    C_RB = coriolis_matrix(vehicle.M_RB, nu)
    C_A = coriolis_matrix(vehicle.M_A, nu_r)
    D = vehicle.D_L + vehicle.D_Q * np.abs(nu_r)
    nu_c_dot = np.concatenate([np.einsum("nij,nj->ni", skew(v_c), nu[:, 3:]), np.zeros_like(v_c)], axis=1)
    force = (tau - np.einsum("nij,nj->ni", C_RB, nu) - np.einsum("nij,nj->ni", C_A, nu_r) - D * nu_r - g
             + nu_c_dot @ vehicle.M_A.T)
    return kinematics(eta, nu), np.linalg.solve(vehicle.M, force.T).T


def random_batch(rng, n, angle_range=4 * np.pi):
    eta = np.concatenate(
        [
            rng.normal(size=(n, 3)) * 5 + [0, 0, 10],
            rng.uniform(-angle_range, angle_range, size=(n, 1)),
            rng.uniform(-1.3, 1.3, size=(n, 1)),  # θ: away from the ±90° singularity of J2
            rng.uniform(-angle_range, angle_range, size=(n, 1)),
        ],
        axis=1,
    )
    nu = rng.uniform(-1.0, 1.0, size=(n, 6))
    tau = rng.normal(size=(n, 6)) * 20
    return eta, nu, tau


def assert_same_rhs(vehicle, current, eta, nu, tau, t=3.7):
    compiled = fossen_derivatives(t, eta, nu, tau, vehicle, current)
    ref = numpy_rhs(t, eta, nu, tau, vehicle, current)
    for name, a, b in zip(("eta_dot", "nu_dot"), compiled, ref):
        assert a.shape == b.shape == eta.shape, name
        np.testing.assert_allclose(a, b, rtol=RTOL, atol=ATOL, err_msg=name)
    return compiled, ref


CURRENTS = {
    "still": UniformCurrent(),
    "uniform": UniformCurrent((0.3, -0.2, 0.05)),
    "depth profile": DepthProfileCurrent(0.5, 0.8, seabed_depth_m=20.0),
    "gauss-markov": GaussMarkovCurrent(0.05, np.random.default_rng(3), sigma=0.01),
}


@pytest.mark.parametrize("name", CURRENTS)
def test_rhs_equals_the_matrix_form_on_random_batches(vehicle, name):
    rng = np.random.default_rng(11)
    eta, nu, tau = random_batch(rng, 257)
    _, ref = assert_same_rhs(vehicle, CURRENTS[name], eta, nu, tau)
    assert np.abs(ref[1]).max() > 10  # the comparison is not between near-zero arrays


def test_rhs_at_the_special_angles(vehicle):
    specials = np.array([0.0, np.pi, -np.pi, np.pi / 2, -np.pi / 2, 3 * np.pi, 1e-300, 1000.0])
    grid = np.array(np.meshgrid(specials, [0.0, 1.2, -1.2, 1e-9], specials)).reshape(3, -1).T
    n = len(grid)
    rng = np.random.default_rng(2)
    eta = np.concatenate([rng.normal(size=(n, 3)), grid], axis=1)
    nu = rng.uniform(-1, 1, size=(n, 6))
    assert_same_rhs(vehicle, UniformCurrent((0.1, 0.05, 0.0)), eta, nu, rng.normal(size=(n, 6)))


def test_rhs_is_general_in_the_vehicle(vehicle):
    # A full symmetric M_A and off-centre CB: the kernels must not lean on
    # the BlueROV2's diagonal added mass or r_b = 0.
    rng = np.random.default_rng(7)
    Q = rng.normal(size=(6, 6))
    M_A = Q @ Q.T + np.diag([5.0, 12.0, 14.0, 0.2, 0.2, 0.2])
    odd = dataclasses.replace(
        vehicle, M_A=M_A, r_b=np.array([0.01, -0.02, -0.03]), D_L=rng.uniform(1, 5, 6), D_Q=rng.uniform(1, 30, 6)
    )
    eta, nu, tau = random_batch(rng, 64)
    assert_same_rhs(odd, UniformCurrent((0.2, 0.1, -0.05)), eta, nu, tau)


def test_per_vehicle_current_reaches_each_vehicle(vehicle):
    rng = np.random.default_rng(4)
    eta, nu, tau = random_batch(rng, 5)
    assert_same_rhs(vehicle, BatchUniformCurrent(rng.normal(size=(5, 3)) * 0.1), eta, nu, tau)


def numpy_rk4(vehicle, current, eta, nu, tau, dt, steps):
    """Classical RK4 written plainly on ``numpy_rhs`` (Euler angles)."""
    t = 0.0
    for _ in range(steps):
        k1e, k1n = numpy_rhs(t, eta, nu, tau, vehicle, current)
        k2e, k2n = numpy_rhs(t + dt / 2, eta + dt / 2 * k1e, nu + dt / 2 * k1n, tau, vehicle, current)
        k3e, k3n = numpy_rhs(t + dt / 2, eta + dt / 2 * k2e, nu + dt / 2 * k2n, tau, vehicle, current)
        k4e, k4n = numpy_rhs(t + dt, eta + dt * k3e, nu + dt * k3n, tau, vehicle, current)
        eta = eta + dt / 6 * (k1e + 2 * k2e + 2 * k3e + k4e)
        nu = nu + dt / 6 * (k1n + 2 * k2n + 2 * k3n + k4n)
        t += dt
    return eta, nu


def quaternion_rotation(q):
    """R(q) = I + 2η S(ε) + 2 S(ε)² of unit q = [η ε] (Fossen 2021 Eq. 2.72), (n, 4) → (n, 3, 3)."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    S = skew(q[:, 1:])
    return np.eye(3) + 2 * q[:, :1, None] * S + 2 * S @ S


def numpy_quaternion_rk4(vehicle, current, eta, nu, tau, dt, steps):
    """Classical RK4 on [p ; q ; ν] written plainly: ṗ = R(q) v, q̇ = ½ T(q) ω
    (Fossen 2021 Eq. 2.78, T(q) = ½ [−εᵀ ; η I + S(ε)]), ν̇ of ``numpy_rhs`` at
    the Euler angles of R(q/|q|); q renormalised after each step. Returns η, ν."""
    def rhs(t, x):
        q = x[:, 3:7] / np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
        R = quaternion_rotation(q)
        angles = np.stack([np.arctan2(R[:, 2, 1], R[:, 2, 2]), -np.arcsin(R[:, 2, 0]),
                           np.arctan2(R[:, 1, 0], R[:, 0, 0])], axis=1)
        _, nu_dot = numpy_rhs(t, np.concatenate([x[:, :3], angles], axis=1), x[:, 7:], tau, vehicle, current)
        q = x[:, 3:7]  # T(q) of the stage's own q; R(q) above of the normalised one
        T = np.concatenate([-q[:, None, 1:], q[:, :1, None] * np.eye(3) + skew(q[:, 1:])], axis=1) / 2
        return np.concatenate([np.einsum("nij,nj->ni", R, x[:, 7:10]), np.einsum("nij,nj->ni", T, x[:, 10:]),
                               nu_dot], axis=1)

    q0 = quaternion_from_euler(eta[:, 3], eta[:, 4], eta[:, 5])
    x, t = np.concatenate([eta[:, :3], q0, nu], axis=1), 0.0
    for _ in range(steps):
        k1 = rhs(t, x)
        k2 = rhs(t + dt / 2, x + dt / 2 * k1)
        k3 = rhs(t + dt / 2, x + dt / 2 * k2)
        k4 = rhs(t + dt, x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
        t += dt
    R = quaternion_rotation(x[:, 3:7])
    angles = np.stack([np.arctan2(R[:, 2, 1], R[:, 2, 2]), -np.arcsin(R[:, 2, 0]), np.arctan2(R[:, 1, 0], R[:, 0, 0])], 1)
    return np.concatenate([x[:, :3], angles], axis=1), x[:, 7:]


def wrapped(a):
    return np.angle(np.exp(1j * a))


@pytest.mark.parametrize("name", ["depth profile", "gauss-markov"])
def test_engine_trajectory_equals_plain_rk4(vehicle, name):
    rng = np.random.default_rng(9)
    n = 16
    eta0, nu0, _ = random_batch(rng, n, angle_range=np.pi)
    thrust = rng.uniform(-4, 4, size=(n, 6))
    current = CURRENTS[name]
    engine = AnalyticEngine(vehicle, current, n_vehicles=n, dt=0.01)
    engine.reset(eta=eta0, nu=nu0)
    engine.set_thrust(thrust)
    engine.step(300)
    tau = thrust @ vehicle.allocation_matrix.T
    eta_ref, nu_ref = numpy_quaternion_rk4(vehicle, current, eta0, nu0, tau, 0.01, 300)
    assert engine.time == pytest.approx(3.0)
    assert np.abs(engine.eta - eta0).max() > 0.1  # the vehicles did move
    # The same RK4 on the same state: 300 steps of round-off on a damped
    # system stay at the 1e-13 level (angles compared modulo 2π).
    eta = engine.eta
    np.testing.assert_allclose(eta[:, :3], eta_ref[:, :3], rtol=0, atol=1e-11)
    np.testing.assert_allclose(wrapped(eta[:, 3:] - eta_ref[:, 3:]), 0.0, atol=1e-11)
    np.testing.assert_allclose(engine.nu, nu_ref, rtol=0, atol=1e-11)
    # RK4 in Euler angles is another discretisation of the same ODE: the two
    # differ by RK4's truncation error, O(dt⁴) — halving the step cuts the
    # gap about 16 times (≥ 10 accepted: the constants differ a little).
    gaps = []
    for dt, steps in ((0.01, 300), (0.005, 600)):
        engine = AnalyticEngine(vehicle, current, n_vehicles=n, dt=dt)
        engine.reset(eta=eta0, nu=nu0)
        engine.set_thrust(thrust)
        engine.step(steps)
        eta_e, nu_e = numpy_rk4(vehicle, current, eta0, nu0, tau, dt, steps)
        gaps.append(max(np.abs(wrapped(engine.eta - eta_e)).max(), np.abs(engine.nu - nu_e).max()))
    assert 1e-12 < gaps[0] < 1e-4
    assert gaps[0] / gaps[1] > 10


@pytest.mark.parametrize("field", [
    UniformCurrent((0.1, -0.05, 0.02)),
    DepthProfileCurrent(0.3, 2.0, seabed_depth_m=25.0),
    GaussMarkovCurrent(0.05, np.random.default_rng(8), sigma=0.01, dt_s=0.7),
    BatchUniformCurrent(np.array([[0.05, 0.0, 0.0], [0.0, 0.08, 0.01], [-0.02, 0.03, 0.0]])),
], ids=lambda f: type(f).__name__)
def test_compiled_current_equals_velocity(field):
    rng = np.random.default_rng(1)
    positions = rng.normal(size=(3, 3)) * [50, 50, 20] + [0, 0, 10]
    for t in (0.0, 0.35, 7.0, 123.4, 299.9):
        expected = field.velocity(t, positions)
        compiled = field.compiled(t)
        for i in range(3):
            out = np.empty(3)
            current_at(*compiled, t, i, positions[i], out)
            np.testing.assert_allclose(out, expected[i], rtol=1e-15, atol=1e-17)


def test_gauss_markov_realisation_is_independent_of_the_query_order():
    late_first = GaussMarkovCurrent(0.05, np.random.default_rng(5), sigma=0.01)
    in_order = GaussMarkovCurrent(0.05, np.random.default_rng(5), sigma=0.01)
    late_first.compiled(500.0)
    for t in np.linspace(0, 400, 41):
        np.testing.assert_array_equal(in_order.velocity(t, np.zeros(3)), late_first.velocity(t, np.zeros(3)))


def test_state_accessors_are_copies(vehicle):
    engine = AnalyticEngine(vehicle, n_vehicles=2)
    engine.reset(eta=[1.0, 2, 3, 0, 0, 0.5])
    eta = engine.eta
    eta[:] = 99.0
    np.testing.assert_array_equal(engine.eta[:, 0], [1.0, 1.0])
    assert engine.eta.flags.c_contiguous and engine.eta.shape == (2, 6)


@pytest.mark.parametrize("n", [1, LANES - 1, LANES, 2 * LANES + 5])
def test_a_batch_flies_each_vehicle_as_its_own_run(vehicle, n):
    # rk4 steps the batch in blocks of LANES vehicles, one per vector lane,
    # with a scalar tail for the last n mod LANES: every vehicle, whichever
    # block and lane it lands in, and its own per-vehicle current (the lane's
    # vehicle index), must fly exactly as a batch of one. The same IEEE
    # operations in the same order in every lane (no fastmath): equal to the
    # last bit, so no tolerance.
    rng = np.random.default_rng(21)
    eta0, nu0, _ = random_batch(rng, n, angle_range=np.pi)
    thrust = rng.uniform(-4, 4, size=(n, 6))
    v_c = rng.uniform(-0.1, 0.1, size=(n, 3))
    batch = AnalyticEngine(vehicle, BatchUniformCurrent(v_c), n_vehicles=n, dt=0.01)
    batch.reset(eta=eta0, nu=nu0)
    batch.set_thrust(thrust)
    batch.step(150)
    assert batch.time == pytest.approx(1.5)
    for v in range(n):
        one = AnalyticEngine(vehicle, BatchUniformCurrent(v_c[v:v + 1]), n_vehicles=1, dt=0.01)
        one.reset(eta=eta0[v], nu=nu0[v])
        one.set_thrust(thrust[v:v + 1])
        one.step(150)
        np.testing.assert_array_equal(batch._x[v], one._x[0], err_msg=f"vehicle {v}")
    if n > 1:  # the currents differ, so the vehicles do: the comparison is not of copies
        assert np.abs(np.diff(batch.nu, axis=0)).max() > 1e-3


def test_batch_trajectory_in_blocks_equals_plain_rk4(vehicle):
    # Two full blocks and a tail against the numpy RK4 (as in
    # test_engine_trajectory_equals_plain_rk4, the same tolerance: 300 steps
    # of round-off on a damped system stay at the 1e-13 level).
    rng = np.random.default_rng(5)
    n = 2 * LANES + 3
    eta0, nu0, _ = random_batch(rng, n, angle_range=np.pi)
    thrust = rng.uniform(-4, 4, size=(n, 6))
    current = CURRENTS["depth profile"]
    engine = AnalyticEngine(vehicle, current, n_vehicles=n, dt=0.01)
    engine.reset(eta=eta0, nu=nu0)
    engine.set_thrust(thrust)
    engine.step(300)
    eta_ref, nu_ref = numpy_quaternion_rk4(vehicle, current, eta0, nu0, thrust @ vehicle.allocation_matrix.T, 0.01, 300)
    eta = engine.eta
    assert np.abs(eta - eta0).max() > 0.1
    np.testing.assert_allclose(eta[:, :3], eta_ref[:, :3], rtol=0, atol=1e-11)
    np.testing.assert_allclose(wrapped(eta[:, 3:] - eta_ref[:, 3:]), 0.0, atol=1e-11)
    np.testing.assert_allclose(engine.nu, nu_ref, rtol=0, atol=1e-11)


def test_rk4_refuses_a_scratch_too_small_for_a_block(vehicle):
    # rk4's block views have no bounds checks of their own: the size is checked once, up front.
    from twin.engines.analytic import RK4_SCRATCH, hydro_parameters, rk4

    x = np.zeros((3, 13))
    x[:, 3] = 1.0
    with pytest.raises(ValueError, match="RK4_SCRATCH"):
        rk4(x, np.zeros((3, 6)), 0.0, 0.01, 1, hydro_parameters(vehicle), *UniformCurrent().compiled(),
            np.zeros(RK4_SCRATCH - 1))
