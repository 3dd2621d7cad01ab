"""Per-step data: the buffers ``Recorder.append`` fills, and the columns a flush sends.

Series keep their twin.result names and units (entity table in
``twin.record``). Derived 3D columns: the vehicle pose from η (translation
η[0:3] m NED, attitude J1(φ, θ, ψ), Fossen 2021 Eq. 2.18), one trail segment
per step, the NED current turned into FRD (× ``current_scale`` s, m drawn),
thrust arrows along each site's axis (× ``force_scale`` m/N, red where the
diagnosed class is not normal), the thruster sites red, enlarged and
labelled with the fault kind from the step a fault is diagnosed, and, every
``SCENE_CURRENT_EVERY`` steps, the current as a world-frame arrow at the
vehicle sized for the whole-path view (× ``scene_current_scale`` s).
Diagnosis changes become text lines.
Functions take the buffered rows and return ``Columns``; the state carried
across flushes (last position, last class) goes in and out as arguments.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

from twin.errors import DataError
from twin.faults import FAULT_KINDS
from twin.frames import quaternion_from_euler, rotation_matrix
from twin.record.entities import FIXED_SHAPES, PER_THRUSTER, SCALAR_KEYS, STANDARD, Columns, index, series_entity, xyzw
from twin.record.scene import FAULT_COLOR, FAULT_SITE_RADIUS, SITE_RADIUS, THRUST_COLOR, VehicleGeometry

SCENE_CURRENT_EVERY = 10  # steps between two whole-path-view current arrows


class Buffer:
    """One key's values for the steps since the last flush: ``data`` (capacity, *shape),
    ``present`` (capacity,) true where the step had the key."""

    def __init__(self, capacity: int, shape: tuple[int, ...]):
        self.shape = shape
        self.data = np.zeros((capacity,) + shape)
        self.present = np.zeros(capacity, dtype=bool)


def expected_shape(key: str, n_thrusters: int) -> tuple[int, ...] | None:
    """The shape a standard key must have at each step, None for any other key."""
    if key in FIXED_SHAPES:
        return FIXED_SHAPES[key]
    if key in PER_THRUSTER:
        return (n_thrusters,)
    return () if key in SCALAR_KEYS else None


def write_step(buffers: dict[str, Buffer], i: int, values: dict, capacity: int, n_thrusters: int) -> None:
    """Write one step's ``values`` into row ``i`` of ``buffers``, adding a buffer for a new key.

    A key keeps the shape it had at its first step. On bad input nothing of
    the step stays behind (row ``i`` is absent in every buffer, a key new in
    this step has no buffer) and DataError is raised.
    """
    key = None
    created = []
    try:
        for key, value in values.items():
            buf = buffers.get(key)
            # The common case first: an ndarray of the key's shape (ndarray.shape directly,
            # np.shape's dispatch is a third of this loop's time).
            if buf is None or type(value) is not np.ndarray or value.shape != buf.shape:
                shape = value.shape if type(value) is np.ndarray else np.shape(value)
                if buf is None:
                    expected = expected_shape(key, n_thrusters)
                    if expected is not None and shape != expected:
                        raise DataError(f"append values[{key!r}] has shape {shape}; expected {expected}")
                    buf = buffers[key] = Buffer(capacity, shape)
                    created.append(key)
                if shape != buf.shape:
                    raise DataError(f"append values[{key!r}] has shape {shape}; it had {buf.shape} before")
            buf.data[i] = value
            buf.present[i] = True
    except (TypeError, ValueError):
        _forget_step(buffers, i, created)
        shown = " ".join(repr(values[key]).split())  # one line, however many dimensions
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise DataError(f"append values[{key!r}] = {shown} is not numeric") from None
    except DataError:
        _forget_step(buffers, i, created)
        raise


def step_plan(buffers: dict[str, Buffer], keys: tuple[str, ...]) -> list[tuple[np.ndarray, np.ndarray, tuple]]:
    """(data, present, shape) of each key's buffer, in the order of ``keys``: what ``write_planned`` uses."""
    return [(buffers[key].data, buffers[key].present, buffers[key].shape) for key in keys]


def write_planned(plan, i: int, values: dict) -> bool:
    """Write one step whose keys are the plan's (same order) into row ``i``, when every value is an
    ndarray of its key's shape or, for a scalar key, a float; False otherwise, the row perhaps half
    written, for ``write_step`` to redo (it also owns the error messages)."""
    try:
        for (data, present, shape), value in zip(plan, values.values()):
            kind = type(value)
            if kind is np.ndarray:
                if value.shape != shape:
                    return False
            elif shape or (kind is not np.float64 and kind is not float):
                return False
            data[i] = value
            present[i] = True
    except (TypeError, ValueError):
        return False
    return True


def _forget_step(buffers: dict[str, Buffer], i: int, created: list[str]) -> None:
    for buf in buffers.values():
        buf.present[i] = False
    for key in created:
        del buffers[key]


def check_block(buffers: dict[str, Buffer], values: dict, k: int, n_thrusters: int) -> list[tuple[str, np.ndarray]]:
    """Check k steps of ``values`` (each (k, *shape)) against the buffers' shapes; write nothing.

    Returns (key, rows as float (k, *shape)) pairs for ``write_block``. The
    rules are ``write_step``'s, per row; DataError on the first bad key.
    """
    out = []
    for key, value in values.items():
        try:
            rows = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise DataError(f"append_block values[{key!r}] ({type(value).__name__}) is not a numeric array; "
                            f"pass ({k}, *shape) numbers") from None
        if rows.ndim == 0 or rows.shape[0] != k:
            raise DataError(f"append_block values[{key!r}] has shape {rows.shape}; expected {k} rows "
                            f"(one per time), i.e. shape ({k}, *shape)")
        shape = rows.shape[1:]
        buf = buffers.get(key)
        if buf is None:
            expected = expected_shape(key, n_thrusters)
            if expected is not None and shape != expected:
                raise DataError(f"append_block values[{key!r}] has shape {rows.shape}; expected {(k,) + expected}")
        elif shape != buf.shape:
            raise DataError(f"append_block values[{key!r}] has rows of shape {shape}; it had {buf.shape} before")
        out.append((key, rows))
    return out


def write_block(buffers: dict[str, Buffer], i: int, rows: list[tuple[str, np.ndarray]], lo: int, hi: int,
                capacity: int) -> None:
    """Write rows ``lo:hi`` of checked block ``rows`` (``check_block``) into buffer rows ``i:i + hi - lo``."""
    j = i + hi - lo
    for key, block in rows:
        buf = buffers.get(key)
        if buf is None:
            buf = buffers[key] = Buffer(capacity, block.shape[1:])
        buf.data[i:j] = block[lo:hi]
        buf.present[i:j] = True


def series_names(thruster_names) -> list[tuple[str, object]]:
    """Static series names of the standard entities and the diagnosis class legend."""
    out: list[tuple[str, object]] = [
        (entity, rr.SeriesLines(names=names))
        for entity, names in (
            ("state/euler_rad", ["phi", "theta", "psi"]),
            ("state/nu", ["u", "v", "w", "p", "q", "r"]),
            ("state/current_mps", ["Vc_N", "Vc_E", "Vc_D"]),
            ("control/tau", ["X", "Y", "Z", "K", "M", "N"]),
            ("error/cross_track_error_m", ["e"]),
            ("control/heading_ref_rad", ["psi_ref"]),
            ("control/fuzzy_output", ["fuzzy"]),
        )
    ]
    names = list(thruster_names)
    out += [(STANDARD[key], rr.SeriesLines(names=names)) for key in PER_THRUSTER if key != "diagnosis_class"]
    out.append(("diagnosis/class", rr.SeriesLines(names=names, interpolation_mode="StepAfter")))
    out.append(("diagnosis/legend", rr.TextDocument("\n".join(f"{i}: {k}" for i, k in enumerate(FAULT_KINDS)))))
    return out


def other_series_names(key: str, shape: tuple[int, ...]) -> rr.SeriesLines:
    """Series names of a non-standard key: the key, or ``key[j]`` per flattened element."""
    width = int(np.prod(shape))
    return rr.SeriesLines(names=[key] if width == 1 else [f"{key}[{j}]" for j in range(width)])


def scalar_columns(key: str, values: np.ndarray, idx: list) -> Columns:
    """A key's rows (k, *shape) at time index ``idx`` (``index``) as Scalars, flattened per row;
    η sends its Euler angles (rad). ``values`` may be a view of a buffer: Scalars copies it."""
    if key == "eta":
        values = values[:, 3:]
    values = values.reshape(len(values), -1)
    return Columns(series_entity(key), idx, rr.Scalars.columns(scalars=values))


def pose_columns(body_entity: str, eta: np.ndarray, idx: list, last_position) -> tuple[list[Columns], np.ndarray]:
    """Vehicle pose and trail segments from η rows (k, 6) at time index ``idx``; returns them and the
    last position.

    Each trail segment runs from the previous step's position (``last_position``
    for the first row, itself if None) to this step's.
    """
    q = xyzw(quaternion_from_euler(eta[:, 3], eta[:, 4], eta[:, 5]))
    pos = eta[:, :3]
    prev = np.vstack([pos[:1] if last_position is None else last_position[None], pos[:-1]])
    return [
        Columns(body_entity, idx, rr.Transform3D.columns(translation=pos, quaternion=q)),
        Columns("world/trail", idx, rr.LineStrips3D.columns(strips=np.stack([prev, pos], axis=1))),
    ], pos[-1].copy()


def current_columns(body_entity: str, eta: np.ndarray, current: np.ndarray, scale: float, idx: list) -> Columns:
    """The current arrow in the body frame: v_FRD = J1ᵀ v_NED × ``scale``, so the viewer shows it along v_NED.

    Hung in the body frame it moves with the vehicle: no per-step origins to store.
    """
    R = rotation_matrix(eta[:, 3], eta[:, 4], eta[:, 5])
    v_body = np.einsum("nji,nj->ni", R, current) * scale
    return Columns(f"{body_entity}/current", idx, rr.Arrows3D.columns(vectors=v_body))


def scene_current_columns(eta: np.ndarray, current: np.ndarray, scale: float, times, steps) -> Columns | None:
    """The current (NED, m/s) × ``scale`` (s) as an arrow from the vehicle position, at the rows whose step is
    a multiple of ``SCENE_CURRENT_EVERY`` (None if there is none)."""
    rows = np.flatnonzero(np.asarray(steps) % SCENE_CURRENT_EVERY == 0)
    if not len(rows):
        return None
    cols = rr.Arrows3D.columns(origins=eta[rows, :3], vectors=current[rows] * scale)
    return Columns("world/current", index(np.asarray(times)[rows], np.asarray(steps)[rows]), cols)


def thruster_marks(vehicle: VehicleGeometry, classes: np.ndarray, times, steps) -> Columns:
    """The thruster sites at each given row (k, n classes): red, ``FAULT_SITE_RADIUS`` and labelled
    ``<name> <fault kind>`` where the class is not normal, else thrust-coloured, ``SITE_RADIUS``, the name."""
    cls = np.rint(np.atleast_2d(classes)).astype(int)
    k, n = cls.shape
    faulty = cls != 0
    colors = np.where(faulty[..., None], FAULT_COLOR, THRUST_COLOR).reshape(-1, 4).astype(np.uint8)
    radii = np.where(faulty, FAULT_SITE_RADIUS, SITE_RADIUS).ravel()
    labels = [name if c == 0 else f"{name} {FAULT_KINDS[c] if 0 <= c < len(FAULT_KINDS) else f'class {c}'}"
              for row in cls for name, c in zip(vehicle.thruster_names, row)]
    cols = rr.Points3D.columns(colors=colors, radii=radii, labels=labels).partition(np.full(k, n))
    return Columns(f"{vehicle.entity}/mjcf/thrusters", index(times, steps), cols)


def thrust_columns(vehicle: VehicleGeometry, thrust: np.ndarray, faulty: np.ndarray, scale: float, idx: list) -> Columns:
    """Thrust arrows (k rows of n) at time index ``idx`` along the site axes, length thrust (N) × ``scale``
    (m/N); red where ``faulty`` (k, n)."""
    vectors = (thrust[:, :, None] * vehicle.site_axis[None] * scale).reshape(-1, 3)
    colors = np.where(faulty[..., None], FAULT_COLOR, THRUST_COLOR).reshape(-1, 4).astype(np.uint8)
    cols = rr.Arrows3D.columns(vectors=vectors, colors=colors).partition(np.full(len(thrust), len(vehicle.thruster_names)))
    return Columns(f"{vehicle.entity}/mjcf/thrust", idx, cols)


def diagnosis_changes(
    classes: np.ndarray, typicality: np.ndarray | None, last_class, thruster_names, times, steps, quoted=None
) -> tuple[Columns | None, np.ndarray]:
    """A text line (``events/diagnosis``) wherever a thruster's diagnosed class changes.

    ``classes`` (k, n) rows, compared with the row before (``last_class``
    for the first, all normal if None); ``typicality`` (k, n) or None is
    quoted when given, at the rows where ``quoted`` (k,) bool is true (all
    if None). Returns the columns (None without a change) and the last
    class row.
    """
    cls = np.rint(classes).astype(int)
    first = np.zeros((1, cls.shape[1]), int) if last_class is None else last_class[None]
    prev = np.vstack([first, cls[:-1]])
    rows, thr = np.nonzero(cls != prev)
    if not len(rows):
        return None, cls[-1].copy()
    texts, levels = [], []
    for r, j in zip(rows, thr):
        k = cls[r, j]
        kind = FAULT_KINDS[k] if 0 <= k < len(FAULT_KINDS) else f"class {k}"
        text = f"diagnosis {thruster_names[j]}: {kind}"
        if typicality is not None and (quoted is None or quoted[r]):
            text += f" (typicality {typicality[r, j]:.2f})"
        texts.append(text)
        levels.append(rr.TextLogLevel.INFO if k == 0 else rr.TextLogLevel.WARN)
    cols = rr.TextLog.columns(text=texts, level=levels)
    return Columns("events/diagnosis", index(times[rows], steps[rows]), cols), cls[-1].copy()


def derived_columns(
    buffers: dict[str, Buffer],
    n: int,
    times,
    steps,
    vehicle: VehicleGeometry,
    force_scale: float,
    current_scale: float,
    last_position,
    last_class,
    scene_current_scale: float = 100.0,
    full_index: list | None = None,
) -> tuple[list[Columns], np.ndarray | None, np.ndarray | None]:
    """Columns built from several keys over the first ``n`` buffered rows: pose and trail,
    current arrows, thrust arrows, thruster marks, diagnosis changes. Returns them with the new
    (last_position, last_class).

    ``full_index`` is ``index(times, steps)`` if already built. A row's columns depend on that row,
    the rows before it and (last_position, last_class) only, so how the steps are split into
    flushes changes the chunks, not the data.
    """
    out: list[Columns] = []
    full = index(times, steps) if full_index is None else full_index

    def select(mask):
        """The rows in ``mask`` (of the first n) and their time index: every row, a slice and ``full``."""
        if mask.all():
            return slice(None), full
        return mask, index(times[mask], steps[mask])

    eta = buffers.get("eta")
    if eta is not None and eta.present[:n].any():
        rows, idx = select(eta.present[:n])
        sends, last_position = pose_columns(vehicle.entity, eta.data[:n][rows], idx, last_position)
        out += sends
        cur = buffers.get("current_mps")
        if cur is not None:
            both = eta.present[:n] & cur.present[:n]
            if both.any():
                rows, idx = select(both)
                e, c = eta.data[:n][rows], cur.data[:n][rows]
                out.append(current_columns(vehicle.entity, e, c, current_scale, idx))
                scene = scene_current_columns(e, c, scene_current_scale, times[rows], steps[rows])
                if scene is not None:
                    out.append(scene)
    thrust = buffers.get("thrust_N")
    diag = buffers.get("diagnosis_class")
    if thrust is not None and thrust.present[:n].any():
        rows, idx = select(thrust.present[:n])
        T = thrust.data[:n][rows]
        faulty = np.zeros(T.shape, dtype=bool)
        if diag is not None:
            # Red where the monitor diagnoses a fault (class ≠ normal) at that step.
            faulty = diag.present[:n][rows, None] & (diag.data[:n][rows] != 0)
        out.append(thrust_columns(vehicle, T, faulty, force_scale, idx))
    n_thr = len(vehicle.thruster_names)
    if last_class is None and n and (diag is None or not diag.present[0]):
        # No diagnosis at the first step: the sites in their normal marks from it.
        out.append(thruster_marks(vehicle, np.zeros((1, n_thr)), times[:1], steps[:1]))
        last_class = np.zeros(n_thr, dtype=int)
    if diag is not None and diag.present[:n].any():
        mask = diag.present[:n]
        cls = np.rint(diag.data[:n][mask]).astype(int)
        # Thruster marks at the first step (a diagnosis there) and wherever a class changes.
        prev = np.vstack([np.full((1, n_thr), -1) if last_class is None else last_class[None], cls[:-1]])
        rows = np.flatnonzero(np.any(cls != prev, axis=1))
        if len(rows):
            out.append(thruster_marks(vehicle, cls[rows], times[mask][rows], steps[mask][rows]))
        typ = buffers.get("typicality")
        typ_rows, quoted = (typ.data[:n][mask], typ.present[:n][mask]) if typ is not None else (None, None)
        change, last_class = diagnosis_changes(diag.data[:n][mask], typ_rows, last_class, vehicle.thruster_names,
                                               times[mask], steps[mask], quoted)
        if change is not None:
            out.append(change)
    return out, last_position, last_class
