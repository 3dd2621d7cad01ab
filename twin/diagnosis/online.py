"""The PFCM monitor in the closed loop (``twin.run``): one vehicle's telemetry
per control step → confirmed diagnoses → effectiveness for the allocator.

``update(t, telemetry)`` receives, per control step, a dict with
``voltage_V``, ``current_A``, ``speed_rps`` (1, 6) noisy telemetry of the
last control interval, ``supply_V`` (bus, V), ``command`` (6,) or (1, 6) the
command applied over that interval, ``inflow_mps`` (6,) or (1, 6), and
``expected_speed_rps``, ``expected_current_A``, ``expected_voltage_V``: a
healthy, noise-free thruster model run in parallel on the same commands and
inflow. The residuals are taken against that dynamic expectation (rotor
transients, command steps and reversals leave none), not against a steady
state. It returns ``twin.result.Event``s and keeps ``k``, ``classes`` (index
into FAULT_KINDS, −1 unknown) and ``typicality``, each (1, 6); ``k`` changes
only when a diagnosis is confirmed (``twin.diagnosis.monitor.Monitor``).
"""

from __future__ import annotations

import numpy as np

from twin.diagnosis.monitor import Monitor, synthetic_training_set, train_classifier
from twin.faults import FAULT_KINDS
from twin.result import Event
from twin.thruster import TelemetryNoise, ThrusterParams

#: Monitor settings of the loop (control steps of 0.1 s): a window of 1 s,
#: a class confirmed after 5 consecutive windows agree.
WINDOW = 10
CONFIRM = 5
#: Training samples per class of the synthetic bench campaign.
TRAINING_PER_CLASS = 300


def _row(x) -> np.ndarray:
    """The one vehicle's (6,) values of a (6,) or (1, 6) array."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 2:
        return a[0]
    return a if a.ndim < 2 else a.reshape(-1, a.shape[-1])[0]


class PfcmMonitor:
    """The PFCM monitor (``twin.diagnosis.monitor``) in the loop, one vehicle:
    telemetry of the last control interval with the command that produced
    it and the healthy model's response to it → confirmed diagnoses →
    effectiveness k for the allocator. The classifier is trained on
    synthetic labelled steady telemetry of the healthy and faulty thruster
    model (seeded) with the sensor noise of a window, as a bench campaign
    would; the detection test assumes ``noise`` (the bank's sensor noise)."""

    def __init__(self, params: ThrusterParams, seed: int, noise: TelemetryNoise = TelemetryNoise()):
        self.monitor = Monitor(params, trained_classifier(params, seed, noise), window=WINDOW, confirm=CONFIRM,
                               noise=noise)
        self.k = np.ones((1, 6))
        self.classes = np.zeros((1, 6), dtype=int)
        self.typicality = np.ones((1, 6))

    def update(self, t: float, telemetry) -> list[Event]:
        tel = telemetry
        supply = tel["supply_V"]
        supply = float(supply[0] if isinstance(supply, np.ndarray) and supply.ndim == 1 else np.ravel(supply)[0])
        expected = {}
        for key in ("expected_speed_rps", "expected_current_A", "expected_voltage_V", "inflow_mps"):
            if key in tel:
                expected[key] = _row(tel[key])
        events = self.monitor.update(t, _row(tel["command"]), supply, _row(tel["voltage_V"]), _row(tel["current_A"]),
                                     _row(tel["speed_rps"]), **expected)
        self.typicality[0] = self.monitor.typicalities()
        if events:  # the classes and k change only with a confirmed diagnosis
            self.k[0] = self.monitor.effectiveness()
            self.classes[0] = [FAULT_KINDS.index(c) if c in FAULT_KINDS else -1
                               for c in self.monitor.current_classes()]
        return [e.as_event() for e in events]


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
