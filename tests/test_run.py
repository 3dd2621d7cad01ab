"""The closed loop: every scenario on both engines, convergence, determinism,
surfacing, and a recording read back against the RunResult."""

import dataclasses
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from twin.control.fuzzy import FuzzyController
from twin.run import run_batch_errors, run_scenario
from twin.scenario import load_scenario, parse_scenario
from twin.current import BatchUniformCurrent

SCENARIOS = sorted((Path(__file__).resolve().parents[1] / "scenarios").glob("*.toml"))


@pytest.mark.parametrize("engine", ["mujoco", "analytic"])
@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_runs_briefly_on_both_engines(path, engine):
    r = run_scenario(load_scenario(path), engine=engine, time_limit_s=4.0)
    assert r.metrics["engine"] == engine
    assert r.metrics["sim_time_s"] == pytest.approx(4.0, abs=0.11)
    assert np.all(np.isfinite(r.series["eta"]))
    # Starting on (or near) the path, the vehicle does not wander off in 4 s.
    assert np.all(np.abs(r.series["eta"][:, 2] - r.series["eta"][0, 2]) < 0.5)


def line_scenario(**extra):
    data = {
        "seed": 3,
        "simulation": {"engine": "analytic", "physics_dt_s": 0.01, "control_dt_s": 0.1, "time_limit_s": 120},
        "initial": {"position_m": [0, 3, 2], "euler_deg": [0, 0, 30]},
        "path": {"kind": "waypoints", "depth_m": 2.0, "waypoints": [[0, 0], [40, 0]]},
        "current": {"kind": "uniform", "speed_mps": 0.05, "direction_deg": 90},
    }
    for k, v in extra.items():
        data.setdefault(k, {}).update(v) if isinstance(v, dict) else data.__setitem__(k, v)
    return parse_scenario(data, name="line")


@pytest.mark.parametrize("engine", ["mujoco", "analytic"])
def test_dvl_variant_converges_to_the_path_in_a_cross_current(engine):
    r = run_scenario(line_scenario(controller={"speed_reference": "ground"}), engine=engine, time_limit_s=120)
    e = r.series["cross_track_error_m"]
    assert abs(e[0]) == pytest.approx(3.0, abs=0.05)  # starts 3 m to starboard
    # The integral ground-speed loops absorb the 0.05 m/s cross current, so
    # the fuzzy correction only has the initial offset to remove.
    late = np.abs(e[r.time_s > 30])
    assert np.all(np.diff(late) < 1e-6)
    assert late[-1] < 0.5 * abs(e[0])
    assert np.abs(r.series["eta"][r.time_s > 60, 2] - 2.0).max() < 0.05  # depth held against 2 N of buoyancy


def test_heading_steered_vehicle_settles_where_the_fuzzy_output_is_the_crab_angle():
    # The seed's setting: surge 0.15 m/s through the water, no sway. A
    # 0.05 m/s current across the path is held only by heading into it,
    # U sin Δψ + v_c = 0, and with ė = 0 at rest Δψ comes from e alone, so
    # the vehicle settles at the offset e_ss where Δψ(e_ss, 0) = −asin(v_c/U).
    r = run_scenario(line_scenario(simulation={"time_limit_s": 300}, path={"waypoints": [[0, 0], [80, 0]]}),
                     engine="analytic")
    e, t = r.series["cross_track_error_m"], r.time_s
    late = e[t > 200]
    assert np.ptp(late) < 0.02  # settled (a slow creep of mm/s at most)
    e_ss = float(late.mean())
    d_psi = FuzzyController().evaluate(e_ss, 0.0)
    # Tolerance: the residual ė over the window and the heading loop's lag.
    assert float(d_psi) == pytest.approx(-np.arcsin(0.05 / 0.15), abs=np.radians(1.0))
    assert 0.4 < e_ss < 3.0  # right of the path (the current pushes to starboard), inside the e terms


def test_engines_agree_on_a_closed_loop_run():
    a = run_scenario(line_scenario(), engine="analytic", time_limit_s=60)
    m = run_scenario(line_scenario(), engine="mujoco", time_limit_s=60)
    # Same controller and thrusters; only the integrator differs (RK4 vs semi-implicit Euler, 10 ms).
    np.testing.assert_allclose(a.series["eta"][:, :3], m.series["eta"][:, :3], atol=0.05)


def test_same_seed_same_run_and_other_seed_other_current():
    s = load_scenario(SCENARIOS[0].parent / "sine.toml")
    a = run_scenario(s, engine="analytic", time_limit_s=20)
    b = run_scenario(s, engine="analytic", time_limit_s=20)
    for k in a.series:
        np.testing.assert_array_equal(a.series[k], b.series[k])
    assert {k: v for k, v in a.metrics.items() if "wall" not in k and "real_time" not in k} == \
           {k: v for k, v in b.metrics.items() if "wall" not in k and "real_time" not in k}
    c = run_scenario(s, engine="analytic", time_limit_s=20, seed=99)
    assert not np.array_equal(a.series["current_mps"], c.series["current_mps"])


def test_losing_both_vertical_thrusters_surfaces_the_vehicle():
    r = run_scenario(load_scenario(SCENARIOS[0].parent / "surface_on_fault.toml"), engine="analytic")
    kinds = [e.kind for e in r.events]
    assert r.metrics["surfaced"] and not r.metrics["completed"]
    assert kinds.index("fault_onset") < kinds.index("surfacing") < kinds.index("surfaced")
    assert r.series["eta"][-1, 2] <= 0.3
    # After the abort every command is zero.
    t_abort = next(e.time_s for e in r.events if e.kind == "surfacing")
    assert np.all(r.series["command"][r.time_s > t_abort + 1e-9] == 0.0)


def test_a_lost_thruster_is_reallocated_and_the_mission_goes_on():
    # Still water: in the seed's heading-steered setting a cross current alone
    # holds the vehicle at its crab offset, which is not what this test is about.
    s = line_scenario(faults=[{"kind": "stuck", "thruster": "F5", "severity": 1.0, "onset_s": 20.0}],
                      initial={"position_m": [0, 0, 2], "euler_deg": [0, 0, 0]}, current={"speed_mps": 0.0})
    r = run_scenario(s, engine="analytic", time_limit_s=120)
    assert any(e.kind == "reallocation" and "F5 0.00" in e.detail for e in r.events)
    after = r.time_s > 20.5
    assert np.all(r.series["effectiveness"][after, 4] == 0.0)
    assert np.abs(r.series["thrust_N"][after, 4]).max() < 1e-6  # a stuck rotor gives no thrust
    # Started on the path: the fault's transient stays small and dies out.
    assert np.abs(r.series["cross_track_error_m"]).max() < 0.3
    assert np.abs(r.series["cross_track_error_m"][r.time_s > 80]).max() < 0.1


def test_batch_rows_equal_single_vehicle_batches():
    s = line_scenario()
    currents = np.array([[0.0, 0.05, 0.0], [0.03, -0.02, 0.0], [-0.05, 0.0, 0.01]])
    batch = run_batch_errors(s, n=3, current=BatchUniformCurrent(currents), time_limit_s=30)
    for i in range(3):
        one = run_batch_errors(s, n=1, current=BatchUniformCurrent(currents[i:i + 1]), time_limit_s=30)
        # Row-wise numpy; the thruster noise draws differ in shape, which is why only the physics is compared.
        assert one["mean_error_m"][0] == pytest.approx(batch["mean_error_m"][i], rel=1e-6, abs=1e-9)


def test_recording_reads_back_as_the_run_result(tmp_path):
    from twin.record import Recorder
    from twin.vehicle import load_model

    s = line_scenario(faults=[{"kind": "entwined", "thruster": "F3", "severity": 0.7, "onset_s": 2.0}])
    out = tmp_path / "run.rrd"
    with Recorder(out, model=load_model(), recording_id="line-3", flush_every=64) as rec:
        r = run_scenario(s, engine="analytic", recorder=rec, time_limit_s=15)
    n = len(r.time_s)
    rows = defaultdict(list)
    entities = set()
    for chunk in RrdReader(out).stream().to_chunks():
        entities.add(chunk.entity_path)
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            col = batch.column(name)
            if name == "sim_time":
                col = col.cast(pa.int64())  # durations in ns
            rows[(chunk.entity_path, name)].extend(col.to_pylist())
    for entity in ("/world/path", "/error/cross_track_error_m", "/telemetry/speed_rps", "/thrust/thrust_N", "/events"):
        assert entity in entities, entity
    err = rows[("/error/cross_track_error_m", "Scalars:scalars")]
    assert len(err) == n
    np.testing.assert_allclose(np.array(err).ravel(), r.series["cross_track_error_m"], rtol=0, atol=1e-12)
    speed = np.array(rows[("/telemetry/speed_rps", "Scalars:scalars")])
    np.testing.assert_allclose(speed, r.series["speed_rps"], atol=1e-12)
    t = np.array(rows[("/error/cross_track_error_m", "sim_time")], dtype=float) * 1e-9
    np.testing.assert_allclose(t, r.time_s, atol=1e-6)
    texts = " ".join(str(v) for k, v in rows.items() if k[0] == "/events" and "Text" in k[1])
    for e in r.events:
        assert e.detail in texts


def test_batch_figures_equal_the_single_run_metrics():
    s = line_scenario(initial={"position_m": [0, 1, 2], "euler_deg": [0, 0, 0]},
                      simulation={"time_limit_s": 40})
    single = run_scenario(s, engine="analytic").metrics
    batch = run_batch_errors(s, n=1, current=s.current.build(np.random.default_rng(s.seed)))
    for key in ("mean_error_m", "std_error_m", "min_error_m", "max_error_m", "path_length_m", "sim_time_s"):
        # Same loop, same steps; the batch keeps running sums (std via E[x²] − E[x]²).
        assert batch[key][0] == pytest.approx(single[key], rel=1e-9, abs=1e-9), key
    assert bool(batch["completed"][0]) == single["completed"]


def test_fault_tolerance_decides_when_one_side_loses_both_thrusters():
    # F3 and F5 (the left pair) stuck at 60 s in a 0.08 m/s current: with the
    # diagnosis the stack finds the mission impossible and surfaces (seed §4:
    # "stopped and floated up for recovery"); without it, the allocation keeps
    # commanding the dead pair and the vehicle is swept off the path.
    base = load_scenario(SCENARIOS[0].parent / "obstacles_side_stuck.toml")
    aware = dataclasses.replace(base, diagnosis=dataclasses.replace(base.diagnosis, kind="oracle"))
    r = run_scenario(aware, engine="analytic", time_limit_s=200)
    assert r.metrics["surfaced"] and not r.metrics["completed"]
    unaware = dataclasses.replace(base, diagnosis=dataclasses.replace(base.diagnosis, kind="none"))
    u = run_scenario(unaware, engine="analytic", time_limit_s=300)
    assert not u.metrics["surfaced"]
    assert np.abs(u.series["cross_track_error_m"]).max() > 5.0


def test_the_mission_ends_at_the_path_end_even_off_the_path():
    # Starting 6 m to starboard of a 6 m path, the vehicle's station reaches
    # the end long before it can close the offset: the run stops there (no
    # drift after it is scored) and does not count as completed.
    s = line_scenario(initial={"position_m": [0, 6, 2], "euler_deg": [0, 0, 0]},
                      path={"waypoints": [[0, 0], [6, 0]]}, current={"speed_mps": 0.0})
    r = run_scenario(s, engine="analytic", time_limit_s=120)
    end = [e for e in r.events if e.kind == "off_path_end"]
    assert len(end) == 1 and not r.metrics["completed"]
    assert r.time_s[-1] == pytest.approx(end[0].time_s) and r.time_s[-1] < 110
    assert abs(r.series["cross_track_error_m"][-1]) > 3.0  # outside the arrival radius


def test_the_monitors_and_current_fields_are_the_declared_interfaces():
    from twin.current import BatchUniformCurrent, CurrentField, GaussMarkovCurrent, UniformCurrent
    from twin.diagnosis.base import LoopMonitor
    from twin.diagnosis.online import PfcmMonitor
    from twin.diagnosis.oracle import FaultUnawareMonitor, OracleMonitor
    from twin.resources import MJCF_DIR
    from twin.thruster import ThrusterParams
    from twin.vehicle import load_model

    params = ThrusterParams.from_model(load_model(MJCF_DIR / "auv.xml"))
    for monitor in (PfcmMonitor(params, 0), OracleMonitor(params, lambda t: np.zeros((2, 6, 6)), 2),
                    FaultUnawareMonitor(2)):
        assert isinstance(monitor, LoopMonitor)
        assert monitor.k.shape[1] == monitor.classes.shape[1] == monitor.typicality.shape[1] == 6
    batch = BatchUniformCurrent(np.array([[0.05, 0.0, 0.0], [0.0, 0.08, 0.0]]))
    for field in (UniformCurrent((0.1, 0.0, 0.0)), batch, GaussMarkovCurrent(0.05, np.random.default_rng(0))):
        assert isinstance(field, CurrentField)
        assert field.velocity(1.0, np.zeros((2, 3))).shape[-1] == 3 and field.describe()
    np.testing.assert_array_equal(batch.velocity(5.0, np.ones((2, 3))), batch.v)


def test_current_and_inflow_is_the_flow_each_thruster_meets():
    # Independent reference: per thruster, ν_c = [Rᵀ v_c ; 0] and the axial
    # inflow a_i · (v − v_c,b + ω × r_i) with numpy's cross product; the
    # kernel uses the identity a·(ω × r) = ω·(r × a). Tolerance: round-off.
    # The current comes from the field's compiled form: a per-vehicle batch,
    # and a field that varies with depth, against the fields' own velocity().
    from twin.control.stack import current_and_inflow, inflow_matrix
    from twin.current import BatchUniformCurrent, DepthProfileCurrent
    from twin.frames import rotation_matrix
    from twin.vehicle import load_vehicle

    _, vehicle = load_vehicle(load_scenario("sine").mjcf)
    rng = np.random.default_rng(5)
    n = 4
    eta = np.concatenate([rng.normal(size=(n, 3)), rng.uniform(-0.5, 0.5, (n, 3))], axis=1)
    nu = rng.normal(scale=0.3, size=(n, 6))
    v_c = rng.normal(scale=0.1, size=(n, 3))
    R = rotation_matrix(eta[:, 3], eta[:, 4], eta[:, 5])
    got_v_c, nu_c, inflow = current_and_inflow(2.0, eta, R, nu, *BatchUniformCurrent(v_c).compiled(2.0),
                                               inflow_matrix(vehicle))
    np.testing.assert_array_equal(got_v_c, v_c)
    a, r = vehicle.thruster_directions, vehicle.thruster_positions
    for k in range(n):
        c_body = R[k].T @ v_c[k]
        np.testing.assert_allclose(nu_c[k], np.r_[c_body, 0, 0, 0], atol=1e-15)
        v_r = nu[k, :3] - c_body
        expected = [a[i] @ (v_r + np.cross(nu[k, 3:], r[i])) for i in range(len(a))]
        np.testing.assert_allclose(inflow[k], expected, atol=1e-14)
    depth = DepthProfileCurrent(0.1, 0.7, seabed_depth_m=3.0)
    eta[:, 2] = [0.0, 1.0, 2.5, 4.0]  # at the surface, in the layer, below the seabed
    got_v_c, nu_c, _ = current_and_inflow(2.0, eta, R, nu, *depth.compiled(2.0), inflow_matrix(vehicle))
    np.testing.assert_allclose(got_v_c, depth.velocity(2.0, eta[:, :3]), rtol=1e-14, atol=1e-17)
    np.testing.assert_allclose(nu_c[:, :3], np.einsum("kji,kj->ki", R, got_v_c), atol=1e-15)


def test_mujoco_fleet_flies_each_vehicle_as_its_own_run():
    # n vehicles in one MuJoCo model (contacts off, block-diagonal dynamics)
    # against n one-vehicle runs on the same currents: equal to round-off.
    from twin.vehicle import fleet_model

    sc = dataclasses.replace(load_scenario("obstacles"), diagnosis=dataclasses.replace(
        load_scenario("obstacles").diagnosis, kind="oracle"))
    currents = np.array([[0.03, 0.01, 0.0], [-0.02, 0.06, 0.0], [0.0, -0.08, 0.0]])
    fleet = run_batch_errors(sc, n=3, current=BatchUniformCurrent(currents), engine="mujoco", time_limit_s=60.0)
    for i in range(3):
        one = run_batch_errors(sc, n=1, current=BatchUniformCurrent(currents[i:i + 1]), engine="mujoco",
                               time_limit_s=60.0)
        for key in ("mean_error_m", "max_abs_error_m", "path_length_m"):
            assert fleet[key][i] == pytest.approx(one[key][0], rel=1e-12, abs=1e-15), key
    assert len(set(np.round(fleet["mean_error_m"], 6))) == 3  # the currents made a difference
    m = fleet_model(sc.mjcf, 3)
    import mujoco

    assert m.nu == 18 and m.nq == 21 and m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT


def test_pfcm_monitor_in_a_mujoco_fleet_diagnoses_every_vehicle():
    # Two vehicles with F5 entwined from 30 s (the obstacle case) under PFCM:
    # each vehicle's own telemetry leads to its own reallocation of F5.
    from twin.run import ClosedLoop

    sc = load_scenario("obstacles")
    loop = ClosedLoop(sc, engine="mujoco", n=2, current=BatchUniformCurrent(np.array([[0.03, 0.0, 0.0],
                                                                                     [0.0, 0.03, 0.0]])))
    while loop.time < 40.0:
        loop.control()
        loop.advance()
    assert np.all(loop.k[:, 4] < 0.9) and np.all(loop.k[:, [0, 1, 2, 3, 5]] == 1.0)


def test_each_vehicle_of_a_batch_gets_the_thrust_limits_of_its_own_battery():
    # A batch must not share one vehicle's (or the mean) supply voltage:
    # each row is the healthy bollard thrust at that vehicle's own voltage.
    from twin.control.stack import ControlStack
    from twin.thruster import ThrusterParams, thrust_limits
    from twin.vehicle import load_vehicle

    model, vehicle = load_vehicle(load_scenario("sine").mjcf)
    params = ThrusterParams.from_model(model)
    path, _ = load_scenario("sine").path.build()
    stack = ControlStack(vehicle, params, path, 0.15, 3)
    lo, hi = stack.limit_rows(np.array([12.0, 16.0, 12.0]))
    for i, volts in enumerate((12.0, 16.0, 12.0)):
        t_min, t_max = thrust_limits(params, volts)
        np.testing.assert_allclose(lo[i], t_min, rtol=1e-12)
        np.testing.assert_allclose(hi[i], t_max, rtol=1e-12)
    assert hi[1, 0] > hi[0, 0] * 1.3  # 16 V against 12 V: the limits differ


def test_progress_reports_the_mean_error_of_the_steps_so_far():
    # The progress line's mean |e| (kept as a running sum) is Eq. 18 over the
    # steps logged up to the call: the same mean the series gives, to round-off.
    calls = []
    r = run_scenario(line_scenario(), time_limit_s=35.0, progress=lambda t, wall, e: calls.append((t, e)))
    assert len(calls) >= 3
    e = np.abs(r.series["cross_track_error_m"])
    for t, mean in calls:
        k = int(np.searchsorted(r.time_s, t - 1e-9))  # the steps logged before the call
        assert mean == pytest.approx(e[:k].mean(), rel=1e-12)
