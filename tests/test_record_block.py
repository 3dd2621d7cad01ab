"""Recorder.append_block: k steps in one call record what k ``append`` calls record.

A run's recorder calls (``log_scene``, ``append``, ``add_event``) are
captured from ``run_scenario`` and replayed into two recorders: one step per
``append``, and in blocks of random size (split at the events, so that each
event follows the same step) with another ``flush_every``. The two files are
compared row by row per entity: the chunks differ, the rows must not.
"""

from __future__ import annotations

import re
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from twin.errors import DataError
from twin.record import Recorder
from twin.result import Event

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "mjcf" / "scene.xml"
UUID = re.compile(r"[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}")


# ------------------------------------------------------------------ capture and replay
class Capture:
    """Stands in for a Recorder in ``run_scenario`` and keeps its calls, the arrays copied."""

    def __init__(self):
        self.ops = []

    def log_scene(self, *args, **kwargs):
        self.ops.append(("scene", args, kwargs))

    def add_event(self, event):
        self.ops.append(("event", event))

    def append(self, t, row):
        self.ops.append(("step", float(t), {k: np.array(v, dtype=float) for k, v in row.items()}))

    def append_block(self, times, values):
        for j, t in enumerate(times):
            self.append(t, {k: v[j] for k, v in values.items()})


def replay(path, ops, flush_every):
    """The captured calls into a new recorder: ("step", t, row) by ``append``, ("block", times, rows) by
    ``append_block``."""
    with Recorder(path, model=SCENE, recording_id="replay", flush_every=flush_every) as rec:
        for op in ops:
            if op[0] == "scene":
                rec.log_scene(*op[1], **op[2])
            elif op[0] == "event":
                rec.add_event(op[1])
            elif op[0] == "step":
                rec.append(op[1], op[2])
            else:
                rec.append_block(op[1], op[2])
    return path


def blocks(ops, max_size, seed):
    """The ops with runs of steps (same keys, no event between) cut into blocks of random size 1..max_size."""
    rng = np.random.default_rng(seed)
    out, run = [], []

    def cut():
        while run:
            k = int(rng.integers(1, max_size + 1))
            part, run[:k] = run[:k], []
            out.append(("block", np.array([t for _, t, _ in part]),
                        {key: np.stack([row[key] for _, _, row in part]) for key in part[0][2]}))

    for op in ops:
        if op[0] == "step" and (not run or run[0][2].keys() == op[2].keys()):
            run.append(op)
            continue
        cut()
        if op[0] == "step":
            run.append(op)
        else:
            out.append(op)
    cut()
    return out


# ------------------------------------------------------------------ reading
def plain(column):
    if pa.types.is_timestamp(column.type) or pa.types.is_duration(column.type):
        column = column.cast(pa.int64())  # ns, exact
    return column.to_pylist()


def rows_by_entity(path):
    """Every row of every data chunk, by (entity, static), in a canonical order: independent of
    how the rows are cut into chunks. Left out: RowId (a time-based id) and ``/__properties``
    (the wall-clock start time)."""
    out = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path == "/__properties":
            continue
        batch = chunk.to_record_batch()
        names = sorted(n for n in batch.schema.names if n != "rerun.controls.RowId")
        cols = {n: plain(batch.column(n)) for n in names}
        for i in range(batch.num_rows):
            out[(chunk.entity_path, chunk.is_static)].append(tuple((n, cols[n][i]) for n in names))
    return {k: sorted(v, key=repr) for k, v in out.items()}


def blueprint_rows(path):
    """The blueprint store's rows with Rerun's random view/container ids and its log times left out."""
    (store,) = RrdReader(path).blueprints()
    out = []
    for chunk in RrdReader(path).stream(store=store).to_chunks():
        batch = chunk.to_record_batch()
        names = sorted(n for n in batch.schema.names if n not in ("rerun.controls.RowId", "log_time", "blueprint"))
        cols = {n: plain(batch.column(n)) for n in names}
        for i in range(batch.num_rows):
            row = [(n, cols[n][i]) for n in names if n != "ViewportBlueprint:root_container"]
            out.append(UUID.sub("<id>", repr((chunk.entity_path, chunk.is_static, row))))
    return sorted(out)


# ------------------------------------------------------------------ a real run, both ways
@pytest.fixture(scope="module")
def run_ops():
    from twin.run import run_scenario
    from twin.scenario import load_scenario

    cap = Capture()
    # 200 s of the obstacles scenario: an entwined F5 from 30 s, diagnosed at 31.3 s (events, a class change).
    run_scenario(load_scenario("obstacles"), recorder=cap, time_limit_s=200)
    assert sum(op[0] == "event" for op in cap.ops) >= 3 and sum(op[0] == "step" for op in cap.ops) > 1900
    return cap.ops


def test_blocks_record_what_steps_record(run_ops, tmp_path):
    steps = rows_by_entity(replay(tmp_path / "steps.rrd", run_ops, 2000))
    ops = blocks(run_ops, max_size=300, seed=1)
    assert max(len(op[1]) for op in ops if op[0] == "block") > 97  # blocks larger than the buffer below
    path = replay(tmp_path / "blocks.rrd", ops, 97)
    got = rows_by_entity(path)
    assert got.keys() == steps.keys()
    for key in steps:
        assert got[key] == steps[key], key
    assert blueprint_rows(path) == blueprint_rows(tmp_path / "steps.rrd")
    # The comparison is sharp: it sees one event filed a step early, and one value changed.
    first = next(i for i, op in enumerate(ops) if op[0] == "event")
    early = ops[:first - 1] + [ops[first], ops[first - 1]] + ops[first + 1:]
    assert rows_by_entity(replay(tmp_path / "early.rrd", early, 97)) != steps
    j = next(i for i, op in enumerate(ops) if op[0] == "block" and len(op[1]) > 3)
    changed = {k: v.copy() for k, v in ops[j][2].items()}
    changed["voltage_V"][2, 1] += 1e-9
    ops[j] = ("block", ops[j][1], changed)
    assert rows_by_entity(replay(tmp_path / "changed.rrd", ops, 97)) != steps


def test_a_block_larger_than_the_buffer_spans_flushes(tmp_path):
    n = 50
    t = np.arange(n) * 0.1
    eta = np.column_stack([0.1 * np.arange(n), np.zeros(n), np.full(n, 2.0), np.zeros((n, 3))])
    volts = 12.0 + 0.01 * np.arange(n)[:, None] + np.arange(6)
    with Recorder(tmp_path / "b.rrd", model=SCENE, recording_id="b", flush_every=7) as rec:
        flushes = []
        flush = rec.flush
        rec.flush = lambda: (flushes.append(rec.steps), flush())
        rec.append_block(t, {"eta": eta, "voltage_V": volts})
        assert flushes == [7, 14, 21, 28, 35, 42, 49] and rec.steps == n
    rows = rows_by_entity(tmp_path / "b.rrd")[("/telemetry/voltage_V", False)]
    got = sorted((dict(r)["step"], dict(r)["Scalars:scalars"]) for r in rows)
    assert [s for s, _ in got] == list(range(n))
    np.testing.assert_array_equal([v for _, v in got], volts)
    trail = sorted((dict(r)["step"], dict(r)["LineStrips3D:strips"]) for r in
                   rows_by_entity(tmp_path / "b.rrd")[("/world/trail", False)])
    starts = np.array([s[0][0] for _, s in trail])
    np.testing.assert_allclose(starts[1:, 0], eta[:-1, 0], atol=1e-6)  # continuous across the flushes


def test_the_data_does_not_depend_on_the_flush_boundaries(tmp_path):
    """Keys that start late or miss a few steps: the thruster marks and the diagnosis texts
    come out the same whatever the flushes are."""
    n = 200
    rng = np.random.default_rng(3)
    ops = [("scene", ([[0.0, 0.0], [20.0, 5.0]], [(10.0, 2.0, 1.0)], 2.0), {})]
    for i in range(n):
        row = {"eta": np.array([0.1 * i, 0.0, 2.0, 0.0, 0.0, 0.01 * i]), "current_mps": np.array([0.02, 0.01, 0.0]),
               "thrust_N": rng.normal(5, 1, 6)}
        if i >= 60:  # the monitor starts late ...
            row["diagnosis_class"] = np.where(np.arange(6) == 4, 3.0 if i >= 120 else 0.0, 0.0)
            if not 100 <= i < 110:  # ... and its typicality misses a few steps
                row["typicality"] = rng.uniform(0, 1, 6)
        ops.append(("step", 0.1 * i, row))
        if i == 130:
            ops.append(("event", Event(13.0, "fault_onset", "F5", "entwined")))
    want = rows_by_entity(replay(tmp_path / "fine.rrd", ops, 8))
    assert rows_by_entity(replay(tmp_path / "coarse.rrd", ops, 1000)) == want
    assert rows_by_entity(replay(tmp_path / "blocks.rrd", blocks(ops, 40, seed=2), 1000)) == want
    marks = want[("/world/auv/mjcf/thrusters", False)]
    assert sorted(dict(r)["step"] for r in marks) == [0, 120]  # normal from the first step, then the change
    (text,) = [dict(r)["TextLog:text"][0] for r in want[("/events/diagnosis", False)]]
    assert text.startswith("diagnosis F5: ") and "typicality" in text


# ------------------------------------------------------------------ live following
def test_a_block_flushes_when_the_interval_has_passed(tmp_path):
    t = np.arange(10) * 0.1
    values = {"eta": np.zeros((10, 6))}
    with Recorder(tmp_path / "i.rrd", model=SCENE, recording_id="i", flush_interval_s=0.5) as rec:
        flushes = []
        flush = rec.flush
        rec.flush = lambda: (flushes.append(rec.steps), flush())
        rec.flush()
        flushes.clear()
        rec.append_block(t, values)
        assert flushes == []  # within the interval: buffered
        time.sleep(0.55)
        rec.append_block(t + 1.0, values)
        assert flushes == [20]  # the interval passed: flushed after the block
        rec.append_block(t + 2.0, values)
        assert flushes == [20]


# ------------------------------------------------------------------ bad input
def test_a_bad_block_leaves_nothing_behind(tmp_path):
    path = tmp_path / "bad.rrd"
    t = np.arange(4) * 0.1
    good = {"eta": np.zeros((4, 6)), "voltage_V": np.ones((4, 6))}
    bad = [
        (t.reshape(2, 2), good, r"times has shape \(2, 2\); expected \(k,\)"),
        (t[::-1], good, r"times must be finite and non-decreasing"),
        (np.array([0.0, np.nan, 0.2, 0.3]), good, r"times must be finite and non-decreasing"),
        (["a", "b", "c", "d"], good, r"times \(list\) must be numbers"),
        (t, {"eta": np.zeros((3, 6))}, r"values\['eta'\] has shape \(3, 6\); expected 4 rows"),
        (t, {"eta": np.zeros(6)}, r"values\['eta'\] has shape \(6,\); expected 4 rows"),
        (t, {"voltage_V": np.zeros((4, 5))}, r"values\['voltage_V'\] has shape \(4, 5\); expected \(4, 6\)"),
        (t, {"eta": np.zeros((4, 6)), "mode": [["auto"]] * 4}, r"values\['mode'\] \(list\) is not a numeric array"),
        # a new key's shape is not fixed by a rejected block
        (t, {"battery": np.zeros((4, 2)), "voltage_V": np.zeros((4, 5))}, r"values\['voltage_V'\]"),
    ]
    with Recorder(path, model=SCENE, recording_id="bad", flush_every=3) as rec:
        for times, values, message in bad:
            with pytest.raises(DataError, match=message) as err:
                rec.append_block(times, values)
            assert "\n" not in str(err.value)
            assert rec.steps == 0
        rec.append_block(t, {**good, "battery": np.zeros((4, 3))})  # battery's first accepted shape
        with pytest.raises(DataError, match=r"values\['eta'\] has rows of shape \(3,\); it had \(6,\) before"):
            rec.append_block(t + 1, {"voltage_V": np.ones((4, 6)), "eta": np.zeros((4, 3))})
        with pytest.raises(DataError, match=r"times must be finite and non-decreasing, from the previous step \(0.3"):
            rec.append_block(t, good)
        rec.append_block(t[:0], {"eta": np.zeros((0, 6))})  # an empty block is nothing
        rec.append_block(t + 1, {"eta": np.ones((4, 6))})
    rows = rows_by_entity(path)
    assert sorted(dict(r)["step"] for r in rows[("/telemetry/voltage_V", False)]) == [0, 1, 2, 3]
    assert sorted(dict(r)["step"] for r in rows[("/world/auv", False)]) == list(range(8))
    assert sorted(dict(r)["step"] for r in rows[("/series/battery", False)]) == [0, 1, 2, 3]
    with pytest.raises(DataError, match=r"Recorder.append_block: recording .* is closed"):
        rec.append_block(t + 2, good)


def test_a_rejected_step_does_not_fix_a_new_keys_shape(tmp_path):
    with Recorder(tmp_path / "s.rrd", model=SCENE, recording_id="s") as rec:
        with pytest.raises(DataError, match=r"values\['voltage_V'\] has shape \(5,\)"):
            rec.append(0.0, {"battery": np.zeros(2), "voltage_V": np.zeros(5)})
        rec.append(0.0, {"battery": np.zeros(3)})  # the rejected step's (2,) is not its shape
        with pytest.raises(DataError, match=r"values\['battery'\] has shape \(2,\); it had \(3,\) before"):
            rec.append(0.1, {"battery": np.zeros(2)})


def test_a_step_with_the_keys_of_the_step_before_keeps_appends_rules(tmp_path):
    """The same keys as the step before take a shorter path: it must reject what append rejects
    and leave nothing of a rejected step behind."""
    path = tmp_path / "same.rrd"
    bad = [
        ({"eta": np.ones(1), "fuzzy_output": 0.5}, r"values\['eta'\] has shape \(1,\); it had \(6,\) before"),  # broadcasts
        ({"eta": np.full(6, 7.0), "fuzzy_output": np.array([0.5])}, r"values\['fuzzy_output'\] has shape \(1,\); it had"),
        ({"eta": np.full(6, 7.0), "fuzzy_output": "x"}, r"values\['fuzzy_output'\] = 'x' is not numeric"),
        ({"eta": np.full(6, 7.0), "fuzzy_output": np.array("x")}, r"values\['fuzzy_output'\] = .* is not numeric"),
        ({"eta": np.array(list("abcdef")), "fuzzy_output": 0.5}, r"values\['eta'\] = .* is not numeric"),
    ]
    with Recorder(path, model=SCENE, recording_id="same") as rec:
        k = 0
        for values, message in bad:
            for _ in range(2):  # the second one goes the short way, and so does the bad one after it
                rec.append(0.1 * k, {"eta": np.full(6, float(k)), "fuzzy_output": np.float64(k)})
                k += 1
            with pytest.raises(DataError, match=message):
                rec.append(0.1 * k, values)
            rec.append(0.1 * k, {"fuzzy_output": -1.0})  # the rejected step's eta, written first, must not show
            k += 1
    rows = rows_by_entity(path)
    fuzzy = sorted((dict(r)["step"], dict(r)["Scalars:scalars"][0]) for r in rows[("/control/fuzzy_output", False)])
    assert fuzzy == [(j, -1.0 if j % 3 == 2 else float(j)) for j in range(k)]
    euler = sorted(dict(r)["step"] for r in rows[("/state/euler_rad", False)])
    assert euler == [j for j in range(k) if j % 3 != 2]
