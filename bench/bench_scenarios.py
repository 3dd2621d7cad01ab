"""The seed's four cases end to end on the MuJoCo twin, with and without
recording, against bare MuJoCo stepping of the same physics steps, all
measured in the same run.

For each case: the closed loop without recording (the whole twin: PFCM
monitor, control stack, thruster bank, hydrodynamics), the same with a
recording, and the baseline — a Python loop of raw ``mujoco.mj_step`` on the
same model for as many physics steps as the run took. Printed: wall times,
real-time factors, the twin's time over the baseline's, the recording's
cost over the run without it, and the file size. Each ratio is printed from
wall time and from CPU time (``time.process_time``): on a shared machine the
other processes' load changes between the measurements, and the CPU time is
the code's own cost.

    python bench/bench_scenarios.py [sine circle rectangle obstacles]

Goals: the full sine without recording ≤ 2.5 × the baseline (over 1000 ×
real time), with recording ≤ 1.3 × the run without it.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import mujoco

from twin.record import Recorder
from twin.run import run_scenario
from twin.scenario import load_scenario
from twin.vehicle import load_model


def timed(f, *args, **kwargs):
    """f's result, its wall time and its CPU time (s)."""
    w0, c0 = time.perf_counter(), time.process_time()
    out = f(*args, **kwargs)
    return out, time.perf_counter() - w0, time.process_time() - c0


def bare_mj_step(model_path: Path, dt: float, steps: int) -> None:
    """``steps`` raw mj_step calls on the model at ``dt``."""
    m = load_model(model_path)
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    for _ in range(steps):
        mujoco.mj_step(m, d)


def record(scenario, out: Path, case: str) -> None:
    with Recorder(out, model=load_model(scenario.mjcf), recording_id=case) as rec:
        run_scenario(scenario, recorder=rec)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("cases", nargs="*", default=["sine", "circle", "rectangle", "obstacles"])
    args = ap.parse_args()
    print(f"{'case':<10s} {'sim s':>7s} {'steps':>8s} {'bare s':>7s} {'twin s':>7s} {'RTF':>7s} {'× bare':>7s} "
          f"{'cpu ×':>6s} {'rec s':>7s} {'rec ×':>6s} {'cpu ×':>6s} {'file MB':>8s} {'mean |e| m':>10s} {'done':>5s}")
    with tempfile.TemporaryDirectory() as tmp:
        for case in args.cases:
            scenario = load_scenario(case)
            sim = scenario.simulation
            run_scenario(scenario, time_limit_s=1.0)  # compiled core loaded, PFCM classifier trained
            r, twin, twin_cpu = timed(run_scenario, scenario)
            out = Path(tmp) / f"{case}.rrd"
            _, rec_wall, rec_cpu = timed(record, scenario, out, case)
            m = r.metrics
            steps = int(round((m["sim_time_s"] + sim.control_dt_s) / sim.physics_dt_s))
            _, bare, bare_cpu = timed(bare_mj_step, scenario.mjcf, sim.physics_dt_s, steps)
            print(f"{case:<10s} {m['sim_time_s']:7.0f} {steps:8d} {bare:7.2f} {twin:7.2f} {m['sim_time_s'] / twin:7.0f} "
                  f"{twin / bare:7.2f} {twin_cpu / bare_cpu:6.2f} {rec_wall:7.2f} {rec_wall / twin:6.2f} "
                  f"{rec_cpu / twin_cpu:6.2f} {out.stat().st_size / 1e6:8.1f} {m['mean_error_m']:10.3f} "
                  f"{str(m['completed']):>5s}")


if __name__ == "__main__":
    main()
