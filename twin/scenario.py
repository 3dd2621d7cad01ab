"""Scenario files: TOML → validated, frozen dataclasses.

Every error names its key (``[current] max_speed_mps``) and how to fix it;
unknown keys are errors with the nearest valid key suggested. Relative
paths in a scenario (the MJCF, a tuned-parameters file, the recording) are
resolved against the scenario file's folder.

A scenario file (see ``scenarios/*.toml``)::

    name = "sine"                 # optional, default: the file's stem
    description = "..."
    seed = 1

    [vehicle]     mjcf = "../mjcf/scene.xml"
    [simulation]  engine = "mujoco" | "analytic"; physics_dt_s; control_dt_s;
                  time_limit_s; stop = "end_of_path" | "time_limit"
    [initial]     position_m = [x, y, z] (NED); euler_deg = [φ, θ, ψ];
                  velocity_mps = [u, v, w] (FRD)
    [path]        kind = "sine" | "circle" | "rectangle" | "waypoints" | "obstacles";
                  depth_m; waypoints = [[x, y], ...]; lead_in = [x, y] (circle,
                  rectangle: a straight lead-in from the start position);
                  start = [x, y]; target = [x, y]; obstacles = [[x, y, r], ...]
                  or "seed"; clearance_m
    [mission]     speed_mps (over ground)
    [current]     kind = "none" | "uniform" | "uniform_random" | "gauss_markov" |
                  "depth_profile"; speed_mps; direction_deg; max_speed_mps; ...
    [[faults]]    kind; thruster = "F1".."F6"; severity; onset_s; ramp_s
    [controller]  kind = "traditional" | "tuned" | "file"; params_file;
                  speed_reference = "ground" | "water" (see twin.run)
    [diagnosis]   kind = "oracle" | "pfcm" | "none" (fault-unaware: effectiveness
                  stays 1, the faults are still injected); latency_s
    [recording]   enabled; out; flush_every (control steps between two writes
                  of a file; unset: the recorder's default)
"""

from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from twin.control.stack import SPEED_REFERENCES  # what the speed loops track
from twin.current import DepthProfileCurrent, GaussMarkovCurrent, UniformCurrent
from twin.errors import FaultError, ScenarioError
from twin.faults import Fault, FaultSchedule, thruster_index
from twin.paths import (DEFAULT_CLEARANCE_M, Obstacle, circle_path, plan_path, rectangle_path, seed_obstacle_field,
                        sine_path, waypoint_path)
from twin.resources import DEFAULT_MJCF, SCENARIO_DIR, find_scenario, output_path

ENGINES = ("mujoco", "analytic")
STOPS = ("end_of_path", "time_limit")
PATH_KINDS = ("sine", "circle", "rectangle", "waypoints", "obstacles")
CURRENT_KINDS = ("none", "uniform", "uniform_random", "gauss_markov", "depth_profile")
CONTROLLER_KINDS = ("traditional", "tuned", "file")
DIAGNOSIS_KINDS = ("oracle", "pfcm", "none")


# --------------------------------------------------------------------------- readers


class _Table:
    """One TOML table being read: tracks the keys used so leftovers are errors."""

    def __init__(self, data: dict, where: str, valid: tuple[str, ...]):
        if not isinstance(data, dict):
            raise ScenarioError(f"{where or 'the scenario'} must be a table, got {type(data).__name__}")
        self.data, self.where, self.valid = data, where, valid
        for key in data:
            if key not in valid:
                near = difflib.get_close_matches(key, valid, n=1)
                hint = f"; did you mean {near[0]!r}?" if near else f"; valid keys: {', '.join(valid)}"
                raise ScenarioError(f"unknown key {self._name(key)}{hint}")

    def _name(self, key: str) -> str:
        return f"{self.where} {key}" if self.where else key

    def has(self, key: str) -> bool:
        return key in self.data

    def number(self, key: str, default=None, *, positive=False, nonnegative=False, integer=False) -> float:
        if key not in self.data:
            if default is None:
                raise ScenarioError(f"missing key {self._name(key)}")
            return default
        v = self.data[key]
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"{self._name(key)} must be a number, got {v!r}")
        if integer and not isinstance(v, int):
            raise ScenarioError(f"{self._name(key)} must be an integer, got {v!r}")
        if not math.isfinite(v):
            raise ScenarioError(f"{self._name(key)} must be finite, got {v!r}")
        if positive and v <= 0:
            raise ScenarioError(f"{self._name(key)} must be > 0, got {v!r}")
        if nonnegative and v < 0:
            raise ScenarioError(f"{self._name(key)} must be ≥ 0, got {v!r}")
        return v

    def string(self, key: str, default=None, choices: tuple[str, ...] | None = None) -> str:
        if key not in self.data:
            if default is None:
                raise ScenarioError(f"missing key {self._name(key)}" + (f" (one of {', '.join(choices)})" if choices else ""))
            return default
        v = self.data[key]
        if not isinstance(v, str):
            raise ScenarioError(f"{self._name(key)} must be a string, got {v!r}")
        if choices is not None and v not in choices:
            near = difflib.get_close_matches(v, choices, n=1)
            hint = f"; did you mean {near[0]!r}?" if near else ""
            raise ScenarioError(f"{self._name(key)} = {v!r} is not one of {', '.join(choices)}{hint}")
        return v

    def boolean(self, key: str, default: bool) -> bool:
        v = self.data.get(key, default)
        if not isinstance(v, bool):
            raise ScenarioError(f"{self._name(key)} must be true or false, got {v!r}")
        return v

    def vector(self, key: str, size: int | None, default=None) -> tuple[float, ...]:
        if key not in self.data:
            if default is None:
                raise ScenarioError(f"missing key {self._name(key)}")
            return tuple(default)
        v = self.data[key]
        if not isinstance(v, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
            raise ScenarioError(f"{self._name(key)} must be a list of numbers, got {v!r}")
        if size is not None and len(v) != size:
            raise ScenarioError(f"{self._name(key)} must have {size} numbers, got {len(v)}")
        if not all(math.isfinite(x) for x in v):
            raise ScenarioError(f"{self._name(key)} must be finite, got {v!r}")
        return tuple(float(x) for x in v)

    def points(self, key: str, width: int) -> tuple[tuple[float, ...], ...]:
        v = self.data.get(key)
        if not isinstance(v, list) or not v:
            raise ScenarioError(f"{self._name(key)} must be a non-empty list of [{', '.join('xyr'[:width])}] lists")
        out = []
        for i, p in enumerate(v):
            if not (isinstance(p, list) and len(p) == width and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in p)):
                raise ScenarioError(f"{self._name(key)}[{i}] must be {width} finite numbers, got {p!r}")
            out.append(tuple(float(x) for x in p))
        return tuple(out)

    def table(self, key: str) -> dict:
        v = self.data.get(key, {})
        if not isinstance(v, dict):
            raise ScenarioError(f"[{key}] must be a table, got {type(v).__name__}")
        return v


def _file(base: Path, value: str, what: str, must_exist: bool = True) -> Path:
    p = Path(value)
    if not p.is_absolute():
        p = (base / p).resolve()
    if must_exist and not p.is_file():
        raise ScenarioError(f"{what} file {value!r} not found (looked at {p}); fix the path, relative to the scenario file")
    return p


# --------------------------------------------------------------------------- the dataclasses


@dataclass(frozen=True)
class SimulationSpec:
    engine: str = "mujoco"
    physics_dt_s: float = 0.005
    control_dt_s: float = 0.1
    time_limit_s: float = 600.0
    stop: str = "end_of_path"

    @property
    def physics_steps_per_control(self) -> int:
        return int(round(self.control_dt_s / self.physics_dt_s))


@dataclass(frozen=True)
class InitialState:
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    euler_deg: tuple[float, float, float] = (0.0, 0.0, 0.0)
    velocity_mps: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def eta(self) -> np.ndarray:
        return np.array(self.position_m + tuple(np.deg2rad(self.euler_deg)))

    @property
    def nu(self) -> np.ndarray:
        return np.array(self.velocity_mps + (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class PathSpec:
    kind: str
    depth_m: float = 2.0
    waypoints: tuple[tuple[float, ...], ...] = ()
    lead_in: tuple[float, ...] | None = None
    start: tuple[float, ...] = (0.0, 0.0)
    target: tuple[float, ...] = (100.0, 100.0)
    obstacles: tuple[tuple[float, ...], ...] | str = "seed"
    clearance_m: float | None = None

    def build(self):
        """The ``twin.paths.Path`` (and the obstacles, (x, y, r) tuples) this spec names."""
        if self.kind == "sine":
            return sine_path(self.depth_m), ()
        if self.kind == "circle":
            return circle_path(self.depth_m, lead_in=self.lead_in), ()
        if self.kind == "rectangle":
            rect = rectangle_path(self.depth_m)
            if self.lead_in is None:
                return rect, ()
            # Like the circle's: guided from the start position to the start tracking point.
            return waypoint_path(np.vstack([self.lead_in, rect.points]), self.depth_m, "rectangle"), ()
        if self.kind == "waypoints":
            return waypoint_path(np.array(self.waypoints), self.depth_m), ()
        if self.obstacles == "seed":
            field_ = seed_obstacle_field()
            obstacles = field_.obstacles
            start, target = field_.start, field_.target
            clearance = field_.clearance if self.clearance_m is None else self.clearance_m
        else:
            obstacles = tuple(Obstacle(*o) for o in self.obstacles)
            start, target = self.start, self.target
            clearance = DEFAULT_CLEARANCE_M if self.clearance_m is None else self.clearance_m
        path = plan_path(start, target, obstacles, clearance, depth=self.depth_m)
        return path, tuple((o.x, o.y, o.radius) for o in obstacles)


@dataclass(frozen=True)
class CurrentSpec:
    kind: str = "none"
    speed_mps: float = 0.0
    direction_deg: float = 0.0
    max_speed_mps: float = 0.08
    min_speed_mps: float = 0.0
    time_constant_s: float = 300.0
    sigma: float = 0.002
    direction_sigma: float = 0.01
    seabed_depth_m: float = 30.0

    def build(self, rng: np.random.Generator):
        """The ``twin.current`` field; random draws come from ``rng``."""
        if self.kind == "none":
            return UniformCurrent()
        if self.kind == "uniform":
            return UniformCurrent.from_speed_direction(self.speed_mps, np.deg2rad(self.direction_deg))
        if self.kind == "uniform_random":
            return UniformCurrent.random(rng, self.max_speed_mps, self.min_speed_mps)
        if self.kind == "gauss_markov":
            return GaussMarkovCurrent(
                self.speed_mps, rng, time_constant_s=self.time_constant_s, sigma=self.sigma,
                min_speed_mps=self.min_speed_mps, max_speed_mps=self.max_speed_mps,
                direction_rad=np.deg2rad(self.direction_deg), direction_sigma=self.direction_sigma,
            )
        return DepthProfileCurrent(self.speed_mps, np.deg2rad(self.direction_deg), self.seabed_depth_m)


@dataclass(frozen=True)
class ControllerSpec:
    kind: str = "traditional"
    params_file: Path | None = None
    speed_reference: str = "water"


@dataclass(frozen=True)
class DiagnosisSpec:
    kind: str = "oracle"
    latency_s: float = 0.0


@dataclass(frozen=True)
class RecordingSpec:
    enabled: bool = True
    out: Path | None = None
    flush_every: int | None = None  # None: twin.record.Recorder's default


@dataclass(frozen=True)
class Scenario:
    name: str
    source: Path | None
    description: str = ""
    seed: int = 0
    mjcf: Path = DEFAULT_MJCF
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    initial: InitialState = field(default_factory=InitialState)
    path: PathSpec = field(default_factory=lambda: PathSpec("sine"))
    speed_mps: float = 0.15
    current: CurrentSpec = field(default_factory=CurrentSpec)
    faults: FaultSchedule = field(default_factory=FaultSchedule)
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    diagnosis: DiagnosisSpec = field(default_factory=DiagnosisSpec)
    recording: RecordingSpec = field(default_factory=RecordingSpec)

    def recording_path(self) -> Path:
        return self.recording.out if self.recording.out is not None else output_path("recordings", f"{self.name}.rrd")


TOP_KEYS = ("name", "description", "seed", "vehicle", "simulation", "initial", "path", "mission",
            "current", "faults", "controller", "diagnosis", "recording")


def read_toml(path: str | Path, what: str = "scenario") -> dict:
    """A TOML file as a dict; ScenarioError (one line, with the line and
    column of a syntax error) if it is missing, unreadable or malformed.
    ``what`` names the file's role in the message."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise ScenarioError(f"{what} file {str(path)!r} not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{what} file {str(path)!r} cannot be read: {exc.__class__.__name__}") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{what} file {str(path)!r} is not valid TOML: {exc}") from None


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file, or the packaged scenario of that
    name (``"sine"``); ScenarioError names what is wrong."""
    path = find_scenario(path)
    data = read_toml(path, "scenario")
    return parse_scenario(data, base=path.resolve().parent, name=path.stem, source=path.resolve())


def parse_scenario(data: dict, base: Path = SCENARIO_DIR, name: str = "scenario", source: Path | None = None) -> Scenario:
    top = _Table(data, "", TOP_KEYS)
    name = top.string("name", name)
    description = top.string("description", "")
    seed = int(top.number("seed", 0, nonnegative=True, integer=True))

    veh = _Table(top.table("vehicle"), "[vehicle]", ("mjcf",))
    mjcf = _file(base, veh.string("mjcf"), "[vehicle] mjcf") if veh.has("mjcf") else DEFAULT_MJCF

    s = _Table(top.table("simulation"), "[simulation]", ("engine", "physics_dt_s", "control_dt_s", "time_limit_s", "stop"))
    sim = SimulationSpec(
        engine=s.string("engine", "mujoco", ENGINES),
        physics_dt_s=s.number("physics_dt_s", 0.005, positive=True),
        control_dt_s=s.number("control_dt_s", 0.1, positive=True),
        time_limit_s=s.number("time_limit_s", 600.0, positive=True),
        stop=s.string("stop", "end_of_path", STOPS),
    )
    ratio = sim.control_dt_s / sim.physics_dt_s
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ScenarioError(
            f"[simulation] control_dt_s = {sim.control_dt_s} is not a whole multiple of physics_dt_s = {sim.physics_dt_s}"
        )

    i = _Table(top.table("initial"), "[initial]", ("position_m", "euler_deg", "velocity_mps"))
    initial = InitialState(
        position_m=i.vector("position_m", 3, (0.0, 0.0, 0.0)),
        euler_deg=i.vector("euler_deg", 3, (0.0, 0.0, 0.0)),
        velocity_mps=i.vector("velocity_mps", 3, (0.0, 0.0, 0.0)),
    )

    p = _Table(top.table("path"), "[path]", ("kind", "depth_m", "waypoints", "lead_in", "start", "target", "obstacles", "clearance_m"))
    kind = p.string("kind", None, PATH_KINDS)
    obstacles: tuple | str = "seed"
    if kind == "obstacles" and p.has("obstacles"):
        obstacles = "seed" if p.data["obstacles"] == "seed" else p.points("obstacles", 3)
    path_spec = PathSpec(
        kind=kind,
        depth_m=p.number("depth_m", 2.0, nonnegative=True),
        waypoints=p.points("waypoints", 2) if kind == "waypoints" else (),
        lead_in=p.vector("lead_in", 2) if p.has("lead_in") else None,
        start=p.vector("start", 2, (0.0, 0.0)),
        target=p.vector("target", 2, (100.0, 100.0)),
        obstacles=obstacles,
        clearance_m=p.number("clearance_m", None, nonnegative=True) if p.has("clearance_m") else None,
    )

    m = _Table(top.table("mission"), "[mission]", ("speed_mps",))
    speed = m.number("speed_mps", 0.15, positive=True)

    c = _Table(top.table("current"), "[current]", ("kind", "speed_mps", "direction_deg", "max_speed_mps", "min_speed_mps",
                                                  "time_constant_s", "sigma", "direction_sigma", "seabed_depth_m"))
    current = CurrentSpec(
        kind=c.string("kind", "none", CURRENT_KINDS),
        speed_mps=c.number("speed_mps", 0.0, nonnegative=True),
        direction_deg=c.number("direction_deg", 0.0),
        max_speed_mps=c.number("max_speed_mps", 0.08, nonnegative=True),
        min_speed_mps=c.number("min_speed_mps", 0.0, nonnegative=True),
        time_constant_s=c.number("time_constant_s", 300.0, positive=True),
        sigma=c.number("sigma", 0.002, nonnegative=True),
        direction_sigma=c.number("direction_sigma", 0.01, nonnegative=True),
        seabed_depth_m=c.number("seabed_depth_m", 30.0, positive=True),
    )
    if current.min_speed_mps > current.max_speed_mps:
        raise ScenarioError(f"[current] min_speed_mps {current.min_speed_mps} exceeds max_speed_mps {current.max_speed_mps}")
    if current.kind == "gauss_markov" and not (current.min_speed_mps <= current.speed_mps <= current.max_speed_mps):
        raise ScenarioError("[current] speed_mps (the Gauss–Markov mean) must lie within [min_speed_mps, max_speed_mps]")

    faults_data = data.get("faults", [])
    if not isinstance(faults_data, list):
        raise ScenarioError("faults must be an array of tables: write each fault as [[faults]]")
    faults = []
    for k, fd in enumerate(faults_data):
        f = _Table(fd, f"[[faults]] #{k + 1}", ("kind", "thruster", "severity", "onset_s", "ramp_s"))
        try:
            th = f.data.get("thruster")
            if th is None:
                raise ScenarioError(f"missing key [[faults]] #{k + 1} thruster (F1..F6)")
            faults.append(Fault(
                kind=f.string("kind"),
                thruster=thruster_index(th),
                severity=f.number("severity", 1.0),
                onset_s=f.number("onset_s", 0.0),
                ramp_s=f.number("ramp_s", 0.0),
            ))
        except FaultError as exc:
            raise ScenarioError(f"[[faults]] #{k + 1}: {exc}") from None

    ct = _Table(top.table("controller"), "[controller]", ("kind", "params_file", "speed_reference"))
    ckind = ct.string("kind", "traditional", CONTROLLER_KINDS)
    speed_reference = ct.string("speed_reference", "water", SPEED_REFERENCES)
    params_file = None
    if ckind == "file":
        params_file = _file(base, ct.string("params_file"), "[controller] params_file")
    elif ct.has("params_file"):
        raise ScenarioError("[controller] params_file is only read with kind = \"file\"")
    controller = ControllerSpec(ckind, params_file, speed_reference)

    d = _Table(top.table("diagnosis"), "[diagnosis]", ("kind", "latency_s"))
    diagnosis = DiagnosisSpec(d.string("kind", "oracle", DIAGNOSIS_KINDS), d.number("latency_s", 0.0, nonnegative=True))

    r = _Table(top.table("recording"), "[recording]", ("enabled", "out", "flush_every"))
    recording = RecordingSpec(
        enabled=r.boolean("enabled", True),
        out=_file(base, r.string("out"), "[recording] out", must_exist=False) if r.has("out") else None,
        flush_every=int(r.number("flush_every", positive=True, integer=True)) if r.has("flush_every") else None,
    )

    return Scenario(
        name=name, source=source, description=description, seed=seed, mjcf=mjcf, simulation=sim,
        initial=initial, path=path_spec, speed_mps=speed, current=current, faults=FaultSchedule(tuple(faults)),
        controller=controller, diagnosis=diagnosis, recording=recording,
    )
