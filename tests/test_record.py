"""Recorder: write a synthetic run, read it back with RrdReader, compare with the input.

The synthetic run (1200 steps at 10 Hz) moves the vehicle along a sine with
heading along the path and small roll/pitch, with known telemetry, a
diagnosed fault on F3 from step 600 and a fault event. Expected values are
built from the input and from MuJoCo's own kinematics, never from the
recorder's code.
"""

from __future__ import annotations

import shutil
import subprocess
from collections import defaultdict
from pathlib import Path

import mujoco
import numpy as np
import pytest
import rerun as rr
from rerun.chunk import RrdReader

from twin.errors import DataError, ModelError, ParameterError
from twin.faults import FAULT_KINDS, THRUSTER_NAMES
from twin.frames import mujoco_qpos_from_eta, mujoco_to_ned, rotation_matrix
from twin.paths import Obstacle
from twin.record import Recorder
from twin.record.events import event_level
from twin.record.series import diagnosis_changes
from twin.result import Event

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "mjcf" / "scene.xml"
N = 1200
DT = 0.1
FLUSH = 500  # 1200 steps → two full flushes and a partial one on close
FAULT_STEP = 600
F32 = 1e-5  # float32 storage of positions up to ~130 m: spacing 7.6e-6 m at 64–128 m

THRUSTER_KEYS = ("thrust_N", "command", "voltage_V", "current_A", "speed_rps", "diagnosis_class", "typicality")


def synthetic_run(n=N):
    t = np.arange(n) * DT
    x = 0.15 * t
    y = 8.0 * np.sin(x / 10.0)
    eta = np.column_stack(
        [x, y, 2.0 + 0.1 * np.sin(t), 0.05 * np.sin(0.3 * t), -0.04 * np.cos(0.2 * t), np.arctan(0.8 * np.cos(x / 10.0))]
    )
    k = np.arange(6)
    thrust = 10.0 * np.sin(0.05 * t[:, None] + k)
    diag = np.zeros((n, 6))
    diag[FAULT_STEP:, 2] = FAULT_KINDS.index("entwined")
    series = {
        "eta": eta,
        "nu": np.column_stack([np.full(n, 0.15), 0.01 * np.cos(t), np.zeros(n), np.zeros((n, 3))]),
        "current_mps": np.column_stack([0.05 * np.cos(0.01 * t), 0.03 * np.ones(n), np.zeros(n)]),
        "tau": np.column_stack([np.sin(t + j) for j in range(6)]),
        "command": thrust / 40.0,
        "thrust_N": thrust,
        "voltage_V": 12.5 + 0.01 * np.cos(t[:, None] + k),
        "current_A": 0.35 + 0.01 * np.sin(t[:, None] * 0.7 + k),
        "speed_rps": 17.0 + np.sin(t[:, None] * 0.1 + k),
        "cross_track_error_m": 0.3 * np.sin(0.02 * t),
        "heading_ref_rad": eta[:, 5] + 0.01,
        "fuzzy_output": 0.02 * np.cos(0.02 * t),
        "diagnosis_class": diag,
        "typicality": 0.8 + 0.1 * np.cos(t[:, None] + k),
        "battery_soc": 1.0 - t / 1000.0,  # not a standard series → series/battery_soc
    }
    return t, series


def record(path, t, series, events=(), flush_every=FLUSH, **kw):
    with Recorder(path, model=SCENE, recording_id="test-run", flush_every=flush_every, **kw) as rec:
        rec.log_scene(np.column_stack([t * 0.15, 8 * np.sin(t * 0.015), np.full(len(t), 2.0)]),
                      [(30.0, 5.0, 2.0), Obstacle(50.0, -3.0, 1.5)], 2.0)
        ev = list(events)
        for i, ti in enumerate(t):
            rec.append(ti, {k: v[i] for k, v in series.items()})
            while ev and ev[0].time_s <= ti:
                rec.add_event(ev.pop(0))
    return path


FAULT_EVENT = Event(time_s=FAULT_STEP * DT, kind="fault_onset", thruster="F3", detail="entwined, severity 0.8")
INFO_EVENT = Event(time_s=100 * DT, kind="reallocation", thruster=None, detail="allocation without F3")
SURFACED = Event(time_s=1100 * DT, kind="surfaced", thruster=None, detail="at the surface")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    t, series = synthetic_run()
    path = record(tmp_path_factory.mktemp("rec") / "run.rrd", t, series, [INFO_EVENT, FAULT_EVENT, SURFACED])
    return path, t, series


# ------------------------------------------------------------------ reading
def temporal(path, entity):
    """Temporal rows of one entity, all chunks, sorted by step: {column: list}."""
    rows = defaultdict(list)
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=False).to_chunks():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name != "rerun.controls.RowId":
                rows[name].extend(batch.column(name).to_pylist())
    order = np.argsort(rows["step"], kind="stable")
    return {k: [v[i] for i in order] for k, v in rows.items()}


def static(path, entity):
    """Static components of one entity: {column: value list of the (only) row}."""
    out = {}
    for chunk in RrdReader(path).stream().filter(content=entity, is_static=True).to_chunks():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        for name in batch.schema.names:
            if name != "rerun.controls.RowId":
                out[name] = batch.column(name).to_pylist()[-1]
    return out


def quat_rotate(q_xyzw, v):
    """Rotate v by unit quaternion [x y z w] (Rodrigues form), independent of twin.frames."""
    q = np.asarray(q_xyzw, dtype=float)
    u, w = q[..., :3], q[..., 3:]
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


# ------------------------------------------------------------------ content
def test_entities_present(run):
    path, _, _ = run
    (entry,) = RrdReader(path).recordings()
    assert entry.application_id == "twin" and entry.recording_id == "test-run"
    entities = {c.entity_path for c in RrdReader(path).stream().to_chunks()}
    expected = {
        "/world", "/world/auv", "/world/auv/mjcf", "/world/auv/mjcf/frame", "/world/auv/mjcf/electronics",
        "/world/auv/mjcf/F3_duct", "/world/auv/mjcf/thrusters", "/world/auv/mjcf/thrust",
        "/world/trail", "/world/auv/current", "/world/path", "/world/obstacles",
        "/state/euler_rad", "/state/nu", "/state/current_mps",
        "/telemetry/voltage_V", "/telemetry/current_A", "/telemetry/speed_rps",
        "/thrust/thrust_N", "/thrust/command", "/control/tau", "/control/heading_ref_rad",
        "/control/fuzzy_output", "/error/cross_track_error_m", "/diagnosis/class",
        "/diagnosis/typicality", "/series/battery_soc", "/events", "/events/diagnosis",
    }
    assert expected <= entities, sorted(expected - entities)
    assert len(RrdReader(path).blueprints()) == 1


def test_row_counts_and_timelines(run):
    path, t, _ = run
    for entity in ("/world/auv", "/world/trail", "/world/auv/current", "/world/auv/mjcf/thrust",
                   "/telemetry/voltage_V", "/error/cross_track_error_m", "/series/battery_soc"):
        rows = temporal(path, entity)
        assert len(rows["step"]) == N, entity
        np.testing.assert_array_equal(rows["step"], np.arange(N))
        # durations are stored as integer nanoseconds
        got = np.array([d.total_seconds() if hasattr(d, "total_seconds") else d for d in rows["sim_time"]], float)
        np.testing.assert_allclose(got, t, atol=1e-6)
        assert "log_time" not in rows and "log_tick" not in rows


def test_scalars_are_exact(run):
    path, _, series = run
    for entity, key in (("/telemetry/voltage_V", "voltage_V"), ("/telemetry/current_A", "current_A"),
                        ("/telemetry/speed_rps", "speed_rps"), ("/thrust/thrust_N", "thrust_N"),
                        ("/control/tau", "tau"), ("/diagnosis/typicality", "typicality"),
                        ("/diagnosis/class", "diagnosis_class"), ("/state/nu", "nu")):
        got = np.array(temporal(path, entity)["Scalars:scalars"])
        np.testing.assert_array_equal(got, series[key])  # scalars are float64: bit-exact
    e = np.array(temporal(path, "/error/cross_track_error_m")["Scalars:scalars"])
    np.testing.assert_array_equal(e[:, 0], series["cross_track_error_m"])
    euler = np.array(temporal(path, "/state/euler_rad")["Scalars:scalars"])
    np.testing.assert_array_equal(euler, series["eta"][:, 3:])
    soc = np.array(temporal(path, "/series/battery_soc")["Scalars:scalars"])
    np.testing.assert_array_equal(soc[:, 0], series["battery_soc"])
    assert static(path, "/telemetry/voltage_V")["SeriesLines:names"] == list(THRUSTER_NAMES)


def test_pose_matches_eta(run):
    path, _, series = run
    eta = series["eta"]
    rows = temporal(path, "/world/auv")
    trans = np.array(rows["Transform3D:translation"])[:, 0]
    quat = np.array(rows["Transform3D:quaternion"])[:, 0]
    np.testing.assert_allclose(trans, eta[:, :3], atol=F32)
    # The stored attitude must rotate body FRD vectors like J1(φ, θ, ψ) (Fossen Eq. 2.18).
    R = rotation_matrix(eta[:, 3], eta[:, 4], eta[:, 5])
    for axis in np.eye(3):
        np.testing.assert_allclose(quat_rotate(quat, axis), R @ axis, atol=1e-6)  # float32 unit quaternion


def test_world_is_ned_and_geometry_matches_mujoco_kinematics(run):
    """A geom/site point chained through the recorded transforms lands where MuJoCo puts it (in NED)."""
    path, _, series = run
    assert static(path, "/world")["ViewCoordinates:xyz"] == [[3, 6, 2]]  # X right, Y back, Z down: z-down world
    flip = static(path, "/world/auv/mjcf")["Transform3D:quaternion"][0]
    model = mujoco.MjModel.from_xml_path(str(SCENE))
    data = mujoco.MjData(model)
    eta = series["eta"][777]
    data.qpos[:7] = mujoco_qpos_from_eta(eta)
    mujoco.mj_forward(model, data)
    pose = temporal(path, "/world/auv")
    q_body = np.array(pose["Transform3D:quaternion"][777][0])
    p_body = np.array(pose["Transform3D:translation"][777][0])

    def to_world(p_local):
        return quat_rotate(q_body, quat_rotate(flip, p_local)) + p_body

    for name in ("frame", "electronics", "F4_duct"):
        geom = static(path, f"/world/auv/mjcf/{name}")
        got = to_world(np.array(geom["Transform3D:translation"][0]))
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
        np.testing.assert_allclose(got, mujoco_to_ned(data.geom_xpos[gid]), atol=F32)
    sites = np.array(static(path, "/world/auv/mjcf/thrusters")["Points3D:positions"])
    for i, name in enumerate(THRUSTER_NAMES):
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        np.testing.assert_allclose(to_world(sites[i]), mujoco_to_ned(data.site_xpos[sid]), atol=F32)
    box = static(path, "/world/auv/mjcf/frame")
    np.testing.assert_allclose(box["Boxes3D:half_sizes"][0], [0.2285, 0.169, 0.127], atol=1e-7)
    cyl = static(path, "/world/auv/mjcf/electronics")
    np.testing.assert_allclose([cyl["Cylinders3D:lengths"][0], cyl["Cylinders3D:radii"][0]], [0.30, 0.05], atol=1e-7)


def test_thrust_arrows_follow_site_axes_and_turn_red_on_fault(run):
    path, _, series = run
    model = mujoco.MjModel.from_xml_path(str(SCENE))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)  # qpos0: body frame = world frame, so site_xmat is the FLU axis
    axes = np.array([data.site_xmat[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, n)].reshape(3, 3)[:, 0]
                     for n in THRUSTER_NAMES])
    rows = temporal(path, "/world/auv/mjcf/thrust")
    vectors = np.array(rows["Arrows3D:vectors"])  # (N, 6, 3)
    np.testing.assert_allclose(vectors, series["thrust_N"][:, :, None] * axes[None] * 0.01, atol=1e-6)
    colors = np.array(rows["Arrows3D:colors"], dtype=np.uint64)
    red = 0xE61E1EFF
    assert not np.any(colors[:FAULT_STEP] == red)
    assert np.all(colors[FAULT_STEP:, 2] == red) and not np.any(colors[FAULT_STEP:, [0, 1, 3, 4, 5]] == red)
    origins = static(path, "/world/auv/mjcf/thrust")["Arrows3D:origins"]
    np.testing.assert_allclose(origins, [model.site_pos[i] for i in range(6)], atol=1e-7)


def test_trail_segments_and_current_arrow(run):
    path, _, series = run
    p = series["eta"][:, :3]
    strips = np.array([s[0] for s in temporal(path, "/world/trail")["LineStrips3D:strips"]])  # (N, 2, 3)
    np.testing.assert_allclose(strips[1:, 0], p[:-1], atol=F32)  # continuous across flush boundaries too
    np.testing.assert_allclose(strips[:, 1], p, atol=F32)
    # The current arrow lives in the body frame: turned by the recorded vehicle attitude it
    # must point along the NED current.
    q = np.array(temporal(path, "/world/auv")["Transform3D:quaternion"])[:, 0]
    v_body = np.array(temporal(path, "/world/auv/current")["Arrows3D:vectors"])[:, 0]
    np.testing.assert_allclose(quat_rotate(q, v_body), series["current_mps"] * 10.0, atol=1e-6)
    assert static(path, "/world/auv/current")["Arrows3D:origins"] == [pytest.approx([0.0, 0.0, -0.4])]


def test_events_and_diagnosis_text(run):
    path, _, _ = run
    ev = temporal(path, "/events")
    assert [x[0] for x in ev["TextLog:text"]] == [
        "reallocation: allocation without F3",
        "fault_onset F3: entwined, severity 0.8",
        "surfaced: at the surface",
    ]
    assert [x[0] for x in ev["TextLog:level"]] == ["INFO", "WARN", "WARN"]
    assert ev["step"] == [100, FAULT_STEP, 1100]  # the step appended when the event arrived
    diag = temporal(path, "/events/diagnosis")
    assert diag["step"] == [FAULT_STEP]
    text = diag["TextLog:text"][0][0]
    assert text.startswith("diagnosis F3: entwined (typicality ") and diag["TextLog:level"][0] == ["WARN"]
    # None of these events carries structured fields: the table has no columns for them.
    assert not {"fault_kind", "severity", "effectiveness"} & set(ev)


def test_structured_event_fields_are_columns(tmp_path):
    t, series = synthetic_run(30)
    events = [
        Event(0.5, "fault_onset", "F3", "entwined, severity 0.8", fault_kind="entwined", severity=0.8),
        Event(1.0, "reallocation", None, "allocation without F3"),
        Event(2.0, "diagnosis", "F3", "entwined", fault_kind="entwined", severity=0.7, effectiveness=0.45),
    ]
    ev = temporal(record(tmp_path / "ev.rrd", t, series, events), "/events")
    assert [x[0] for x in ev["TextLog:text"]][1] == "reallocation: allocation without F3"
    assert [x[0] for x in ev["fault_kind"]] == ["entwined", None, "entwined"]
    assert [x[0] for x in ev["severity"]] == [0.8, None, 0.7]
    assert [x[0] for x in ev["effectiveness"]] == [None, None, 0.45]


def test_scene_is_static(run):
    path, t, _ = run
    strip = np.array(static(path, "/world/path")["LineStrips3D:strips"][0])
    np.testing.assert_allclose(strip[:, 0], t * 0.15, atol=F32)
    obs = static(path, "/world/obstacles")
    np.testing.assert_allclose(obs["Cylinders3D:centers"], [[30.0, 5.0, 2.0], [50.0, -3.0, 2.0]], atol=1e-6)
    np.testing.assert_allclose(obs["Cylinders3D:radii"], [2.0, 1.5])


@pytest.mark.skipif(shutil.which("rerun") is None, reason="rerun CLI not on PATH")
def test_rrd_verify(run):
    path, _, _ = run
    proc = subprocess.run(["rerun", "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr


# ------------------------------------------------------------- determinism
def contents(path):
    """Every data chunk's columns except RowId, by (entity, static), in a canonical order.

    Left out on purpose: the RowId column (a time-based TUID), the
    ``/__properties`` chunk (holds the wall-clock start time) and the
    blueprint store (Rerun names its views and containers with uuid4).
    """
    out = defaultdict(list)
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path == "/__properties":
            continue
        batch = chunk.to_record_batch()
        cols = {n: batch.column(n).to_pylist() for n in sorted(batch.schema.names) if n != "rerun.controls.RowId"}
        out[(chunk.entity_path, chunk.is_static)].append(cols)
    return {k: sorted(v, key=repr) for k, v in out.items()}


def test_same_input_same_data(tmp_path):
    """Bytes differ between two recordings of the same input (RowIds, start time, blueprint
    uuids); the data does not."""
    t, series = synthetic_run(300)
    paths = [record(tmp_path / f"{name}.rrd", t, series, [FAULT_EVENT], flush_every=128) for name in "ab"]
    a, b = (contents(p) for p in paths)
    assert a == b
    series["voltage_V"] = series["voltage_V"].copy()
    series["voltage_V"][17, 3] += 1e-9  # the comparison is sharp enough to see one changed value
    paths.append(record(tmp_path / "c.rrd", t, series, [FAULT_EVENT], flush_every=128))
    assert contents(paths[2]) != a
    if shutil.which("rerun"):  # Rerun's own comparison agrees
        def compare(x, y):
            return subprocess.run(["rerun", "rrd", "compare", str(x), str(y)], capture_output=True, timeout=60).returncode

        assert compare(paths[0], paths[1]) == 0
        # `rrd compare` has a float tolerance (it calls 1e-9 V insignificant): change 1 V for it.
        series["voltage_V"][17, 3] += 1.0
        assert compare(paths[0], record(tmp_path / "d.rrd", t, series, [FAULT_EVENT], flush_every=128)) != 0


def test_exception_inside_block_leaves_valid_file(tmp_path):
    t, series = synthetic_run(700)
    path = tmp_path / "interrupted.rrd"
    with pytest.raises(KeyboardInterrupt):
        with Recorder(path, model=SCENE, recording_id="interrupted", flush_every=FLUSH) as rec:
            for i, ti in enumerate(t):
                rec.append(ti, {"eta": series["eta"][i], "voltage_V": series["voltage_V"][i]})
                if i == 649:  # 500 flushed, 150 still buffered when the interrupt arrives
                    raise KeyboardInterrupt
    rows = temporal(path, "/telemetry/voltage_V")
    assert rows["step"] == list(range(650))
    np.testing.assert_array_equal(np.array(rows["Scalars:scalars"]), series["voltage_V"][:650])
    if shutil.which("rerun"):
        proc = subprocess.run(["rerun", "rrd", "verify", str(path)], capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr


def test_missing_series_are_not_logged(tmp_path):
    t, series = synthetic_run(50)
    path = tmp_path / "pose_only.rrd"
    with Recorder(path, model=SCENE, recording_id="pose-only") as rec:
        for i, ti in enumerate(t):
            values = {"eta": series["eta"][i]}
            if i % 2 == 0:
                values["cross_track_error_m"] = series["cross_track_error_m"][i]
            rec.append(ti, values)
    temporal_entities = {c.entity_path for c in RrdReader(path).stream().to_chunks() if not c.is_static}
    # The thruster sites get their normal marks at the first step even without a diagnosis.
    assert temporal_entities == {
        "/world/auv", "/world/trail", "/state/euler_rad", "/error/cross_track_error_m", "/world/auv/mjcf/thrusters"
    }
    assert temporal(path, "/error/cross_track_error_m")["step"] == list(range(0, 50, 2))


# ------------------------------------------------------ pure parts, alone
def test_diagnosis_changes_carry_across_calls():
    names = ("A", "B")
    cls = np.array([[0, 0], [0, 1], [0, 1]], float)
    steps, times = np.arange(3), np.arange(3) * DT
    first, last = diagnosis_changes(cls, None, None, names, times, steps)
    assert first.entity == "events/diagnosis" and last.tolist() == [0, 1]
    # the next batch starts from the carried row: no change at its first row, one at its second
    again, last = diagnosis_changes(np.array([[0, 1], [2, 1]], float), None, last, names, times[:2] + 0.3, steps[:2] + 3)
    assert again is not None and last.tolist() == [2, 1]
    none, _ = diagnosis_changes(np.array([[2, 1]], float), None, last, names, times[:1], steps[:1])
    assert none is None


def test_event_levels():
    assert [event_level(k) for k in ("divergence", "error", "fault_onset", "diagnosis", "surfaced", "completed")] == [
        rr.TextLogLevel.ERROR, rr.TextLogLevel.ERROR, rr.TextLogLevel.WARN, rr.TextLogLevel.WARN,
        rr.TextLogLevel.WARN, rr.TextLogLevel.INFO,
    ]


def test_rejected_scene_logs_nothing(tmp_path):
    path = tmp_path / "scene.rrd"
    with Recorder(path, model=SCENE, recording_id="scene") as rec:
        with pytest.raises(DataError, match=r"log_scene obstacles must be finite"):
            rec.log_scene(np.zeros((5, 3)), [(1.0, 2.0, -1.0)])
    entities = {c.entity_path for c in RrdReader(path).stream().to_chunks()}
    assert "/world/path" not in entities and "/world/obstacles" not in entities


# ------------------------------------------------------------ other geoms
FIXTURE = """
<mujoco>
  <asset><mesh name="tet" vertex="0 0 0  1 0 0  0 1 0  0 0 1"/></asset>
  <worldbody>
    <geom name="floor" type="plane" size="1 1 0.1"/>
    <body name="sub" pos="0 0 1">
      <freejoint/>
      <geom name="ball" type="sphere" size="0.1" pos="0.1 0 0"/>
      <geom name="egg" type="ellipsoid" size="0.1 0.2 0.3"/>
      <geom name="pill" type="capsule" size="0.05 0.2" euler="0 1.5707963 0"/>
      <geom name="tet" type="mesh" mesh="tet"/>
      <geom name="hidden" type="box" size="1 1 1" group="3"/>
      <body name="arm" pos="0.3 0 0" euler="0 0 1.5707963">
        <geom name="paddle" type="box" size="0.1 0.02 0.05" pos="0.1 0 0"/>
        <site name="T1" pos="0.2 0 0"/>
      </body>
      <site name="T0" pos="-0.2 0 0" euler="0 0 3.14159265"/>
    </body>
  </worldbody>
</mujoco>
"""


def test_every_geom_type_and_child_bodies(tmp_path):
    model = mujoco.MjModel.from_xml_string(FIXTURE)
    path = tmp_path / "geoms.rrd"
    with Recorder(path, model=model, recording_id="geoms", thruster_names=("T0", "T1")) as rec:
        rec.append(0.0, {"eta": np.zeros(6), "thrust_N": np.array([1.0, 2.0])})
    entities = {c.entity_path for c in RrdReader(path).stream().to_chunks()}
    base = "/world/sub/mjcf"
    assert {f"{base}/ball", f"{base}/egg", f"{base}/pill", f"{base}/tet", f"{base}/arm", f"{base}/arm/paddle"} <= entities
    assert f"{base}/hidden" not in entities and not any("floor" in e for e in entities)
    np.testing.assert_allclose(static(path, f"{base}/ball")["Ellipsoids3D:half_sizes"], [[0.1] * 3], atol=1e-7)
    np.testing.assert_allclose(static(path, f"{base}/egg")["Ellipsoids3D:half_sizes"], [[0.1, 0.2, 0.3]], atol=1e-7)
    pill = static(path, f"{base}/pill")
    # Rerun's capsule spans z ∈ [0, length]: shifted by −half-length to be centred like MuJoCo's.
    assert pill["Capsules3D:lengths"] == pytest.approx([0.4]) and pill["Capsules3D:radii"] == pytest.approx([0.05])
    np.testing.assert_allclose(pill["Capsules3D:translations"], [[0, 0, -0.2]], atol=1e-7)
    tet = static(path, f"{base}/tet")
    assert len(tet["Mesh3D:vertex_positions"]) == 4 and len(tet["Mesh3D:triangle_indices"]) == 4
    # The sites' positions/axes in the vehicle frame agree with MuJoCo at qpos0 (body at (0,0,1), no rotation).
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    sites = np.array(static(path, f"{base}/thrusters")["Points3D:positions"])
    np.testing.assert_allclose(sites, data.site_xpos - [0, 0, 1], atol=1e-6)
    vec = np.array(temporal(path, f"{base}/thrust")["Arrows3D:vectors"][0])
    want = np.array([1.0, 2.0])[:, None] * data.site_xmat.reshape(2, 3, 3)[:, :, 0] * 0.01
    np.testing.assert_allclose(vec, want, atol=1e-7)


# -------------------------------------------------------------- bad input
def test_bad_input_messages(tmp_path):
    with pytest.raises(DataError, match=r"recording folder .*nope.* does not exist"):
        Recorder(tmp_path / "nope" / "a.rrd", model=SCENE, recording_id="x")
    with pytest.raises(ParameterError, match=r"flush_every=0 must be an integer ≥ 1"):
        Recorder(tmp_path / "a.rrd", model=SCENE, recording_id="x", flush_every=0)
    with pytest.raises(ModelError, match=r"no site 'F9'"):
        Recorder(tmp_path / "a.rrd", model=SCENE, recording_id="x", thruster_names=("F9",))
    no_free = mujoco.MjModel.from_xml_string("<mujoco><worldbody><body><geom size='1'/></body></worldbody></mujoco>")
    with pytest.raises(ModelError, match=r"no body with a <freejoint/>"):
        Recorder(tmp_path / "a.rrd", model=no_free, recording_id="x")
    with Recorder(tmp_path / "a.rrd", model=SCENE, recording_id="x") as rec:
        rec.append(0.0, {"eta": np.zeros(6)})
        with pytest.raises(DataError, match=r"values\['eta'\] has shape \(3,\); it had \(6,\) before"):
            rec.append(0.1, {"eta": np.zeros(3)})
        with pytest.raises(DataError, match=r"values\['voltage_V'\] has shape \(4,\); expected \(6,\)"):
            rec.append(0.1, {"eta": np.ones(6), "voltage_V": np.zeros(4)})
        rec.append(0.2, {"cross_track_error_m": 0.0})  # must not inherit the rejected step's eta
        with pytest.raises(DataError, match=r"time_s=-1.0 must be finite and not before the previous step"):
            rec.append(-1.0, {"eta": np.zeros(6)})
        with pytest.raises(DataError, match=r"append time_s \(str\) must be a number of simulated seconds"):
            rec.append("soon", {"eta": np.zeros(6)})
        with pytest.raises(DataError, match=r"values\['mode'\] = 'auto' is not numeric"):
            rec.append(0.2, {"mode": "auto"})
        with pytest.raises(DataError, match=r"values\['grid'\] = array\(\[\['a', 'b'\], \['c', 'd'\]\], dtype='<U1'\) is not numeric$"):
            rec.append(0.2, {"grid": np.array([["a", "b"], ["c", "d"]])})
        with pytest.raises(DataError, match=r"log_scene path_points has shape \(5,\)"):
            rec.log_scene(np.zeros(5))
        with pytest.raises(DataError, match=r"log_scene obstacles must be finite \(x, y, radius\) rows"):
            rec.log_scene(np.zeros((5, 3)), [(1.0, 2.0, 0.0)])
    with pytest.raises(DataError, match=r"Recorder.append: recording .*a.rrd' is closed"):
        rec.append(1.0, {"eta": np.zeros(6)})
    rec.close()  # idempotent
    # one valid eta step is in the file; the rejected steps left nothing behind
    assert temporal(tmp_path / "a.rrd", "/world/auv")["step"] == [0]
    assert temporal(tmp_path / "a.rrd", "/error/cross_track_error_m")["step"] == [1]


def test_the_recording_opens_on_simulated_time():
    from twin.record import blueprint

    bp = blueprint("world/auv")
    assert bp.time_panel.timeline == "sim_time"
    # ... at its latest step: the whole story of a file, the newest step of a stream.
    assert str(bp.time_panel.play_state).lower().endswith("following")


def test_the_time_series_span_the_whole_recording_and_the_scene_hides_thruster_labels():
    from twin.record import blueprint

    bp = blueprint("world/auv", np.array([[0.0, 0.0, 1.0], [100.0, 100.0, 3.0]]))
    series = bp.root_container.contents[1]
    error = series.contents[0]
    view_range = error.properties["TimeAxis"].view_range.as_arrow_array()
    for side in ("start", "end"):  # each boundary a union; its arm names the kind
        boundary = view_range.field(side)
        code = boundary.type_codes[0].as_py()
        assert boundary.type.field(list(boundary.type.type_codes).index(code)).name == "Infinite", side
    _, scene, follow = the_3d_views(bp)
    scene_contents = str(scene.contents)
    assert "- /world/auv/mjcf/thrusters" in scene_contents and "- /world/auv/mjcf/thrust" in scene_contents
    assert "mjcf/thrusters" not in str(follow.contents)  # the follow view shows the fault marks


# ------------------------------------------------------- opening on the story
def eye(view):
    e = view.properties["EyeControls3D"]
    out = {}
    for name in ("position", "look_target", "eye_up", "tracking_entity"):
        batch = getattr(e, name)
        out[name] = None if batch is None else batch.as_arrow_array().to_pylist()[0]
    return out


def the_3d_views(bp):
    left = bp.root_container.contents[0]
    row = left.contents[0]
    return row, row.contents[0], row.contents[1]


def test_the_scene_view_frames_the_whole_path_and_the_follow_view_sits_beside_it():
    from twin.record import blueprint

    bounds = np.array([[-10.0, 0.0, 1.0], [110.0, 100.0, 3.0]])
    row, scene, follow = the_3d_views(blueprint("world/auv", bounds, [5.0, 2.0, 2.0, 0.0, 0.0, np.pi / 2]))
    assert type(row).__name__ == "Horizontal"  # side by side, not tabs
    e = eye(scene)
    centre = bounds.mean(axis=0)
    np.testing.assert_allclose(e["look_target"], centre, atol=1e-4)
    offset = np.array(e["position"]) - centre
    half = np.linalg.norm(bounds[1] - bounds[0]) / 2
    # 2.8 half-diagonals away: every point of the bounds is inside a 21° half-angle cone.
    assert np.linalg.norm(offset) == pytest.approx(2.8 * half, rel=1e-5)
    assert offset[0] < 0 and offset[2] < 0 and offset[1] == pytest.approx(0, abs=1e-4)  # from the south, above
    corners = np.array([[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]])
    rays = corners - np.array(e["position"])
    cos = rays @ (-offset) / (np.linalg.norm(rays, axis=1) * np.linalg.norm(offset))
    assert np.all(cos >= np.cos(np.radians(21)))
    assert e["eye_up"] == [0.0, 0.0, -1.0]  # NED: up is −z
    assert "- /world/auv/current" in scene.contents
    f = eye(follow)
    assert f["tracking_entity"] == "/world/auv"
    np.testing.assert_allclose(f["look_target"], [5.0, 2.0, 2.0], atol=1e-5)
    # 2.5 m behind (heading east: to the west of it) and 1 m above the first pose
    np.testing.assert_allclose(f["position"], [5.0, -0.5, 1.0], atol=1e-5)
    assert "- /world/auv/marker" in follow.contents and "- /world/current" in follow.contents


def test_the_recorder_frames_its_blueprint_on_the_logged_scene(tmp_path):
    with Recorder(tmp_path / "b.rrd", model=SCENE, recording_id="b") as rec:
        rec.log_scene([[0.0, 0.0], [40.0, 30.0]], [(50.0, 10.0, 5.0)], 2.0)
        _, scene, _ = the_3d_views(rec.blueprint())
        np.testing.assert_allclose(eye(scene)["look_target"], [27.5, 15.0, 2.0], atol=1e-4)  # x 0–55, y 0–30
        # The follow view tracks an entity with bounds of its own: the pose entity has none.
        assert eye(the_3d_views(rec.blueprint())[2])["tracking_entity"] == "/world/auv/follow"
        rec.append(0.0, {"eta": np.array([1.0, 2.0, 2.0, 0.0, 0.0, 0.0])})
    assert len(RrdReader(tmp_path / "b.rrd").blueprints()) == 1


def test_trail_path_and_marker_keep_a_screen_width_at_any_zoom(run):
    path, _, _ = run
    # Negative radii are ui points in Rerun: a width on screen, not in metres.
    assert static(path, "/world/trail")["LineStrips3D:radii"][0] < 0
    assert static(path, "/world/path")["LineStrips3D:radii"][0] < 0
    marker = static(path, "/world/auv/marker")
    assert marker["Points3D:positions"] == [[0.0, 0.0, 0.0]] and marker["Points3D:radii"][0] < 0
    # What the follow view tracks: opposite corners of a box around the body origin, drawn at zero size.
    follow = np.array(static(path, "/world/auv/follow")["Points3D:positions"])
    np.testing.assert_allclose(follow.sum(axis=0), 0.0, atol=1e-7)
    assert np.all(np.abs(follow[0]) > 0.2) and static(path, "/world/auv/follow")["Points3D:radii"] == [0.0]


def test_the_faulty_thruster_is_marked_from_its_diagnosis_on(run):
    path, t, _ = run
    marks = temporal(path, "/world/auv/mjcf/thrusters")
    assert marks["step"] == [0, FAULT_STEP]  # the first step and the one change
    before, after = (np.array(marks["Points3D:colors"][i], dtype=np.uint32) for i in (0, 1))
    red, orange = 0xE61E1EFF, 0xFF8C00FF  # FAULT_COLOR, THRUST_COLOR as RGBA u32
    assert list(before) == [orange] * 6
    assert list(after) == [orange, orange, red, orange, orange, orange]
    assert marks["Points3D:labels"][1][2] == "F3 entwined" and marks["Points3D:labels"][1][0] == "F1"
    radii = marks["Points3D:radii"][1]
    assert radii[2] > 3 * radii[0]


def test_the_scene_current_arrow_is_sized_for_the_whole_path(run):
    path, t, series = run
    arrows = temporal(path, "/world/current")
    steps = np.array(arrows["step"])
    np.testing.assert_array_equal(steps, np.arange(0, N, 10))
    origins = np.array([o[0] for o in arrows["Arrows3D:origins"]])
    np.testing.assert_allclose(origins, series["eta"][steps, :3], atol=F32)
    # The scene of `record`: the path, and the obstacles (30, 5, r 2) and (50, −3, r 1.5), 2 m tall at 2 m.
    pts = np.column_stack([t * 0.15, 8 * np.sin(t * 0.015), np.full(len(t), 2.0)])
    boxes = np.array([[28.0, 3.0, 1.0], [32.0, 7.0, 3.0], [48.5, -4.5, 1.0], [51.5, -1.5, 3.0]])
    lo, hi = np.vstack([pts, boxes]).min(axis=0), np.vstack([pts, boxes]).max(axis=0)
    scale = 0.3 * np.linalg.norm(hi - lo) / 2 / 0.1  # 0.1 m/s drawn as 30 % of the half-diagonal
    vectors = np.array([v[0] for v in arrows["Arrows3D:vectors"]])
    np.testing.assert_allclose(vectors, series["current_mps"][steps] * scale, rtol=1e-5, atol=1e-5)
