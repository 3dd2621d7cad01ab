"""Static 3D data: the vehicle's MJCF geometry, its thruster sites, the path and obstacles.

The ``world`` entity is NED (``RIGHT_HAND_Z_DOWN``); the vehicle entity
``world/<body>`` carries the FRD body pose. MJCF geometry is in MuJoCo's FLU
body frame, so it hangs under ``world/<body>/mjcf``, whose one static
transform is the 180° turn about x (``twin.frames.FLIP``); each geom and
child body then keeps its MuJoCo local pose (m). Functions here return
``(entity, archetype)`` pairs to log as static data, in order.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import rerun as rr

from twin.errors import DataError, ModelError
from twin.record.entities import part, xyzw

TRAIL_COLOR = (255, 220, 40, 255)
PATH_COLOR = (60, 200, 255, 255)
THRUST_COLOR = (255, 140, 0, 255)
FAULT_COLOR = (230, 30, 30, 255)
CURRENT_COLOR = (80, 255, 160, 255)
OBSTACLE_COLOR = (150, 150, 150, 160)
MARKER_COLOR = (255, 255, 255, 255)
# Screen-space widths (ui points; Rerun stores them as negative radii) stay readable at any zoom.
TRAIL_RADIUS = rr.Radius.ui_points(2.0)
PATH_RADIUS = rr.Radius.ui_points(1.5)
MARKER_RADIUS = rr.Radius.ui_points(6.0)
SCENE_CURRENT_RADIUS = rr.Radius.ui_points(2.5)
FOLLOW_HALF_SIZE = (0.5, 0.35, 0.25)  # m, FRD: the bounds the follow view tracks around the body
SITE_RADIUS = 0.012  # m, a thruster site
FAULT_SITE_RADIUS = 0.05  # m, a thruster site diagnosed faulty


@dataclass(frozen=True)
class VehicleGeometry:
    """The vehicle as the recording needs it: its free body, entity and thruster sites.

    ``site_pos`` (n, 3) m and ``site_axis`` (n, 3) unit thrust axes (site x)
    are in the vehicle body's FLU frame, in ``thruster_names`` order.
    ``follow_entity`` is what a 3D view tracks to follow the vehicle: Rerun
    follows an entity's own bounds (``entity`` only carries the pose, no
    bounds) and sets the eye's starting distance from them, so it is two
    zero-size points at opposite corners of a ±``FOLLOW_HALF_SIZE`` (m, FRD)
    box around the body origin.
    """

    body_id: int
    entity: str
    thruster_names: tuple[str, ...]
    site_pos: np.ndarray
    site_axis: np.ndarray

    @property
    def follow_entity(self) -> str:
        return f"{self.entity}/follow"


def vehicle_body(model: mujoco.MjModel) -> int:
    """Id of the body with the free joint."""
    for j in range(model.njnt):
        if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE:
            return int(model.jnt_bodyid[j])
    raise ModelError("Recorder model has no body with a <freejoint/>; the vehicle must be a free body")


def pose_in_vehicle(model: mujoco.MjModel, vehicle: int, body: int) -> tuple[np.ndarray, np.ndarray]:
    """Static pose (R, p) of ``body`` in the ``vehicle`` body's FLU frame (qpos0 for any joints)."""
    R, p = np.eye(3), np.zeros(3)
    while body != vehicle:
        if body == 0:
            raise ModelError("Recorder: a thruster site is not on the vehicle body or its children")
        Rb = np.zeros(9)
        mujoco.mju_quat2Mat(Rb, model.body_quat[body])
        Rb = Rb.reshape(3, 3)
        R, p = Rb @ R, Rb @ p + model.body_pos[body]
        body = int(model.body_parentid[body])
    return R, p


def thruster_sites(model: mujoco.MjModel, vehicle: int, names) -> tuple[np.ndarray, np.ndarray]:
    """Positions and thrust axes (site x) of the named sites in the vehicle's FLU frame."""
    pos, axis = [], []
    for name in names:
        sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name)
        if sid < 0:
            raise ModelError(f"Recorder thruster_names: MJCF has no site {name!r}; name one <site> per thruster")
        Rs = np.zeros(9)
        mujoco.mju_quat2Mat(Rs, model.site_quat[sid])
        R, p = pose_in_vehicle(model, vehicle, int(model.site_bodyid[sid]))
        pos.append(R @ model.site_pos[sid] + p)
        axis.append(R @ Rs.reshape(3, 3)[:, 0])
    return np.array(pos), np.array(axis)


def vehicle_geometry(model: mujoco.MjModel, thruster_names) -> VehicleGeometry:
    body = vehicle_body(model)
    names = tuple(str(n) for n in thruster_names)
    body_name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body) or "vehicle"
    pos, axis = thruster_sites(model, body, names)
    return VehicleGeometry(body, f"world/{part(body_name)}", names, pos, axis)


def _rgba8(rgba: np.ndarray) -> np.ndarray:
    return np.clip(np.round(np.asarray(rgba) * 255.0), 0, 255).astype(np.uint8)


def geom_archetype(model: mujoco.MjModel, g: int):
    """The Rerun archetype drawing geom ``g`` in its own frame, or None (plane, hfield, sdf)."""
    m = model
    kind, size = m.geom_type[g], m.geom_size[g]
    color = _rgba8(m.geom_rgba[g])
    T = mujoco.mjtGeom
    if kind == T.mjGEOM_BOX:
        return rr.Boxes3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if kind == T.mjGEOM_SPHERE:
        return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[color], fill_mode="solid")
    if kind == T.mjGEOM_ELLIPSOID:
        return rr.Ellipsoids3D(half_sizes=[size], colors=[color], fill_mode="solid")
    if kind == T.mjGEOM_CYLINDER:
        # MuJoCo: radius, half-height along z, centred; Rerun: full length, centred.
        return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]], colors=[color], fill_mode="solid")
    if kind == T.mjGEOM_CAPSULE:
        # Rerun's capsule runs from (0,0,0) to (0,0,length); MuJoCo's is centred.
        return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]], translations=[[0.0, 0.0, -size[1]]], colors=[color])
    if kind == T.mjGEOM_MESH:
        mid = m.geom_dataid[g]
        va, vn = m.mesh_vertadr[mid], m.mesh_vertnum[mid]
        fa, fn = m.mesh_faceadr[mid], m.mesh_facenum[mid]
        return rr.Mesh3D(
            vertex_positions=m.mesh_vert[va : va + vn],
            triangle_indices=m.mesh_face[fa : fa + fn],
            albedo_factor=color,
        )
    return None


def vehicle_static(model: mujoco.MjModel, vehicle: VehicleGeometry) -> list[tuple[str, object]]:
    """The world frame, the vehicle's geoms (groups 0–2) under their bodies, the thruster
    sites, a screen-sized marker at the body origin (visible when the whole path is in
    view), and the static styling of the per-step 3D entities (thrust, trail, currents).
    The sites' colours, sizes and labels are per step (``series.thruster_marks``)."""
    m = model
    base = f"{vehicle.entity}/mjcf"
    # FRD ← FLU: 180° about x, quaternion [x y z w] = [1 0 0 0].
    out: list[tuple[str, object]] = [
        ("world", rr.ViewCoordinates.RIGHT_HAND_Z_DOWN),
        (base, rr.Transform3D(quaternion=[1.0, 0.0, 0.0, 0.0])),
    ]
    body_entity = {vehicle.body_id: base}

    def entity_of(body: int) -> str | None:
        if body in body_entity:
            return body_entity[body]
        if body == 0:
            return None
        parent = entity_of(int(m.body_parentid[body]))
        if parent is None:
            return None
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, body) or f"body_{body}"
        path = f"{parent}/{part(name)}"
        out.append((path, rr.Transform3D(translation=m.body_pos[body], quaternion=xyzw(m.body_quat[body]))))
        body_entity[body] = path
        return path

    for g in range(m.ngeom):
        # Geom groups 0–2 are the ones MuJoCo's viewer shows by default.
        if m.geom_group[g] > 2:
            continue
        parent = entity_of(int(m.geom_bodyid[g]))
        if parent is None:  # world-body geoms (the scene's seabed plane) are not the vehicle
            continue
        archetype = geom_archetype(m, g)
        if archetype is None:
            continue
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or f"geom_{g}"
        path = f"{parent}/{part(name)}"
        out.append((path, rr.Transform3D(translation=m.geom_pos[g], quaternion=xyzw(m.geom_quat[g]))))
        out.append((path, archetype))

    labels = list(vehicle.thruster_names)
    out += [
        # No static colors, radii or labels: they would override the per-step ones (static data wins in Rerun).
        (f"{base}/thrusters", rr.Points3D(vehicle.site_pos)),
        (f"{base}/thrust", rr.Arrows3D.from_fields(origins=vehicle.site_pos, radii=0.008, labels=labels)),
        ("world/trail", rr.LineStrips3D.from_fields(colors=TRAIL_COLOR, radii=TRAIL_RADIUS)),
        # 0.4 m above the body origin (FRD z down), clear of the hull.
        (f"{vehicle.entity}/current", rr.Arrows3D.from_fields(origins=[[0.0, 0.0, -0.4]], colors=CURRENT_COLOR, radii=0.01)),
        (f"{vehicle.entity}/marker", rr.Points3D([[0.0, 0.0, 0.0]], colors=MARKER_COLOR, radii=MARKER_RADIUS)),
        (vehicle.follow_entity, rr.Points3D([FOLLOW_HALF_SIZE, [-v for v in FOLLOW_HALF_SIZE]], radii=0.0)),
        ("world/current", rr.Arrows3D.from_fields(colors=CURRENT_COLOR, radii=SCENE_CURRENT_RADIUS)),
    ]
    return out


def scene_bounds(path_points, obstacles=(), depth: float = 0.0) -> np.ndarray:
    """(2, 3) NED lower and upper corners (m) of the path and the obstacles (their 2 m height included);
    inputs as ``path_and_obstacles``, already validated by it."""
    pts = np.asarray(path_points, dtype=float)
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.full(len(pts), float(depth))])
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    for o in obstacles:
        x, y, r = (o.x, o.y, o.radius) if hasattr(o, "radius") else o
        lo = np.minimum(lo, [x - r, y - r, depth - 1.0])
        hi = np.maximum(hi, [x + r, y + r, depth + 1.0])
    return np.array([lo, hi])


def path_and_obstacles(path_points, obstacles=(), depth: float = 0.0) -> list[tuple[str, object]]:
    """The desired path and the obstacles, validated.

    path_points: (k, 3) NED points (m), or (k, 2) x, y drawn at ``depth``;
    obstacles: iterable of (x, y, radius) in m, or objects with those
    attributes (``twin.paths.Obstacle``), drawn as vertical cylinders 2 m
    tall centred at ``depth`` (m, positive down).
    """
    pts = np.asarray(path_points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] not in (2, 3) or len(pts) < 2 or not np.all(np.isfinite(pts)):
        raise DataError(f"log_scene path_points has shape {pts.shape}; expected (k, 3) or (k, 2), k ≥ 2, finite")
    if not np.isfinite(depth):
        raise DataError(f"log_scene depth={depth!r} must be finite (m, positive down)")
    if pts.shape[1] == 2:
        pts = np.column_stack([pts, np.full(len(pts), float(depth))])
    out: list[tuple[str, object]] = [("world/path", rr.LineStrips3D([pts], colors=PATH_COLOR, radii=PATH_RADIUS))]
    try:
        obs = np.array(
            [(o.x, o.y, o.radius) if hasattr(o, "radius") else tuple(o) for o in obstacles], dtype=float
        ).reshape(-1, 3)
    except (TypeError, ValueError):
        obs = np.full((1, 3), np.nan)
    if len(obs):
        if not (np.all(np.isfinite(obs)) and np.all(obs[:, 2] > 0)):
            raise DataError("log_scene obstacles must be finite (x, y, radius) rows with radius > 0 (m)")
        centers = np.column_stack([obs[:, :2], np.full(len(obs), float(depth))])
        out.append((
            "world/obstacles",
            rr.Cylinders3D(lengths=2.0, radii=obs[:, 2], centers=centers, colors=OBSTACLE_COLOR, fill_mode="solid"),
        ))
    return out
