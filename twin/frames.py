"""Frames and kinematics: NED/FRD (Fossen) and MuJoCo's z-up frames.

The public API speaks Fossen: earth frame NED, body frame FRD,
η = [x y z φ θ ψ], ν = [u v w p q r]. MuJoCo's world and body frames are
z-up; both differ from Fossen's by the same 180° turn about x, ``FLIP``,
which is its own inverse. So a vector converts both ways by
``v ↦ FLIP v`` and a rotation matrix by ``R ↦ FLIP R FLIP``.

All functions take leading batch dimensions.
"""

from __future__ import annotations

import math

import numba
import numpy as np

FLIP = np.diag([1.0, -1.0, -1.0])


def ned_to_mujoco(v: np.ndarray) -> np.ndarray:
    """NED (or FRD) vector(s) (..., 3) → MuJoCo z-up world (or FLU body) vector(s)."""
    v = np.asarray(v, dtype=float)
    return v * np.array([1.0, -1.0, -1.0])


mujoco_to_ned = ned_to_mujoco  # the 180° turn about x is an involution


@numba.njit(cache=True, inline="always")
def rotation_into(phi, theta, psi, R):
    """J1(Θ) = R_zyx, the NED←FRD rotation (seed Eq. 3, Fossen 2021 Eq. 2.18),
    of one attitude (rad), written into R (3, 3). The seed's Eq. 3 element
    (1,3) has a typo; this is Fossen's sφ sψ + cφ cψ sθ."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    R[0, 0] = cp * ct
    R[0, 1] = -sp * cf + cp * st * sf
    R[0, 2] = sp * sf + cp * cf * st
    R[1, 0] = sp * ct
    R[1, 1] = cp * cf + sf * st * sp
    R[1, 2] = -cp * sf + st * sp * cf
    R[2, 0] = -st
    R[2, 1] = ct * sf
    R[2, 2] = ct * cf


@numba.njit(cache=True, inline="always")
def euler_rates_into(phi, theta, T):
    """J2(Θ) = T_Θ, body rates [p q r] → Euler rates (seed Eq. 4, Fossen
    2021 Eq. 2.41), of one attitude (rad), written into T (3, 3). Singular at
    θ = ±90°."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, tt = math.cos(theta), math.tan(theta)
    T[0, 0], T[0, 1], T[0, 2] = 1.0, sf * tt, cf * tt
    T[1, 0], T[1, 1], T[1, 2] = 0.0, cf, -sf
    T[2, 0], T[2, 1], T[2, 2] = 0.0, sf / ct, cf / ct


@numba.njit(cache=True, inline="always")
def kinematics_into(eta, nu, R, T, eta_dot):
    """η̇ = J(η) ν (seed Eqs. 1–2) of one vehicle: R ← J1, T ← J2,
    eta_dot[:3] = J1 v, eta_dot[3:6] = J2 ω. η, ν (≥ 6,) m, rad, m/s, rad/s."""
    rotation_into(eta[3], eta[4], eta[5], R)
    euler_rates_into(eta[3], eta[4], T)
    for i in range(3):
        eta_dot[i] = R[i, 0] * nu[0] + R[i, 1] * nu[1] + R[i, 2] * nu[2]
        eta_dot[3 + i] = T[i, 0] * nu[3] + T[i, 1] * nu[4] + T[i, 2] * nu[5]


@numba.njit(cache=True, inline="always")
def rotation_from_quaternion_into(q, R):
    """R(q), the NED←FRD rotation of the unit quaternion q = [η ε1 ε2 ε3]
    (Fossen 2021 Eq. 2.72), written into R (3, 3); q is normalised here
    (an integrated quaternion leaves the unit sphere by round-off)."""
    s = 1.0 / math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    w, x, y, z = q[0] * s, q[1] * s, q[2] * s, q[3] * s
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - w * z)
    R[0, 2] = 2.0 * (x * z + w * y)
    R[1, 0] = 2.0 * (x * y + w * z)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - w * x)
    R[2, 0] = 2.0 * (x * z - w * y)
    R[2, 1] = 2.0 * (y * z + w * x)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@numba.njit(cache=True, inline="always")
def quaternion_kinematics_into(x, nu, R, x_dot):
    """The kinematics in unit quaternions (Fossen 2021 Eqs. 2.72–2.78) of one
    vehicle, x = [p (NED, m) ; q = [η ε1 ε2 ε3]] (≥ 7,), ν (≥ 6,) FRD:
    R ← R(q), x_dot[:3] = ṗ = R v, x_dot[3:7] = q̇ = ½ T(q) ω with
    T(q) = [[−ε1 −ε2 −ε3], [η −ε3 ε2], [ε3 η −ε1], [−ε2 ε1 η]]. No
    singularity, no trigonometry."""
    rotation_from_quaternion_into(x[3:7], R)
    for i in range(3):
        x_dot[i] = R[i, 0] * nu[0] + R[i, 1] * nu[1] + R[i, 2] * nu[2]
    w, e1, e2, e3 = x[3], x[4], x[5], x[6]
    p, q, r = nu[3], nu[4], nu[5]
    x_dot[3] = 0.5 * (-e1 * p - e2 * q - e3 * r)
    x_dot[4] = 0.5 * (w * p - e3 * q + e2 * r)
    x_dot[5] = 0.5 * (e3 * p + w * q - e1 * r)
    x_dot[6] = 0.5 * (-e2 * p + e1 * q + w * r)


@numba.njit(cache=True, inline="always")
def euler_from_rotation_into(R, angles):
    """[φ θ ψ] of J1 = R (3, 3) into angles (3,), ψ ∈ (−π, π] (the inverse of
    ``rotation_into`` for |θ| < 90°)."""
    angles[0] = math.atan2(R[2, 1], R[2, 2])
    angles[1] = -math.asin(min(max(R[2, 0], -1.0), 1.0))
    angles[2] = math.atan2(R[1, 0], R[0, 0])


@numba.njit(cache=True)
def _quaternion_rotations(q, R):
    for k in range(q.shape[0]):
        rotation_from_quaternion_into(q[k], R[k])


@numba.njit(cache=True)
def _euler_angles(R, out):
    for k in range(R.shape[0]):
        euler_from_rotation_into(R[k], out[k])


@numba.njit(cache=True)
def _rotations(phi, theta, psi, R):
    for k in range(phi.size):
        rotation_into(phi[k], theta[k], psi[k], R[k])


@numba.njit(cache=True)
def _euler_rates(phi, theta, T):
    for k in range(phi.size):
        euler_rates_into(phi[k], theta[k], T[k])


def _flat(*angles):
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in angles))
    return arrays[0].shape, [np.ascontiguousarray(a).reshape(-1) for a in arrays]


def rotation_matrix(phi, theta, psi) -> np.ndarray:
    """J1 (``rotation_into``) of angles (rad) of any broadcastable shapes →
    (..., 3, 3)."""
    shape, (f, t, p) = _flat(phi, theta, psi)
    R = np.empty((f.size, 3, 3))
    _rotations(f, t, p, R)
    return R.reshape(shape + (3, 3))


def euler_rate_matrix(phi, theta) -> np.ndarray:
    """J2 (``euler_rates_into``) of angles (rad) of any broadcastable shapes →
    (..., 3, 3)."""
    shape, (f, t) = _flat(phi, theta)
    T = np.empty((f.size, 3, 3))
    _euler_rates(f, t, T)
    return T.reshape(shape + (3, 3))


def kinematics(eta: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """η̇ = J(η) ν (seed Eqs. 1–2): (..., 6), (..., 6) → (..., 6)."""
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    R = rotation_matrix(eta[..., 3], eta[..., 4], eta[..., 5])
    T = euler_rate_matrix(eta[..., 3], eta[..., 4])
    pos_dot = np.einsum("...ij,...j->...i", R, nu[..., :3])
    ang_dot = np.einsum("...ij,...j->...i", T, nu[..., 3:])
    return np.concatenate([pos_dot, ang_dot], axis=-1)


def euler_from_rotation(R: np.ndarray) -> np.ndarray:
    """Inverse of ``rotation_matrix`` (``euler_from_rotation_into``): (..., 3, 3) → (..., 3) [φ θ ψ], ψ ∈ (−π, π]."""
    R = np.asarray(R, dtype=float)
    lead = R.shape[:-2]
    out = np.empty((int(np.prod(lead, dtype=int)), 3))
    _euler_angles(np.ascontiguousarray(R).reshape(-1, 3, 3), out)
    return out.reshape(lead + (3,))


def quaternion_from_euler(phi, theta, psi) -> np.ndarray:
    """Unit quaternion [w x y z] of ``rotation_matrix(φ, θ, ψ)`` (zyx order,
    Fossen 2021 Eq. 2.84 ff.). → (..., 4)."""
    phi, theta, psi = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (phi, theta, psi)))
    cf, sf = np.cos(phi / 2), np.sin(phi / 2)
    ct, st = np.cos(theta / 2), np.sin(theta / 2)
    cp, sp = np.cos(psi / 2), np.sin(psi / 2)
    return np.stack(
        [
            cf * ct * cp + sf * st * sp,
            sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
        ],
        axis=-1,
    )


def rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    """[w x y z] (..., 4), normalised here → rotation matrix (..., 3, 3)
    (``rotation_from_quaternion_into``)."""
    q = np.asarray(q, dtype=float)
    lead = q.shape[:-1]
    R = np.empty((int(np.prod(lead, dtype=int)), 3, 3))
    _quaternion_rotations(np.ascontiguousarray(q).reshape(-1, 4), R)
    return R.reshape(lead + (3, 3))


def quaternion_from_rotation(R: np.ndarray) -> np.ndarray:
    """Rotation matrix (..., 3, 3) → unit quaternion [w x y z] (via zyx Euler angles;
    fine away from θ = ±90°, which an AUV does not reach)."""
    return quaternion_from_euler(*np.moveaxis(euler_from_rotation(R), -1, 0))


def mujoco_qpos_from_eta(eta: np.ndarray) -> np.ndarray:
    """η (NED, FRD Euler) → free-joint qpos [x y z qw qx qy qz] in MuJoCo's z-up world.

    The body attitude in MuJoCo's frames is FLIP · R_nb · FLIP."""
    eta = np.asarray(eta, dtype=float)
    R = rotation_matrix(eta[..., 3], eta[..., 4], eta[..., 5])
    q = quaternion_from_rotation(FLIP @ R @ FLIP)
    return np.concatenate([ned_to_mujoco(eta[..., :3]), q], axis=-1)


def eta_from_mujoco_qpos(qpos: np.ndarray) -> np.ndarray:
    """Free-joint qpos [x y z qw qx qy qz] (z-up) → η = [x y z φ θ ψ] (NED)."""
    qpos = np.asarray(qpos, dtype=float)
    R = FLIP @ rotation_from_quaternion(qpos[..., 3:7]) @ FLIP
    return np.concatenate([mujoco_to_ned(qpos[..., :3]), euler_from_rotation(R)], axis=-1)


def nu_from_mujoco(qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
    """Free-joint (qpos, qvel) → ν (FRD body velocity of the body origin).

    MuJoCo's qvel[0:3] is the world-frame velocity of the body origin,
    qvel[3:6] the body-frame (FLU) angular velocity."""
    qpos = np.asarray(qpos, dtype=float)
    qvel = np.asarray(qvel, dtype=float)
    R_mj = rotation_from_quaternion(qpos[..., 3:7])
    v_flu = np.einsum("...ji,...j->...i", R_mj, qvel[..., :3])
    return np.concatenate([ned_to_mujoco(v_flu), ned_to_mujoco(qvel[..., 3:6])], axis=-1)


@numba.njit(cache=True)
def fossen_state_from_mujoco(qpos, qvel, eta, nu, R):
    """η, ν (6,) and R = J1 (3, 3, NED←FRD) of one free joint's qpos
    [x y z qw qx qy qz] (z-up world) and qvel [v_world ; ω_FLU]: what
    ``eta_from_mujoco_qpos`` and ``nu_from_mujoco`` give, in one pass.
    R_mj is MuJoCo's quaternion rotation (mju_quat2Mat, the quaternion as
    MuJoCo keeps it, unit to round-off), R = FLIP R_mj FLIP, η = [FLIP p ;
    Euler(R)], ν = [FLIP R_mjᵀ v_world ; FLIP ω]."""
    w, x, y, z = qpos[3], qpos[4], qpos[5], qpos[6]
    q00, q01, q02, q03 = w * w, w * x, w * y, w * z
    q11, q12, q13 = x * x, x * y, x * z
    q22, q23, q33 = y * y, y * z, z * z
    m = np.empty((3, 3))
    m[0, 0] = q00 + q11 - q22 - q33
    m[1, 1] = q00 - q11 + q22 - q33
    m[2, 2] = q00 - q11 - q22 + q33
    m[0, 1] = 2.0 * (q12 - q03)
    m[0, 2] = 2.0 * (q13 + q02)
    m[1, 0] = 2.0 * (q12 + q03)
    m[1, 2] = 2.0 * (q23 - q01)
    m[2, 0] = 2.0 * (q13 - q02)
    m[2, 1] = 2.0 * (q23 + q01)
    flip = (1.0, -1.0, -1.0)
    for i in range(3):
        for j in range(3):
            R[i, j] = m[i, j] * (flip[i] * flip[j])
        eta[i] = qpos[i] * flip[i]
        nu[i] = (qvel[0] * m[0, i] + qvel[1] * m[1, i] + qvel[2] * m[2, i]) * flip[i]
        nu[3 + i] = qvel[3 + i] * flip[i]
    euler_from_rotation_into(R, eta[3:6])


def mujoco_qvel_from_nu(qpos: np.ndarray, nu: np.ndarray) -> np.ndarray:
    """Inverse of ``nu_from_mujoco`` for a given attitude."""
    qpos = np.asarray(qpos, dtype=float)
    nu = np.asarray(nu, dtype=float)
    R_mj = rotation_from_quaternion(qpos[..., 3:7])
    v_world = np.einsum("...ij,...j->...i", R_mj, ned_to_mujoco(nu[..., :3]))
    return np.concatenate([v_world, ned_to_mujoco(nu[..., 3:6])], axis=-1)


@numba.njit(cache=True)
def wrap(a: float) -> float:
    """Angle a (rad) wrapped to (−π, π]: π − ((π − a) mod 2π), mod with the
    sign of the divisor. The one rule; compiled code calls it directly."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


@numba.njit(cache=True)
def _wrap_each(a):
    out = np.empty_like(a)
    for i in range(a.size):
        out[i] = wrap(a[i])
    return out


def wrap_angle(a):
    """Angle(s) (rad) wrapped to (−π, π] by :func:`wrap`, any shape; a
    Python float gives a float."""
    if isinstance(a, float):
        return wrap(a)
    a = np.asarray(a, dtype=float)
    return _wrap_each(a.ravel()).reshape(a.shape)
