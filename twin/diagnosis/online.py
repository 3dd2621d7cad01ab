"""The PFCM monitor in the closed loop (``twin.run``): n vehicles' telemetry
per control step → confirmed diagnoses → effectiveness for the allocator.

``update(t, telemetry)`` receives, per control step, a dict with
``voltage_V``, ``current_A``, ``speed_rps`` (n, 6) noisy telemetry of the
last control interval, ``supply_V`` (n,) (bus, V), ``command`` (n, 6) the
command applied over that interval, ``inflow_mps`` (6,) or (n, 6), and
``expected_speed_rps``, ``expected_current_A``, ``expected_voltage_V``: a
healthy, noise-free thruster model run in parallel on the same commands and
inflow. The residuals are taken against that dynamic expectation (rotor
transients, command steps and reversals leave none), not against a steady
state. It returns ``twin.result.Event``s and keeps ``k``, ``classes`` (index
into FAULT_KINDS, −1 unknown) and ``typicality``, each (n, 6); ``k`` changes
only when a diagnosis is confirmed (``twin.diagnosis.monitor.Monitor``).
"""

from __future__ import annotations

import numpy as np

from twin.diagnosis.monitor import (EXPECT_GIVEN, EXPECT_RESCALED, EXPECT_STEADY, Monitor, synthetic_training_set,
                                    train_classifier)
from twin.errors import DataError
from twin.faults import FAULT_KINDS
from twin.result import Event
from twin.thruster import TelemetryNoise, ThrusterParams

#: Monitor settings of the loop (control steps of 0.1 s): a window of 1 s,
#: a class confirmed after 5 consecutive windows agree.
WINDOW = 10
CONFIRM = 5
#: Training samples per class of the synthetic bench campaign.
TRAINING_PER_CLASS = 300


def _flat(x, n: int) -> np.ndarray:
    """The (n·6,) values, vehicle by vehicle, of a (6,) or (n, 6) array."""
    if type(x) is np.ndarray and x.size == 6 * n and x.dtype == np.float64:
        return x.reshape(-1)
    a = np.asarray(x, dtype=float)
    return a.reshape(-1) if a.size == 6 * n else np.broadcast_to(a, (n, 6)).reshape(-1)


class PfcmMonitor:
    """The PFCM monitor (``twin.diagnosis.monitor``) in the loop, n vehicles
    (one ``Monitor`` over their 6 n thrusters, vehicle by vehicle):
    telemetry of the last control interval with the command that produced
    it and the healthy model's response to it → confirmed diagnoses →
    effectiveness k for the allocator. The classifier is trained on
    synthetic labelled steady telemetry of the healthy and faulty thruster
    model (seeded) with the sensor noise of a window, as a bench campaign
    would; the detection test assumes ``noise`` (the bank's sensor noise).
    Events are raised for one vehicle only (n = 1)."""

    def __init__(self, params: ThrusterParams, seed: int, noise: TelemetryNoise = TelemetryNoise(), n: int = 1):
        self.n = int(n)
        self.monitor = Monitor(params, trained_classifier(params, seed, noise), window=WINDOW, confirm=CONFIRM,
                               noise=noise, n_thrusters=6 * self.n)
        self.k = np.ones((self.n, 6))
        self.classes = np.zeros((self.n, 6), dtype=int)
        self.typicality = np.ones((self.n, 6))

    def update(self, t: float, telemetry) -> list[Event]:
        tel, n = telemetry, self.n
        supply = tel["supply_V"]  # per vehicle, or one for all
        if type(supply) is not np.ndarray or supply.ndim != 1 or supply.size != n or supply.dtype != np.float64:
            supply = np.asarray(supply, dtype=float).reshape(-1)
            if supply.size not in (1, n):
                raise DataError(f"telemetry supply_V has {supply.size} values; expected one per vehicle ({n})")
            supply = np.full(n, supply[0]) if supply.size == 1 else supply
        if "expected_speed_rps" in tel and "expected_current_A" in tel:
            n_hat, i_hat = _flat(tel["expected_speed_rps"], n), _flat(tel["expected_current_A"], n)
            v_hat = tel.get("expected_voltage_V")
            expect = EXPECT_GIVEN if v_hat is None else EXPECT_RESCALED
            v_hat = n_hat if v_hat is None else _flat(v_hat, n)
        else:
            n_hat = i_hat = v_hat = supply
            expect = EXPECT_STEADY
        inflow = _flat(tel["inflow_mps"], n) if "inflow_mps" in tel else np.zeros(6 * n)
        events = self.monitor.update_arrays(t, _flat(tel["command"], n), supply, _flat(tel["voltage_V"], n),
                                            _flat(tel["current_A"], n), _flat(tel["speed_rps"], n), inflow, n_hat,
                                            i_hat, v_hat, expect)
        return self.after_update(events)

    def after_update(self, events) -> list[Event]:
        """``typicality``, and with confirmed diagnoses (the ``Monitor``'s
        events) ``k`` and ``classes``, from the monitor's state; the loop's events."""
        n = self.n
        self.typicality[:] = self.monitor._typicality.reshape(n, 6)
        if events:  # the classes and k change only with a confirmed diagnosis
            self.k[:] = self.monitor.effectiveness().reshape(n, 6)
            self.classes[:] = np.array([FAULT_KINDS.index(c) if c in FAULT_KINDS else -1
                                        for c in self.monitor.current_classes()]).reshape(n, 6)
        return [e.as_event() for e in events] if n == 1 else []


_CLASSIFIERS: dict = {}


def trained_classifier(params: ThrusterParams, seed: int, noise: TelemetryNoise = TelemetryNoise()):
    """The loop's classifier (cached per parameters, seed and noise): PFCM
    on ``synthetic_training_set`` with the noise of a WINDOW-sample mean."""
    key = (params, seed, noise)
    if key not in _CLASSIFIERS:
        f = 1.0 / np.sqrt(WINDOW)
        window_noise = TelemetryNoise(noise.voltage_V * f, noise.current_A * f, noise.speed_rps * f)
        tr = synthetic_training_set(params, np.random.default_rng(seed), n_per_class=TRAINING_PER_CLASS,
                                    noise=window_noise)
        _CLASSIFIERS[key] = train_classifier(params, tr["command"], tr["voltage_V"], tr["current_A"], tr["speed_rps"],
                                             tr["label"], inflow_mps=tr["inflow_mps"])
    return _CLASSIFIERS[key]
