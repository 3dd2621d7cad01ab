"""The engine interface the closed loop drives (``typing.Protocol``).

An engine holds ``n`` vehicles (the MuJoCo twin: one, or a fleet model of
n; the analytic model: a batch) and advances them under held thruster forces. Shapes carry
the leading n whatever the engine, so the loop needs no adapter:

* ``reset(eta, nu)``: η (n, 6) NED position (m) and Euler angles (rad),
  ν (n, 6) FRD velocities (m/s, rad/s); a (6,) row is given to every vehicle;
* ``state() -> (eta, nu, R)``: η, ν (n, 6) and R = J1(η) (n, 3, 3), NED←FRD;
* ``set_thrust(f)``: thruster forces (n, 6) in N, held over the next steps;
* ``step(k)``: advance k physics steps of ``dt`` (s); ``time`` is in s;
* ``kernel_physics()``: the state and constants as the compiled loop
  (``twin.loop.loop_steps``) steps them itself, k steps at a time;
* ``raise_divergence()``: the DivergenceError of a step that left the state
  unhealthy (its time and state).
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class Engine(Protocol):
    name: str
    n: int
    dt: float

    @property
    def time(self) -> float: ...

    def reset(self, eta=None, nu=None, t: float = 0.0) -> None: ...

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]: ...

    def set_thrust(self, thrust_N) -> None: ...

    def step(self, n: int = 1) -> None: ...

    def kernel_physics(self) -> tuple: ...

    def raise_divergence(self) -> None: ...
