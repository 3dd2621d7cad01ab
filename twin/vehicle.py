"""The vehicle's parameters, read from the compiled MJCF — the single source.

Mass, CG and inertia come from the body's ``<inertial>``; the Fossen
coefficients from ``<custom><numeric>`` (FRD body frame at CO, see
``mjcf/auv.xml``); thruster positions and axes from the actuator sites and
gears. Everything is returned in Fossen's FRD frame.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from twin.errors import ModelError
from twin.frames import FLIP, rotation_from_quaternion
from twin.hydro import rigid_body_mass_matrix

from twin.resources import DEFAULT_MJCF, MJCF_DIR  # noqa: F401  (re-exported: the vehicle's files)
VEHICLE_BODY = "auv"

# name → expected length, unit; the Fossen coefficients the hydrodynamics need.
HYDRO_NUMERICS = {
    "added_mass": 6,
    "linear_damping": 6,
    "quadratic_damping": 6,
    "buoyancy": 1,
    "center_of_buoyancy": 3,
    "water_density": 1,
}


_COMPILED: dict = {}  # (resolved path, mtime_ns, size) → the MjModel compiled from it


def load_model(path: str | Path = DEFAULT_MJCF) -> mujoco.MjModel:
    """Compile an MJCF file; a missing or malformed file is a one-line ModelError.

    Each file version (path, modification time, size) is compiled once per
    process and every call returns its own copy (``mj_copyModel``: a
    caller may change it, e.g. its time step, without touching another's).
    A change to a file it includes is seen by the next process."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"MJCF file {str(path)!r} not found; pass an existing .xml (default mjcf/scene.xml)")
    stat = path.stat()
    key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size)
    model = _COMPILED.get(key)
    if model is None:
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else "unknown error"
            raise ModelError(f"MJCF file {str(path)!r} does not compile: {first}") from None
        _COMPILED[key] = model
    return copy.copy(model)


def read_numeric(model: mujoco.MjModel, name: str, size: int | None = None) -> np.ndarray:
    """A ``<custom><numeric>`` entry as a float array; ModelError naming it if absent or mis-sized."""
    try:
        data = np.array(model.numeric(name).data, dtype=float)
    except KeyError:
        raise ModelError(
            f"MJCF lacks the coefficient <numeric name={name!r}>; add it under <custom> (see mjcf/README.md)"
        ) from None
    if size is not None and data.size != size:
        raise ModelError(f"MJCF coefficient {name!r} has {data.size} values, expected {size}")
    if not np.all(np.isfinite(data)):
        raise ModelError(f"MJCF coefficient {name!r} is not finite: {data.tolist()}")
    return data


@dataclass(frozen=True)
class Vehicle:
    """Vehicle parameters in Fossen's frames (FRD body, at CO; SI units).

    ``allocation_matrix`` (6, n_thrusters): column i is the FRD wrench
    [a_i ; r_i × a_i + q_i] per newton of thrust of thruster i, with a_i its
    unit thrust axis, r_i its position and q_i the propeller reaction torque
    per newton (gear[3:6]).
    """

    mass: float
    I_g: np.ndarray
    r_g: np.ndarray
    r_b: np.ndarray
    W: float
    B: float
    gravity: float
    water_density: float
    M_RB: np.ndarray
    M_A: np.ndarray
    D_L: np.ndarray
    D_Q: np.ndarray
    thruster_names: tuple[str, ...]
    thruster_positions: np.ndarray
    thruster_directions: np.ndarray
    thruster_reaction: np.ndarray
    allocation_matrix: np.ndarray
    body_id: int

    @property
    def M(self) -> np.ndarray:
        """M = M_RB + M_A (6, 6)."""
        return self.M_RB + self.M_A

    @property
    def n_thrusters(self) -> int:
        return len(self.thruster_names)

    @classmethod
    def from_model(cls, model: mujoco.MjModel) -> "Vehicle":
        try:
            body_id = model.body(VEHICLE_BODY).id
        except KeyError:
            raise ModelError(f"MJCF has no body named {VEHICLE_BODY!r}; the vehicle body must be called that") from None
        if model.body_jntnum[body_id] != 1 or model.jnt_type[model.body_jntadr[body_id]] != mujoco.mjtJoint.mjJNT_FREE:
            raise ModelError(f"body {VEHICLE_BODY!r} must have exactly one free joint")
        gravity = float(-model.opt.gravity[2])
        if gravity <= 0 or not np.allclose(model.opt.gravity[:2], 0):
            raise ModelError("MJCF gravity must point along −z (z-up world), e.g. gravity=\"0 0 -9.81\"")
        mass = float(model.body_mass[body_id])
        R_i = rotation_from_quaternion(model.body_iquat[body_id])
        I_flu = R_i @ np.diag(model.body_inertia[body_id]) @ R_i.T
        I_g = FLIP @ I_flu @ FLIP
        r_g = FLIP @ model.body_ipos[body_id]

        nums = {name: read_numeric(model, name, size) for name, size in HYDRO_NUMERICS.items()}
        B = float(nums["buoyancy"][0])
        if B <= 0:
            raise ModelError(f"MJCF coefficient 'buoyancy' must be positive, got {B}")
        for name in ("added_mass", "linear_damping", "quadratic_damping"):
            if np.any(nums[name] < 0):
                raise ModelError(f"MJCF coefficient {name!r} must be non-negative, got {nums[name].tolist()}")

        names, positions, directions, reactions = [], [], [], []
        for i in range(model.nu):
            if model.actuator_trntype[i] != mujoco.mjtTrn.mjTRN_SITE:
                continue
            sid = model.actuator_trnid[i, 0]
            if model.site_bodyid[sid] != body_id:
                raise ModelError(f"thruster site {model.site(sid).name!r} is not on body {VEHICLE_BODY!r}")
            R_s = rotation_from_quaternion(model.site_quat[sid])
            gear = model.actuator_gear[i]
            axis = R_s @ gear[:3]
            norm = np.linalg.norm(axis)
            if norm == 0:
                raise ModelError(f"thruster {model.actuator(i).name!r} has a zero force gear")
            names.append(model.actuator(i).name)
            positions.append(FLIP @ model.site_pos[sid])
            directions.append(FLIP @ (axis / norm))
            reactions.append(FLIP @ (R_s @ gear[3:6]) / norm)
        if not names:
            raise ModelError("MJCF has no thruster: add <motor site=...> actuators on the vehicle")
        positions = np.array(positions)
        directions = np.array(directions)
        reactions = np.array(reactions)
        alloc = np.concatenate([directions, np.cross(positions, directions) + reactions], axis=1).T

        return cls(
            mass=mass,
            I_g=I_g,
            r_g=r_g,
            r_b=nums["center_of_buoyancy"],
            W=mass * gravity,
            B=B,
            gravity=gravity,
            water_density=float(nums["water_density"][0]),
            M_RB=rigid_body_mass_matrix(mass, I_g, r_g),
            M_A=np.diag(nums["added_mass"]),
            D_L=nums["linear_damping"],
            D_Q=nums["quadratic_damping"],
            thruster_names=tuple(names),
            thruster_positions=positions,
            thruster_directions=directions,
            thruster_reaction=reactions,
            allocation_matrix=alloc,
            body_id=body_id,
        )


def fleet_prefix(i: int) -> str:
    """The name prefix of vehicle i's body, sites and actuators in a fleet model ("" for vehicle 0)."""
    return "" if i == 0 else f"v{i}_"


def fleet_model(path: str | Path = DEFAULT_MJCF, n: int = 1) -> mujoco.MjModel:
    """The MJCF with n copies of its vehicle in one model, for stepping n
    vehicles in one MuJoCo call: vehicle i's body, joint, sites and
    thrusters carry ``fleet_prefix(i)``, all start at the body's own pose,
    and contacts are off (the copies overlap and must not touch). n = 1 is
    ``load_model(path)``. ModelError as ``load_model``."""
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ModelError(f"fleet of n = {n!r} vehicles: give a positive integer")
    model = load_model(path)
    if n == 1:
        return model
    spec = mujoco.MjSpec.from_file(str(path))
    for i in range(1, int(n)):
        other = mujoco.MjSpec.from_file(str(path))
        spec.worldbody.add_frame().attach_body(other.body(VEHICLE_BODY), fleet_prefix(i), "")
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return spec.compile()


def load_vehicle(path: str | Path = DEFAULT_MJCF) -> tuple[mujoco.MjModel, Vehicle]:
    """Compile the MJCF and read the vehicle from it."""
    model = load_model(path)
    return model, Vehicle.from_model(model)
