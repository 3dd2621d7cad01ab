"""The monitor interface the closed loop uses (``typing.Protocol``).

Per control step the loop calls ``update(t, telemetry)`` with a dict of
(n, 6) arrays — ``voltage_V``, ``current_A``, ``speed_rps`` (noisy
telemetry of the last control interval), ``command`` (normalised, the
command that produced it), ``inflow_mps`` (axial, m/s), ``supply_V`` (n,)
and, for the PFCM monitor, the healthy model's ``expected_*`` — and gets
the diagnosis events back. It then reads ``k`` (n, 6), the effectiveness
the allocation uses, ``classes`` (n, 6) indices into ``FAULT_KINDS`` (−1
unknown) and ``typicality`` (n, 6).

A monitor may also declare ``next_update_s(t)``, the first time from t on
at which ``update`` can change anything: the compiled loop then calls it
only from that time on (without it, at every step). The PFCM monitor runs
inside the compiled loop (``twin.loop``).

Implementations: ``twin.diagnosis.online.PfcmMonitor`` (the seed's PFCM,
one vehicle), ``twin.diagnosis.oracle.OracleMonitor`` and
``FaultUnawareMonitor``.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np

from twin.result import Event


@runtime_checkable
class LoopMonitor(Protocol):
    k: np.ndarray
    classes: np.ndarray
    typicality: np.ndarray

    def update(self, t: float, telemetry: dict) -> list[Event]: ...
