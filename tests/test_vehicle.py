"""The MJCF: compiles, steps cleanly, and matches mjcf/README.md."""

import re
from pathlib import Path

import mujoco
import numpy as np
import pytest

from twin.errors import ModelError
from twin.vehicle import DEFAULT_MJCF, MJCF_DIR, Vehicle, load_model, load_vehicle

README = (MJCF_DIR / "README.md").read_text()


def readme_thrusters():
    rows = re.findall(r"^\| (F\d) \| [^|]+ \|(.+)\|\s*$", README, flags=re.M)
    return {name: np.array([float(x) for x in rest.split("|")]) for name, rest in rows}


def test_scene_compiles_and_names_six_thrusters():
    model, v = load_vehicle()
    assert v.thruster_names == ("F1", "F2", "F3", "F4", "F5", "F6")
    assert model.nu == 6


def test_mass_inertia_and_coefficients_match_readme():
    _, v = load_vehicle()
    assert v.mass == pytest.approx(11.5)
    assert v.W == pytest.approx(112.8, abs=0.05)
    assert v.B == pytest.approx(114.8)
    np.testing.assert_allclose(np.diag(v.I_g), [0.16, 0.16, 0.16])
    np.testing.assert_allclose(v.r_g, [0, 0, 0.02], atol=1e-15)
    np.testing.assert_allclose(np.diag(v.M_A), [5.5, 12.7, 14.57, 0.12, 0.12, 0.12])
    np.testing.assert_allclose(v.D_L, [4.03, 6.22, 5.18, 0.07, 0.07, 0.07])
    np.testing.assert_allclose(v.D_Q, [18.18, 21.66, 36.99, 1.55, 1.55, 1.55])
    rows = re.findall(r"^\| `(\w+)` \([^)]*\) \|(.+)\|[^|]+\|\s*$", README, flags=re.M)
    assert [r[0] for r in rows] == ["added_mass", "linear_damping", "quadratic_damping"]
    for name, values in rows:
        np.testing.assert_allclose(np.array(model_numeric(name)), [float(x) for x in values.split("|")])


def model_numeric(name):
    return load_model().numeric(name).data


def test_thruster_geometry_matches_readme():
    _, v = load_vehicle()
    table = readme_thrusters()
    assert sorted(table) == list(v.thruster_names)
    for i, name in enumerate(v.thruster_names):
        np.testing.assert_allclose(v.thruster_positions[i], table[name][:3], atol=1e-12)
        np.testing.assert_allclose(v.thruster_directions[i], table[name][3:], atol=1e-8)


def test_allocation_from_mjcf_equals_geometry_and_actuator_forces():
    model, v = load_vehicle()
    table = readme_thrusters()
    built = np.array([np.concatenate([t[3:], np.cross(t[:3], t[3:])]) for t in table.values()]).T
    react = np.concatenate([np.zeros((3, 6)), v.thruster_reaction.T])
    np.testing.assert_allclose(v.allocation_matrix, built + react, atol=1e-8)
    # And what MuJoCo actually applies: qfrc_actuator per unit ctrl, converted to FRD.
    d = mujoco.MjData(model)
    flip = np.array([1, -1, -1.0])
    for i in range(6):
        d.ctrl[:] = 0
        d.ctrl[i] = 1.0
        mujoco.mj_forward(model, d)
        f = d.qfrc_actuator[:6]
        np.testing.assert_allclose(np.concatenate([f[:3] * flip, f[3:] * flip]), v.allocation_matrix[:, i], atol=1e-12)


def test_allocation_rank_five_pitch_unactuated():
    _, v = load_vehicle()
    geometric = v.allocation_matrix.copy()
    geometric[3:] -= v.thruster_reaction.T
    assert np.linalg.matrix_rank(geometric) == 5
    # The propeller reaction torques add only a weak sixth direction (pitch):
    # its singular value is ~5 % of the next one.
    sv = np.linalg.svd(v.allocation_matrix, compute_uv=False)
    assert sv[-1] < 0.06 * sv[-2]


def test_steps_ten_seconds_under_random_thrust_without_warnings():
    from twin.engines.mujoco import MujocoEngine

    model, v = load_vehicle()
    engine = MujocoEngine(model, v)
    rng = np.random.default_rng(0)
    for _ in range(100):  # 10 s at 2 ms in 0.1 s blocks
        engine.set_thrust(rng.uniform(-5, 5, size=6))
        engine.step(50)
    assert all(engine.data.warning[w].number == 0 for w in range(len(engine.data.warning)))
    assert engine.time == pytest.approx(10.0)


def test_missing_mjcf_is_a_model_error(tmp_path):
    with pytest.raises(ModelError, match="not found"):
        load_model(tmp_path / "nope.xml")


def test_malformed_mjcf_is_a_one_line_model_error(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelError, match="does not compile") as exc:
        load_model(bad)
    assert "\n" not in str(exc.value)


def test_missing_coefficient_is_named(tmp_path):
    text = (MJCF_DIR / "auv.xml").read_text()
    text = re.sub(r'\s*<numeric name="quadratic_damping"[^>]*/>', "", text)
    (tmp_path / "auv.xml").write_text(text)
    with pytest.raises(ModelError, match="quadratic_damping"):
        load_vehicle(tmp_path / "auv.xml")


def test_load_model_compiles_once_and_hands_out_independent_copies(tmp_path):
    import os
    import shutil

    from twin.vehicle import MJCF_DIR, load_model

    for f in MJCF_DIR.glob("*.xml"):
        shutil.copy(f, tmp_path / f.name)
    for d in MJCF_DIR.iterdir():
        if d.is_dir():
            shutil.copytree(d, tmp_path / d.name)
    a, b = load_model(tmp_path / "scene.xml"), load_model(tmp_path / "scene.xml")
    assert a is not b
    a.opt.timestep = 0.123
    a.body_mass[1] = 99.0
    assert b.opt.timestep != 0.123 and b.body_mass[1] != 99.0
    assert load_model(tmp_path / "scene.xml").body_mass[1] == b.body_mass[1]
    # A new version of the file is compiled anew (a changed time step in it).
    auv = tmp_path / "auv.xml"
    first = load_model(auv)
    before = auv.stat().st_mtime_ns
    auv.write_text(auv.read_text().replace('timestep="0.002"', 'timestep="0.004"'))  # same size
    os.utime(auv, ns=(before + 10**9, before + 10**9))  # a later time even on a coarse clock
    assert load_model(auv).opt.timestep == 0.004 and first.opt.timestep == 0.002
