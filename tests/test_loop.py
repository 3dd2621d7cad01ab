"""The compiled closed loop (``twin.loop.loop_steps``): a run in blocks, the
MuJoCo physics stepped inside the compiled call, is the run stepped one
control step at a time with the physics stepped from Python
(``ClosedLoop.control`` / ``advance``), bit for bit — through fault onsets,
PFCM confirmations, reallocations, ramped faults under the oracle and a
surfacing — and it hands the recorder every step before each event."""

import numpy as np
import pytest

from twin.current import BatchUniformCurrent
from twin.loop import BLOCK, END_NONE
from twin.run import SERIES, ClosedLoop, run_scenario
from twin.scenario import parse_scenario


def scenario(faults, diagnosis="pfcm", time_limit_s=60.0, **extra):
    data = {
        "seed": 5,
        "simulation": {"engine": "mujoco", "physics_dt_s": 0.005, "control_dt_s": 0.1, "time_limit_s": time_limit_s},
        "initial": {"position_m": [0, 1, 2], "euler_deg": [0, 0, 10]},
        "path": {"kind": "waypoints", "depth_m": 2.0, "waypoints": [[0, 0], [40, 0]]},
        "current": {"kind": "uniform", "speed_mps": 0.04, "direction_deg": 90},
        "faults": faults,
        "diagnosis": {"kind": diagnosis},
    }
    data.update(extra)
    return parse_scenario(data, name="loop")


def stepped(sc, steps):
    """The reference: ``steps`` control steps one at a time, physics from Python."""
    loop = ClosedLoop(sc)
    rows, events = [], []
    for i in range(steps):
        row, _, evs = loop.control()
        rows.append(row)
        events += evs
        if i < steps - 1:
            loop.advance()
    return {name: np.concatenate([r[name] for r in rows]) for name in SERIES}, events


CASES = {
    # PFCM: the onset, the confirmed diagnosis and the reallocation, mid-block.
    "pfcm_stuck": scenario([{"kind": "stuck", "thruster": "F5", "severity": 1.0, "onset_s": 12.3}]),
    # The oracle with a ramped fault: Python at every step of the ramp.
    "oracle_ramp": scenario([{"kind": "entwined", "thruster": "F2", "severity": 0.6, "onset_s": 8.0, "ramp_s": 3.0}],
                            diagnosis="oracle"),
    # Both vertical thrusters lost: the stack gives up and the vehicle floats up.
    "surfacing": scenario([{"kind": "motor_fault", "thruster": "F1", "severity": 1.0, "onset_s": 5.0},
                           {"kind": "motor_fault", "thruster": "F2", "severity": 1.0, "onset_s": 5.0}],
                          diagnosis="oracle", time_limit_s=200.0),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_the_compiled_blocks_fly_the_run_of_single_steps(case):
    sc = CASES[case]
    r = run_scenario(sc)
    ref, ref_events = stepped(sc, len(r.time_s))
    for name in SERIES:
        np.testing.assert_array_equal(r.series[name], ref[name], err_msg=name)
    # The run's events are the single steps' plus how it ended.
    assert [(e.time_s, e.kind, e.detail) for e in r.events[:-1]] == [(e.time_s, e.kind, e.detail) for e in ref_events]
    kinds = [e.kind for e in r.events]
    assert "fault_onset" in kinds and ("reallocation" in kinds or "diagnosis" in kinds)
    if case == "surfacing":
        assert kinds[-1] == "surfaced" and r.metrics["surfaced"]
        assert r.series["eta"][-1, 2] <= 0.3
    else:
        assert kinds[-1] == "time_limit"


def test_an_onset_stops_the_block_at_its_step():
    # The onset's event is raised by the step at its time, in the middle of a block.
    sc = CASES["pfcm_stuck"]
    r = run_scenario(sc, time_limit_s=20.0)
    onset = next(e for e in r.events if e.kind == "fault_onset")
    assert onset.time_s == pytest.approx(12.3)
    k = int(np.searchsorted(r.time_s, 12.3 - 1e-9))
    # The stuck rotor: no thrust from the first bank step at the onset on, full thrust before it.
    assert np.all(r.series["thrust_N"][k:, 4] == 0.0)
    assert np.abs(r.series["thrust_N"][k - 1, 4]) > 0.0


def test_the_recorder_gets_every_step_before_each_event():
    calls = []

    class Recorder:
        def log_scene(self, *a):
            pass

        def append_block(self, times, values):
            calls.append(("steps", float(times[0]), float(times[-1]), len(times)))

        def add_event(self, ev):
            calls.append(("event", ev.time_s, ev.kind))

    r = run_scenario(CASES["pfcm_stuck"], recorder=Recorder())
    assert sum(c[3] for c in calls if c[0] == "steps") == len(r.time_s)
    last_step = -np.inf
    for c in calls:
        if c[0] == "steps":
            assert c[1] > last_step  # in order, none twice
            last_step = c[2]
        elif c[2] == "time_limit":
            assert last_step == pytest.approx(c[1])  # how the run ended follows its last step
        else:
            # every step before the event's is handed over, and not its own
            assert c[1] - 0.1 - 1e-9 <= last_step < c[1] - 1e-9


def test_a_block_ends_at_the_block_size_and_resumes_where_it_stopped():
    # Two runs of the same steps in blocks of 7 and of 64 rows: the same steps.
    sc = CASES["pfcm_stuck"]
    runs = []
    for rows in (7, 64):
        loop = ClosedLoop(sc)
        got = []
        while True:
            loop.run_block(rows, 30.0, False, np.inf)
            block = dict(zip(BLOCK, loop.block))
            got.append(block["eta"][:loop.block_rows].copy())
            if loop.end != END_NONE:
                break
        runs.append(np.concatenate(got))
    np.testing.assert_array_equal(runs[0], runs[1])
    assert len(runs[0]) == 301


def test_a_divergence_inside_a_block_reports_its_step_and_keeps_the_rows_before_it():
    from twin.errors import DivergenceError
    from twin.loop import DIVERGED

    loop = ClosedLoop(CASES["pfcm_stuck"])
    loop.run_block(64, 30.0, False, np.inf)
    loop.engine.data.qvel[2] = 1e5  # a heave of 100 km/s: the split's next steps blow up
    why = loop.run_block(64, 30.0, False, np.inf)
    assert why == DIVERGED and loop.block_rows == 1  # the step whose physics diverged is kept
    with pytest.raises(DivergenceError, match="MuJoCo twin diverged at t = 6.4") as exc:
        loop.raise_failure(why)
    # MuJoCo does not reset the data (auto-reset off): the state is the diverged one.
    assert 6.4 < exc.value.time_s < 6.5 and abs(exc.value.state["qvel"][2]) > 1e5


def test_the_oracle_looked_at_only_when_due_gives_the_run_of_looking_every_step(monkeypatch):
    # Without next_update_s a monitor is updated at every step (the loop's
    # generic path, with the telemetry); the oracle's next_update_s must not
    # miss a step where its effectiveness changes.
    import twin.run

    class EveryStep:
        def __init__(self, oracle):
            self.oracle, self.k, self.classes, self.typicality = oracle, oracle.k, oracle.classes, oracle.typicality
            self.calls = 0

        def update(self, t, telemetry):
            self.calls += 1
            assert telemetry["voltage_V"].shape == (1, 6)
            return self.oracle.update(t, telemetry)

    made = []
    real = twin.run.make_monitor

    def every_step(*a):
        made.append(EveryStep(real(*a)))
        return made[-1]

    sc = CASES["oracle_ramp"]
    due = run_scenario(sc)
    monkeypatch.setattr(twin.run, "make_monitor", every_step)
    each = run_scenario(sc)
    assert made[0].calls == len(each.time_s)
    for name in SERIES:
        np.testing.assert_array_equal(due.series[name], each.series[name], err_msg=name)
    assert [(e.time_s, e.kind, e.detail) for e in due.events] == [(e.time_s, e.kind, e.detail) for e in each.events]
    assert any(e.kind == "diagnosis" for e in due.events)


def batch_step_by_step(sc, n, end_station_m=None, abandon_error_m=None, **kw):
    """The reference of ``run_batch_errors``: its ends found step by step,
    over control() and advance()."""
    from twin.metrics import track_length, tracking_statistics
    from twin.run import ARRIVAL_RADIUS_M, SURFACED_DEPTH_M

    loop = ClosedLoop(sc, n=n, **kw)
    active, kept, errors, positions = np.ones(n, bool), [], [], []
    done_at, completed, abandoned = np.full(n, np.nan), np.zeros(n, bool), np.zeros(n, bool)
    while True:
        t = loop.time
        row, info, _ = loop.control()
        abs_e = np.abs(info.e)
        kept.append(active.copy())
        errors.append(info.e.copy())
        positions.append(row["eta"][:, :2].copy())
        ended = info.done & (sc.simulation.stop == "end_of_path") & ~loop.surfacing
        arrived = info.arrived
        if end_station_m is not None:
            ended |= (loop.stack.guidance.station >= end_station_m) & ~loop.surfacing
            arrived = ended & (abs_e <= ARRIVAL_RADIUS_M)
        if abandon_error_m is not None:
            lost = active & ~ended & (abs_e > abandon_error_m)
            abandoned |= lost
            ended = ended | lost
        finished = active & (ended | (loop.surfacing & (row["eta"][:, 2] <= SURFACED_DEPTH_M)))
        completed |= finished & arrived & ~loop.surfacing
        done_at[finished] = t
        active &= ~finished
        if not active.any() or t + loop.dt > sc.simulation.time_limit_s + 1e-9:
            break
        loop.advance()
    done_at[active] = loop.time
    if sc.simulation.stop == "time_limit":
        completed |= active & ~loop.surfacing
    mask = np.array(kept)
    return tracking_statistics(np.array(errors), mask) | {
        "path_length_m": track_length(np.array(positions), mask), "completed": completed & ~abandoned,
        "abandoned": abandoned, "surfaced": loop.surfacing.copy(), "sim_time_s": done_at}


@pytest.mark.parametrize("block", [8, 128])
def test_batch_runs_in_blocks_end_each_vehicle_where_a_step_by_step_loop_does(monkeypatch, block):
    # Four vehicles that end differently — two surface (both vertical
    # thrusters lost), one is abandoned off the path, one reaches the end
    # station — in blocks of 8 steps (ends inside and across blocks) and of
    # 128, against the loop over single steps: the same figures, bit for bit.
    import twin.run
    from twin.run import run_batch_errors

    monkeypatch.setattr(twin.run, "BATCH_BLOCK", block)
    lost = CASES["surfacing"].faults
    sc = scenario([], diagnosis="oracle", time_limit_s=120.0,
                  simulation={"engine": "analytic", "physics_dt_s": 0.005, "control_dt_s": 0.1,
                              "time_limit_s": 120.0, "stop": "end_of_path"})
    healthy = sc.faults
    currents = BatchUniformCurrent(np.array([[0.0, 0.04, 0.0], [0.0, 0.04, 0.0], [0.02, 0.0, 0.0], [0.0, 0.5, 0.0]]))
    kw = dict(schedules=[lost, healthy, lost, healthy], current=currents, end_station_m=10.0, abandon_error_m=3.0)
    ours = run_batch_errors(sc, n=4, **kw)
    reference = batch_step_by_step(sc, 4, **kw)
    assert ours.keys() == reference.keys()
    for key in ours:
        np.testing.assert_array_equal(ours[key], reference[key], err_msg=key)
    assert ours["surfaced"].tolist() == [True, False, True, False]
    assert ours["completed"].tolist() == [False, True, False, False] and ours["abandoned"].tolist() == [False] * 3 + [True]
