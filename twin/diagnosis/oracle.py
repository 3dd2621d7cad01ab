"""Diagnoses that are not PFCM, for studies and comparisons: the oracle
(reads the injected faults) and none (fault-unaware). Both are loop
monitors (``twin.diagnosis.base.LoopMonitor``) for n vehicles."""

from __future__ import annotations

import numpy as np

from twin.diagnosis.effectiveness import remaining_fraction
from twin.faults import FAULT_KINDS, THRUSTER_NAMES
from twin.result import Event
from twin.thruster import ThrusterParams


class OracleMonitor:
    """Diagnosis that reads the injected faults (after ``latency_s``): the
    stand-in and the comparison for the PFCM monitor. ``severities(t)`` is
    the thruster bank's (n, 6, kinds); ``update`` keeps ``k`` (n, 6), the
    effectiveness, and returns diagnosis events (one vehicle only)."""

    def __init__(self, params: ThrusterParams, severities, n: int, latency_s: float = 0.0, supply_V: float = 12.5,
                 schedules=()):
        self.params, self.severities, self.latency = params, severities, float(latency_s)
        # Severities are constant outside each fault's [onset, onset + ramp]:
        # only look when a boundary was crossed or a ramp is under way.
        faults = [f for sch in schedules for f in sch.faults]
        self._bounds = sorted({f.onset_s for f in faults} | {f.onset_s + f.ramp_s for f in faults})
        self._ramps = [(f.onset_s, f.onset_s + f.ramp_s) for f in faults if f.ramp_s > 0]
        self._last_t = -np.inf
        self.supply_V = supply_V
        self.n = n
        self.k = np.ones((n, 6))
        self.classes = np.zeros((n, 6), dtype=int)
        self.typicality = np.ones((n, 6))  # the oracle is certain
        self._seen = np.zeros((n, 6, len(FAULT_KINDS)))

    def next_update_s(self, t: float) -> float:
        """The first time (s) from t on at which ``update`` can change anything:
        t itself while a ramp is under way, else the next boundary plus the latency."""
        tl = max(t - self.latency, 0.0)
        if any(a <= tl < b for a, b in self._ramps):
            return t
        return min((b for b in self._bounds if b > self._last_t), default=np.inf) + self.latency

    def update(self, t: float, telemetry=None) -> list[Event]:
        tl = max(t - self.latency, 0.0)
        crossed = any(self._last_t < b <= tl for b in self._bounds)
        ramping = any(a <= tl < b for a, b in self._ramps)
        self._last_t = tl
        if not (crossed or ramping):
            return []
        # Severities to 0.01: a ramped fault is re-diagnosed in 1 % steps.
        sev = np.round(self.severities(tl), 2)
        if np.array_equal(sev, self._seen):
            return []
        events = []
        for v, th in np.argwhere(np.any(sev != self._seen, axis=2)):
            kind_i = int(np.argmax(sev[v, th]))
            s = float(sev[v, th, kind_i])
            kind = FAULT_KINDS[kind_i] if s > 0 else "normal"
            self.classes[v, th] = FAULT_KINDS.index(kind)
            self.k[v, th] = remaining_fraction(self.params, kind, s, self.supply_V)
            if self.n == 1 and s > 0:
                events.append(Event(t, "diagnosis", THRUSTER_NAMES[th],
                                    f"oracle: {kind} severity {s:.2f} → effectiveness {self.k[v, th]:.2f}",
                                    fault_kind=kind, severity=s, effectiveness=float(self.k[v, th])))
        self._seen = sev
        return events


class FaultUnawareMonitor:
    """No diagnosis (``[diagnosis] kind = "none"``): the effectiveness ``k``
    (n, 6) stays 1 for every thruster whatever the injected faults, so the
    allocation ignores them; raises no events."""

    def __init__(self, n: int):
        self.n = n
        self.k = np.ones((n, 6))
        self.classes = np.zeros((n, 6), dtype=int)
        self.typicality = np.ones((n, 6))

    def next_update_s(self, t: float) -> float:
        """Never: the effectiveness stays 1."""
        return np.inf

    def update(self, t: float, telemetry=None) -> list[Event]:
        return []
