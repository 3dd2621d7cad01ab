"""The seed's Table 2: three controllers paired on the same random currents.

Methods:

* ``tuned`` — the CPSO-tuned fuzzy controller (a tuned-parameters file),
  with the scenario's diagnosis;
* ``traditional`` — the hand-set membership means, same diagnosis;
* ``fault_unaware`` — the tuned controller with no diagnosis
  (``[diagnosis] kind = "none"``): the allocation keeps every thruster's
  effectiveness at 1 while the fault is still injected in the thruster bank.

Currents: N draws, speed uniform in the scenario's ``[current]``
``min_speed_mps``–``max_speed_mps`` (m/s), direction uniform, from ``seed``;
each replaces the scenario's current as a uniform field. The tuner's worst
case (the tuned file's ``[provenance] worst_case_current_mps``, NED m/s),
when present, is flown as one more current. Every method flies every current
with the scenario's faults.

Per method: path length (m), mean |e| (seed Eq. 18), std of |e| and max |e|
(m), each the mean over the N draws of the run's figure; the completion rate
(fraction of the draws whose run completed); and the worst-case mean |e| (the
largest over the draws and the tuner's worst case). Overall: the draws on
which the tuned controller's mean |e| is below the traditional's, and the
surrogate gap — the mean |analytic batch prediction (the tuner's objective,
its coarse steps) − engine figure| of the tuned controller's mean |e| (m).

Each method's runs are one batch (``twin.run.run_batch_errors``): on MuJoCo
a fleet model of one vehicle per current, stepped in one call (each vehicle
as its own run would fly, to round-off; with PFCM the sensor noise is drawn
for the batch, so a draw's noise differs from its single run's).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from twin.errors import ParameterError, ScenarioError
from twin.resources import CONTROLLER_DIR
from twin.scenario import ENGINES, ControllerSpec, CurrentSpec, DiagnosisSpec, read_toml
from twin.control.tuned import DEFAULT_TUNED_FILE, load_tuned_params
from twin.current import BatchUniformCurrent, horizontal_velocity
from twin.run import run_batch_errors
from twin.tuning import TuningSettings, tuning_scenario

METHODS = ("tuned", "traditional", "fault_unaware")
METRICS = ("path_length_m", "mean_error_m", "std_error_m", "max_error_m")

# The seed's reported figures (m), by scenario-name prefix: Table 2 for the
# obstacle case ("proposed" is the tuned controller), the mean |e| of the
# other cases.
SEED_FIGURES = {
    "obstacles": {
        "tuned": {"path_length_m": 150.54, "mean_error_m": 0.78, "std_error_m": 0.18},
        "traditional": {"path_length_m": 152.71, "mean_error_m": 0.92, "std_error_m": 0.22},
    },
    "sine": {"tuned": {"mean_error_m": 0.27}},
    "circle": {"tuned": {"mean_error_m": 0.59}},
    "rectangle": {"tuned": {"mean_error_m": 0.81}},
}


def seed_figures(name: str) -> dict | None:
    """The seed's figures for a scenario whose name starts with a case's name, else None."""
    for case, figures in SEED_FIGURES.items():
        if name.startswith(case):
            return figures
    return None


def tuned_file_for(scenario) -> Path:
    """The tuned-parameters file a comparison uses: the scenario's own
    (``[controller] kind = "file"``, or the shipped file for ``"tuned"``),
    else the packaged ``controllers/<name>.toml``."""
    if scenario.controller.kind == "file":
        return scenario.controller.params_file
    if scenario.controller.kind == "tuned":
        return DEFAULT_TUNED_FILE
    p = CONTROLLER_DIR / f"{scenario.name}.toml"
    if not p.is_file():
        raise ScenarioError(f"no tuned parameters for {scenario.name!r}: run `twin tune` and pass --tuned FILE "
                            f"(looked for {p})")
    return p


def worst_case_current(path: Path) -> np.ndarray | None:
    """The tuner's worst current (NED m/s, 3) from a tuned-parameters file, or None."""
    prov = read_toml(path, "tuned-parameters").get("provenance", {})
    v = prov.get("worst_case_current_mps") if isinstance(prov, dict) else None
    if v is None:
        return None
    if not (isinstance(v, list) and len(v) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)):
        raise ScenarioError(f"tuned-parameters file {str(path)!r}: [provenance] worst_case_current_mps must be "
                            f"3 finite numbers (NED m/s), got {v!r}")
    return np.asarray(v, dtype=float)


def draw_currents(current: CurrentSpec, draws: int, seed: int) -> np.ndarray:
    """(draws, 3) NED currents (m/s): speed uniform in [min_speed_mps,
    max_speed_mps], direction uniform in [−π, π) from north, no vertical part."""
    lo, hi = current.min_speed_mps, current.max_speed_mps
    if lo > hi:
        raise ScenarioError(f"[current] min_speed_mps {lo} exceeds max_speed_mps {hi}")
    rng = np.random.default_rng(seed)
    speeds = rng.uniform(lo, hi, draws)
    angles = rng.uniform(-np.pi, np.pi, draws)
    return horizontal_velocity(speeds, angles).reshape(draws, 3)


def method_scenarios(scenario, tuned_path: Path) -> dict:
    """The scenario as each method flies it (controller and diagnosis replaced)."""
    ref = scenario.controller.speed_reference
    tuned = ControllerSpec("file", Path(tuned_path), ref)
    return {
        "tuned": dataclasses.replace(scenario, controller=tuned),
        "traditional": dataclasses.replace(scenario, controller=ControllerSpec("traditional", None, ref)),
        "fault_unaware": dataclasses.replace(scenario, controller=tuned, diagnosis=DiagnosisSpec("none", 0.0)),
    }


def _check_options(scenario, draws, seed, engine, time_limit_s) -> None:
    if isinstance(draws, bool) or not isinstance(draws, (int, np.integer)) or draws < 1:
        raise ParameterError(f"--draws {draws!r} must be an integer ≥ 1")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"--seed {seed!r} must be an integer ≥ 0")
    if engine not in ENGINES:
        raise ParameterError(f"--engine {engine!r} is not one of {', '.join(ENGINES)}")
    if time_limit_s is not None and not (np.isfinite(time_limit_s) and time_limit_s > 0):
        raise ParameterError(f"time_limit_s {time_limit_s!r} must be > 0")
    cur = scenario.current
    if cur.min_speed_mps > cur.max_speed_mps:
        raise ScenarioError(f"[current] min_speed_mps {cur.min_speed_mps} exceeds max_speed_mps {cur.max_speed_mps}")


def _run_method(sc, currents, labels, method, engine, time_limit_s, progress) -> list[dict]:
    """One row per current: the run's Eq. 18 figures and whether it completed,
    all currents flown in one batch (``twin.run.run_batch_errors``; on MuJoCo
    a fleet model, one vehicle per current)."""
    r = run_batch_errors(sc, n=len(currents), current=BatchUniformCurrent(currents), time_limit_s=time_limit_s,
                         engine=engine)
    rows = []
    for i in range(len(currents)):
        rows.append({"path_length_m": float(r["path_length_m"][i]), "mean_error_m": float(r["mean_error_m"][i]),
                     "std_error_m": float(r["std_error_m"][i]), "max_error_m": float(r["max_abs_error_m"][i]),
                     "completed": bool(r["completed"][i])})
        if progress is not None:
            progress(labels[i], method, rows[-1])
    return rows


def compare(scenario, tuned_path: Path, *, draws: int = 4, seed: int = 0, engine: str = "mujoco",
            progress=None, time_limit_s: float | None = None) -> dict:
    """See the module docstring; returns the ``--json`` object of ``twin compare``.

    ``progress(label, method, row)`` is called once per finished run;
    ``time_limit_s`` caps every run's simulated time (s). Bad options raise
    ``InputError`` subclasses."""

    _check_options(scenario, draws, seed, engine, time_limit_s)
    tuned_path = Path(tuned_path)
    tuned_params = load_tuned_params(tuned_path)
    worst = worst_case_current(tuned_path)
    currents = draw_currents(scenario.current, draws, seed)
    labels = [f"draw {i + 1}" for i in range(draws)]
    if worst is not None:
        currents = np.vstack([currents, worst])
        labels.append("tuner's worst case")
    limit = scenario.simulation.time_limit_s if time_limit_s is None else min(scenario.simulation.time_limit_s,
                                                                              time_limit_s)
    runs = {m: _run_method(sc, currents, labels, m, engine, limit, progress)
            for m, sc in method_scenarios(scenario, tuned_path).items()}

    # The tuner's prediction for the same currents (its coarse batch settings).
    sc = tuning_scenario(scenario, TuningSettings(horizon_s=limit))
    means = np.tile(np.asarray(tuned_params.means), (len(currents), 1))
    pred = run_batch_errors(sc, n=len(currents), current=BatchUniformCurrent(currents), fuzzy_means=means,
                            time_limit_s=limit)
    engine_figure = np.array([row["mean_error_m"] for row in runs["tuned"]])

    methods = {}
    for m, rows in runs.items():
        arr = {k: np.array([row[k] for row in rows]) for k in METRICS}
        methods[m] = {k: float(arr[k][:draws].mean()) for k in METRICS}
        methods[m]["completion_rate"] = float(np.mean([row["completed"] for row in rows[:draws]]))
        methods[m]["worst_case_mean_error_m"] = float(arr["mean_error_m"].max())
    wins = sum(runs["tuned"][i]["mean_error_m"] < runs["traditional"][i]["mean_error_m"] for i in range(draws))
    return {
        "scenario": scenario.name,
        "engine": engine,
        "draws": draws,
        "tuned_wins": int(wins),
        "surrogate_gap_m": float(np.mean(np.abs(pred["mean_error_m"] - engine_figure))),
        "methods": methods,
        "seed": seed,
        "tuned_file": str(tuned_path),
        "current_speed_range_mps": [scenario.current.min_speed_mps, scenario.current.max_speed_mps],
        "currents_mps": currents.tolist(),
        "labels": labels,
        "runs": runs,
        "analytic_prediction_m": pred["mean_error_m"].tolist(),
        "seed_figures": seed_figures(scenario.name),
    }
