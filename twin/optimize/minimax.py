"""Co-evolutionary particle swarm optimisation for min–max problems.

Solves ``min over x of max over y of f(x, y)`` on boxes (seed §3.3, Eq. 20)
with two swarms tied together through their fitness (seed Eqs. 21–22):

- P1 evolves the decision x and minimises
  ``G(x) = max over y ∈ S_y of f(x, y)`` (Eq. 21), where S_y is P2's
  personal bests together with an archive of worst-case adversaries;
- P2 evolves the adversary y and maximises
  ``H(y) = min over x ∈ S_x of f(x, y)`` (Eq. 22), where S_x is P1's
  personal bests.

They alternate as in the seed's Algorithm 1 (steps 6–11): ``n_m1``
generations of P1 with P2 frozen, then ``n_m2`` generations of P2 with P1
frozen, the pair repeated ``n_m3`` times. Step 11 returns to step 6,
"initialising the two populations randomly (and evaluating them)": each
phase re-evaluates the kept personal bests against the new opponents,
re-draws a fraction ``redraw`` of its swarm uniformly (P1 also puts the
2**dx corners of the x box in, when they are at most half the swarm) and
evaluates the new positions before moving. The re-drawn particles explore;
the others keep refining, which a fully re-drawn swarm cannot do.

Plain alternation is only right for saddle-point (symmetric) problems. On an
asymmetric problem such as ``f = (x − y)²`` on [−1, 1]² (min–max 1 at
x = 0, max–min 0) P2 converges on the one best reply to P1's current x, P1
runs away from it to the other wall, and the pair cycles. Since S_y is
finite, G in Eq. 21 is only a lower bound of the true worst case: P1 is
drawn to the x where S_y lacks a threat (a "hole"), and where the true
worst-case envelope is flat (several x with nearly the same worst case,
each needing its own y) it wanders from hole to hole. The remedies:

1. best responses: after every P2 phase a short PSO on y alone
   (``response_generations``; started from the archive, P2's personal
   bests and, for dy ≤ 6, the 2**dy corners of the y box, where a convex
   or linear f(x, ·) has its maximum) finds the worst case of each of the
   ``n_candidates`` best distinct P1 personal bests. Each reply enters the
   archive and each (x, worst case found) is recorded as a candidate.
2. the archive (``archive_size`` members): a full archive drops the member
   that was least recently the worst case of an x evaluated by P1, so
   threats that still bind somewhere in the box stay. ``archive_size=0``
   gives plain alternation.
3. early stop (``tol``, ``patience``) only when the lowest worst case
   found has settled AND the best response found nothing worse than Eq. 21
   said for P1's best x (S_y covers it): a flat envelope keeps the search
   going until its holes are filled.
4. final check: P1's best and the ``final_candidates − 1`` best distinct
   other candidates are searched again, longer (``final_generations``),
   from every known threat and their own earlier worst case; then every
   candidate is evaluated at every candidate's worst case (a search for one
   x can find what the search for a neighbour missed). If the lowest
   candidate's worst case rose in this check, P1 is re-run against the
   enlarged archive and its new best checked, up to ``max_rechecks`` times.
   The returned x is the candidate with the lowest worst case found;
   ``value`` is f(x, y) at that worst case (found by search, so a lower
   bound on the true max over y).

Particle update (per component, minimisation; P2 minimises −H):

- ``coefficients="constriction"`` (default): Clerc & Kennedy (IEEE TEC
  2002), ``v ← χ [v + c1 r1 (p − x) + c2 r2 (g − x)]``, r ~ U(0, 1),
  χ = 0.72984, c1 = c2 = 2.05 (the "canonical PSO" of Krohling & Coelho,
  IEEE TSMC-B 36(6), 2006);
- ``coefficients="gaussian"``: ``v ← |N(0,1)| (p − x) + |N(0,1)| (g − x)``
  (Krohling's Gaussian swarm, the update of Krohling & Coelho's
  coevolutionary min–max PSO); χ, c1, c2 are ignored. Without the
  velocity memory it stalls in narrow kinked valleys of G.

Both then clamp |v| ≤ ``velocity_clamp`` · (high − low) and move
``x ← x + v``; a component that leaves the box is put on the wall and its
velocity zeroed (absorbing walls: many min–max optima lie on the boundary).
P1 and P2 use the global-best topology (Algorithm 1 steps 7 and 9); the
best-response searches use a ring (each particle follows the best of itself
and its two neighbours), which keeps distant local maxima of f(x, ·) alive.

``f`` is vectorised: ``f(X, Y)`` with X of shape (n, dx) and Y of shape
(n, dy) returns n values, f(X[k], Y[k]). Every pairing of a swarm with its
opponents is one call (the Cartesian product is built here).
bench/bench_minimax.py measures success rates and evaluation counts.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from twin.errors import DataError, ParameterError

COEFFICIENT_MODES = ("constriction", "gaussian")

# Two archive members closer than this (max-norm, as a fraction of each
# bound's width) are the same threat; the newer one replaces the older.
_ARCHIVE_SAME = 1e-3

# Two decisions closer than this (max-norm, as a fraction of the box) are
# the same candidate when several are checked by best response.
_DISTINCT = 1e-2

# The best-response searches start from the 2**dy corners of the y box up
# to this dimension (64 corners).
_MAX_VERTEX_DIM = 6


@dataclass(frozen=True)
class MinimaxIteration:
    """State after one outer iteration (one P1 phase and one P2 phase).

    ``x`` is P1's global best; ``y`` its worst case found by the
    best-response search that follows the P2 phase (started from P2's
    personal bests, the archive and the y-box corners); ``best_value`` is
    f(x, y), the worst case of x as known then; ``evaluations`` is the
    cumulative count of f evaluations (pairs); ``incumbent`` the lowest
    worst case found so far for any checked x."""

    iteration: int
    best_value: float
    x: np.ndarray
    y: np.ndarray
    evaluations: int
    incumbent: float = np.inf


@dataclass(frozen=True)
class MinimaxResult:
    """Outcome of :func:`minimax`.

    ``x``: the robust decision; ``y``: the worst-case adversary found for
    it; ``value``: f(x, y), the worst case of x as estimated by the final
    best-response search (a lower bound on the true max over y, exact when
    the search finds the global maximiser); ``evaluations``: number of f
    evaluations, counting each (x, y) pair once; ``history``: one
    :class:`MinimaxIteration` per outer iteration; ``archive``: the
    worst-case adversaries kept, shape (k, dy); ``iterations``: outer
    iterations run; ``message``: why it stopped and what the final check
    did."""

    x: np.ndarray
    y: np.ndarray
    value: float
    evaluations: int
    history: tuple[MinimaxIteration, ...]
    archive: np.ndarray
    iterations: int
    message: str


@dataclass
class _Swarm:
    """Mutable swarm state; ``cost`` is minimised (P2 stores −H)."""

    pos: np.ndarray
    vel: np.ndarray
    best: np.ndarray
    best_cost: np.ndarray

    @property
    def g(self) -> int:
        return int(np.argmin(self.best_cost))


def _as_bounds(bounds, name: str) -> np.ndarray:
    try:
        b = np.asarray(bounds, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a sequence of (low, high) number pairs, e.g. [(0.0, 10.0)]"
        ) from None
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise ParameterError(
            f"{name} must be a sequence of (low, high) pairs, e.g. [(0.0, 10.0)]; got shape {b.shape}"
        )
    if not np.all(np.isfinite(b)):
        raise ParameterError(f"{name} must be finite; got {b.tolist()}")
    bad = np.flatnonzero(b[:, 0] >= b[:, 1])
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"{name}[{i}] needs low < high; got ({b[i, 0]:g}, {b[i, 1]:g})"
        )
    return b


def _check_int(value, name: str, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def _check_positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} must be a positive number; got {value!r}") from None
    if not np.isfinite(v) or v <= 0.0:
        raise ParameterError(f"{name} must be a positive finite number; got {value!r}")
    return v


class _Objective:
    """Counts and validates pairwise evaluations of the user's f."""

    def __init__(self, f: Callable):
        self.f = f
        self.evaluations = 0

    def pairs(self, X: np.ndarray, Y: np.ndarray) -> np.ndarray:
        """f on every pairing: returns F of shape (len(X), len(Y)),
        F[i, j] = f(X[i], Y[j]), in one call of f."""
        n, m = len(X), len(Y)
        Xp = np.repeat(X, m, axis=0)
        Yp = np.tile(Y, (n, 1))
        return self.rows(Xp, Yp).reshape(n, m)

    def rows(self, Xp: np.ndarray, Yp: np.ndarray) -> np.ndarray:
        k = len(Xp)
        out = self.f(Xp.copy(), Yp.copy())
        if out is None:
            raise ParameterError(f"f returned None; it must return an array of {k} numbers, one per row of X, Y")
        try:
            values = np.asarray(out, dtype=float)
        except (TypeError, ValueError):
            raise ParameterError(
                f"f must return an array of {k} numbers (one per row of X, Y); got {type(out).__name__}"
            ) from None
        if values.shape != (k,):
            raise ParameterError(
                f"f must return shape ({k},), one value per row of X {Xp.shape} and Y {Yp.shape}; "
                f"got shape {values.shape}"
            )
        self.evaluations += k
        nan = np.flatnonzero(np.isnan(values))
        if nan.size:
            i = int(nan[0])
            raise DataError(
                f"f returned NaN at x={Xp[i].tolist()}, y={Yp[i].tolist()}; "
                "make f defined over the whole box (return a large penalty instead)"
            )
        return values


def _ring_best(s: _Swarm) -> np.ndarray:
    """Best personal best among each particle and its two ring neighbours
    (lbest topology): several optima survive longer than under one gbest."""
    n = len(s.best_cost)
    idx = np.stack([np.arange(n), np.roll(np.arange(n), 1), np.roll(np.arange(n), -1)])
    pick = idx[np.argmin(s.best_cost[idx], axis=0), np.arange(n)]
    return s.best[pick]


def _move(s: _Swarm, low, high, vmax, rng, mode: str, chi: float, c1: float, c2: float,
          ring: bool = False) -> None:
    """One PSO position/velocity update of swarm ``s`` in place (see module
    docstring for the two coefficient modes); ``ring`` picks the lbest
    topology instead of the global best."""
    to_p = s.best - s.pos
    to_g = (_ring_best(s) if ring else s.best[s.g]) - s.pos
    if mode == "constriction":
        r1 = rng.random(s.pos.shape)
        r2 = rng.random(s.pos.shape)
        vel = chi * (s.vel + c1 * r1 * to_p + c2 * r2 * to_g)
    else:
        n1 = np.abs(rng.standard_normal(s.pos.shape))
        n2 = np.abs(rng.standard_normal(s.pos.shape))
        vel = n1 * to_p + n2 * to_g
    vel = np.clip(vel, -vmax, vmax)
    pos = s.pos + vel
    out = (pos < low) | (pos > high)
    s.pos = np.clip(pos, low, high)
    s.vel = np.where(out, 0.0, vel)


def _kick(pos: np.ndarray, bounds: np.ndarray, rng) -> np.ndarray:
    """A fresh random velocity: half the way to a uniform point of the box
    (SPSO 2011 style), as large as the box without leaving it in one step."""
    return 0.5 * (rng.uniform(bounds[:, 0], bounds[:, 1], size=pos.shape) - pos)


def _init_swarm(n: int, bounds: np.ndarray, rng) -> _Swarm:
    pos = rng.uniform(bounds[:, 0], bounds[:, 1], size=(n, len(bounds)))
    return _Swarm(pos=pos, vel=_kick(pos, bounds, rng), best=pos.copy(),
                  best_cost=np.full(n, np.inf))


def _update_best(s: _Swarm, cost: np.ndarray) -> None:
    better = cost < s.best_cost
    s.best[better] = s.pos[better]
    s.best_cost[better] = cost[better]


def minimax(
    f: Callable[[np.ndarray, np.ndarray], np.ndarray],
    x_bounds: Sequence[tuple[float, float]],
    y_bounds: Sequence[tuple[float, float]],
    *,
    seed: int | np.random.Generator = 0,
    n_x: int = 20,
    n_y: int = 20,
    n_m1: int = 10,
    n_m2: int = 10,
    n_m3: int = 30,
    coefficients: str = "constriction",
    chi: float = 0.72984,
    c1: float = 2.05,
    c2: float = 2.05,
    velocity_clamp: float = 0.5,
    archive_size: int = 20,
    n_response: int = 20,
    response_generations: int = 10,
    final_generations: int = 30,
    max_rechecks: int = 3,
    n_candidates: int = 3,
    final_candidates: int = 3,
    redraw: float = 0.5,
    tol: float = 1e-6,
    patience: int = 5,
    callback: Callable[[int, float, float], object] | None = None,
    x_init=None,
) -> MinimaxResult:
    """Minimise over x the maximum over y of f(x, y) by co-evolutionary PSO.

    Seed §3.3 Eqs. 20–22 and Algorithm 1; see the module docstring for the
    algorithm, the archive, the candidates and the final check.

    Parameters
    ----------
    f : vectorised objective, ``f(X, Y) -> (n,)`` for X (n, dx), Y (n, dy).
        NaN is an error; ±inf are allowed as penalties.
    x_bounds, y_bounds : sequences of (low, high), one per dimension of x / y.
    seed : int or ``numpy.random.Generator``; the same seed gives the same result.
    n_x, n_y : swarm sizes of P1 (decision) and P2 (adversary).
    n_m1, n_m2, n_m3 : P1 generations per phase, P2 generations per phase,
        outer iterations (Algorithm 1's N_m1, N_m2, N_m3).
    coefficients : ``"constriction"`` (χ, c1, c2 used) or ``"gaussian"``
        (|N(0,1)| acceleration coefficients, Krohling & Coelho 2006).
    velocity_clamp : max |v| per step as a fraction of each bound's width, in (0, 1].
    archive_size : worst-case adversaries kept (0 disables the archive: plain alternation).
    n_response : swarm size of the best-response searches on y.
    response_generations : generations of each best-response PSO on y run
        after every P2 phase (0: take the worst of the seeds).
    final_generations : generations of the final best-response searches
        (0: the final check only re-evaluates the known threats).
    max_rechecks : times P1 is re-run when the final check finds a worse adversary.
    n_candidates : distinct P1 personal bests checked by best response per outer iteration.
    final_candidates : candidates searched again in the final check, P1's best included.
    redraw : fraction of each swarm re-drawn uniformly at the start of a phase, in (0, 1].
    tol : early stop when the lowest worst case found moved by at most
        ``tol·(1 + |G|)`` over the last ``patience`` outer iterations and the
        best response for P1's best x found nothing worse than Eq. 21 gave;
        also the rise of a final candidate's worst case that triggers a
        re-run of P1. 0 disables the early stop.
    x_init : optional (k, dx) points, k ≤ n_x, that start as members of P1
        (its last k particles and their personal bests), e.g. a hand-set
        design, so the search starts from what is already known.
    callback : called after every generation as ``callback(generation,
        best_value, elapsed_s)``, best_value the lowest worst case found so
        far (while P1 and P2 run, the lower of that and P1's Eq. 21 best);
        its return value is ignored.

    Returns
    -------
    MinimaxResult

    Raises
    ------
    ParameterError for bad bounds or options, or when f returns the wrong
    shape; DataError when f returns NaN.
    """
    if not callable(f):
        raise ParameterError(f"f must be callable f(X, Y) -> values; got {type(f).__name__}")
    xb = _as_bounds(x_bounds, "x_bounds")
    yb = _as_bounds(y_bounds, "y_bounds")
    n_x = _check_int(n_x, "n_x", 2)
    n_y = _check_int(n_y, "n_y", 2)
    n_m1 = _check_int(n_m1, "n_m1", 1)
    n_m2 = _check_int(n_m2, "n_m2", 1)
    n_m3 = _check_int(n_m3, "n_m3", 1)
    archive_size = _check_int(archive_size, "archive_size", 0)
    n_response = _check_int(n_response, "n_response", 2)
    response_generations = _check_int(response_generations, "response_generations", 0)
    final_generations = _check_int(final_generations, "final_generations", 0)
    max_rechecks = _check_int(max_rechecks, "max_rechecks", 0)
    n_candidates = _check_int(n_candidates, "n_candidates", 1)
    final_candidates = _check_int(final_candidates, "final_candidates", 1)
    try:
        redraw = float(redraw)
    except (TypeError, ValueError):
        raise ParameterError(f"redraw must be a number in (0, 1]; got {redraw!r}") from None
    if not (0.0 < redraw <= 1.0):
        raise ParameterError(f"redraw must be a number in (0, 1]; got {redraw!r}")
    patience = _check_int(patience, "patience", 1)
    if coefficients not in COEFFICIENT_MODES:
        raise ParameterError(
            f"coefficients must be one of {', '.join(COEFFICIENT_MODES)}; got {coefficients!r}"
        )
    chi = _check_positive(chi, "chi")
    c1 = _check_positive(c1, "c1")
    c2 = _check_positive(c2, "c2")
    velocity_clamp = _check_positive(velocity_clamp, "velocity_clamp")
    if velocity_clamp > 1.0:
        raise ParameterError(f"velocity_clamp must be in (0, 1]; got {velocity_clamp!r}")
    try:
        tol = float(tol)
    except (TypeError, ValueError):
        raise ParameterError(f"tol must be a number >= 0; got {tol!r}") from None
    if not np.isfinite(tol) or tol < 0.0:
        raise ParameterError(f"tol must be a finite number >= 0; got {tol!r}")
    if callback is not None and not callable(callback):
        raise ParameterError(f"callback must be callable(generation, best_value, elapsed); got {callback!r}")
    if isinstance(seed, np.random.Generator):
        rng = seed
    elif isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        rng = np.random.default_rng(int(seed))
    else:
        raise ParameterError(f"seed must be an integer >= 0 or a numpy Generator; got {seed!r}")

    obj = _Objective(f)
    xlow, xhigh = xb[:, 0], xb[:, 1]
    ylow, yhigh = yb[:, 0], yb[:, 1]
    xvmax = velocity_clamp * (xhigh - xlow)
    yvmax = velocity_clamp * (yhigh - ylow)
    move = dict(rng=rng, mode=coefficients, chi=chi, c1=c1, c2=c2)
    t0 = time.perf_counter()
    generation = 0
    incumbent = np.inf  # lowest searched worst case of any x so far

    def tick(value: float) -> None:
        nonlocal generation
        generation += 1
        if callback is not None:
            callback(generation, float(value), time.perf_counter() - t0)

    p1 = _init_swarm(n_x, xb, rng)
    if x_init is not None:
        x0 = np.atleast_2d(np.asarray(x_init, dtype=float))
        if x0.ndim != 2 or x0.shape[1] != len(xb) or not 1 <= len(x0) <= n_x:
            raise ParameterError(f"x_init must be (k, {len(xb)}) points with 1 ≤ k ≤ n_x = {n_x}; got shape {x0.shape}")
        if not np.all(np.isfinite(x0)) or np.any(x0 < xb[:, 0]) or np.any(x0 > xb[:, 1]):
            raise ParameterError("x_init points must be finite and inside x_bounds")
        p1.pos[-len(x0):] = x0
        p1.best[-len(x0):] = x0
    # Each P1 phase also tries the corners of the x box (when they are at
    # most half the swarm): a minimum in a corner can have a basin too
    # small for uniform draws to hit.
    x_corners = _vertices(xb) if 2 ** len(xb) <= n_x // 2 else np.empty((0, len(xb)))
    p2 = _init_swarm(n_y, yb, rng)
    archive = _Archive(yb, archive_size)

    def p1_phase(it: int) -> float:
        """n_m1 generations of P1 minimising G (Eq. 21) against the frozen
        set P2 personal bests ∪ archive; marks the archive members that
        were the worst case of some evaluated x as in use."""
        adversaries = np.vstack([p2.best, archive.members])
        n2 = len(p2.best)

        def cost(X: np.ndarray) -> np.ndarray:
            F = obj.pairs(X, adversaries)
            archive.mark_used(np.argmax(F, axis=1) - n2, it)
            return F.max(axis=1)

        # The opponents changed since the last phase: old G values are stale.
        # A swarm that collapsed (often on a wall, where v = 0) would never
        # move again, so the positions are re-drawn as at initialisation
        # (Algorithm 1 step 6) while the personal bests keep the memory.
        p1.best_cost = cost(p1.best)
        fresh = slice(0, max(1, int(round(redraw * n_x))))
        p1.pos[fresh] = rng.uniform(xlow, xhigh, size=p1.pos[fresh].shape)
        p1.pos[: len(x_corners)] = x_corners
        p1.vel[fresh] = _kick(p1.pos[fresh], xb, rng)
        _update_best(p1, cost(p1.pos))
        for _ in range(n_m1):
            _move(p1, xlow, xhigh, xvmax, **move)
            _update_best(p1, cost(p1.pos))
            tick(min(incumbent, p1.best_cost[p1.g]))
        return float(p1.best_cost[p1.g])

    def p2_phase() -> None:
        """n_m2 generations of P2 maximising H (Eq. 22) against P1's personal bests."""
        p2.best_cost = -obj.pairs(p1.best, p2.best).min(axis=0)
        p2.pos = rng.uniform(ylow, yhigh, size=p2.pos.shape)
        p2.vel = _kick(p2.pos, yb, rng)
        _update_best(p2, -obj.pairs(p1.best, p2.pos).min(axis=0))
        for _ in range(n_m2):
            _move(p2, ylow, yhigh, yvmax, **move)
            _update_best(p2, -obj.pairs(p1.best, p2.pos).min(axis=0))
            tick(min(incumbent, float(p1.best_cost[p1.g])))

    # The corners of the y box are cheap candidates, and where f is convex
    # in y (or linear) the worst case is one of them; a swarm seeded only
    # with the threats it knows tends to miss a far corner.
    vertices = _vertices(yb) if len(yb) <= _MAX_VERTEX_DIM else np.empty((0, len(yb)))

    def respond(x: np.ndarray, generations: int, it: int,
                prior: np.ndarray | None = None) -> tuple[np.ndarray, float, float]:
        """Worst case for one x, searched from every known threat (and
        ``prior``, the worst y found for this x before); the reply enters the
        archive. Returns (y, f(x, y), gain of the search over the worst
        seed)."""
        nonlocal incumbent
        seeds = [archive.members, p2.best, vertices]
        if prior is not None:
            seeds.append(prior)
        y, v, seed_values = _best_response(obj, x, np.vstack(seeds), yb, yvmax, n_response,
                                           generations, move, tick)
        archive.insert(y, seed_values[: len(archive.members)], it)
        incumbent = min(incumbent, v)
        return y, v, v - float(np.max(seed_values))

    checked: list[tuple[float, np.ndarray, np.ndarray]] = []  # (searched worst case, x, y)
    history: list[MinimaxIteration] = []
    stop = f"ran all n_m3={n_m3} outer iterations"
    for it in range(n_m3):
        estimate = p1_phase(it)
        p2_phase()
        # Best responses for the n_candidates best distinct decisions of
        # P1: each reply is a threat the archive lacked where P1 looked.
        xs = _distinct_best(p1.best, p1.best_cost, xb, n_candidates)
        replies = [respond(x, response_generations, it) for x in xs]
        checked.extend((v, x.copy(), y) for x, (y, v, _) in zip(xs, replies))
        x_best, (y_worst, best_value, _) = xs[0].copy(), replies[0]
        history.append(MinimaxIteration(it + 1, best_value, x_best, y_worst, obj.evaluations,
                                        float(incumbent)))
        # Stop once the best searched worst case has settled AND the search
        # found nothing worse than P1's estimate for its best x (the archive
        # covers it). On a flat worst-case envelope P1 can wander between
        # points of equal worst case, each a hole in the archive: the
        # second condition keeps it going until the holes are filled.
        covered = best_value - estimate <= tol * (1.0 + abs(best_value))
        if tol > 0.0 and covered and len(history) > patience:
            old = history[-1 - patience].incumbent
            if old - incumbent <= tol * (1.0 + abs(incumbent)):
                stop = (f"stopped after {it + 1} outer iterations: the best worst case moved "
                        f"<= tol*(1+|G|) over the last {patience} and the archive covers P1's best")
                break

    # Final check: P1's best and the final_candidates − 1 best distinct
    # other decisions checked so far are searched again, longer, from every
    # threat known; the returned x is the one with the lowest worst case found.
    # When the search finds a worse case than P1 estimated for its best x,
    # P1 is re-run against the enlarged archive and its new best checked.
    x_p1 = p1.best[p1.g].copy()
    order = np.argsort([c[0] for c in checked], kind="stable")
    pool = np.vstack([x_p1[None, :]] + [checked[k][1][None, :] for k in order])
    finals = _distinct_best(pool, np.arange(len(pool)), xb, final_candidates, _ARCHIVE_SAME)
    candidates = []  # [worst case found, x, y, gain over the threats known before]
    for x in finals:
        prior = [c for c in checked if np.array_equal(c[1], x)]
        prior = max(prior, key=lambda c: c[0])[2][None, :] if prior else None
        y, v, gain = respond(x, final_generations, n_m3, prior)
        candidates.append([v, x, y, gain])
    _cross_check(obj, candidates)
    rechecks = 0
    while rechecks < max_rechecks:
        k = int(np.argmin([c[0] for c in candidates]))
        if candidates[k][3] <= tol * (1.0 + abs(candidates[k][0])):
            break  # the longer search confirmed the threats already known
        rechecks += 1
        p1_phase(n_m3 + rechecks)
        x = p1.best[p1.g].copy()
        y, v, gain = respond(x, final_generations, n_m3 + rechecks)
        candidates.append([v, x, y, gain])
        _cross_check(obj, candidates)

    k = int(np.argmin([c[0] for c in candidates]))
    value, x, y, _ = candidates[k]
    check = (f"final best-response search of {len(finals)} candidate(s)"
             + (f", P1 re-run {rechecks} time(s) against worse adversaries" if rechecks else "")
             + f"; kept candidate {k + 1} of {len(candidates)}")
    return MinimaxResult(
        x=np.array(x), y=np.array(y), value=float(value), evaluations=obj.evaluations,
        history=tuple(history), archive=archive.members.copy(), iterations=len(history),
        message=f"{stop}; {check}",
    )


def _cross_check(obj: _Objective, candidates: list) -> None:
    """Evaluate every candidate x against every candidate's worst case y
    (in place): the search for one x can find the threat another x's
    search missed, most often when the two are close. A candidate whose
    value rises this way counts the rise as gain (a threat it lacked)."""
    X = np.array([c[1] for c in candidates])
    Y = np.array([c[2] for c in candidates])
    F = obj.pairs(X, Y)
    for c, row in zip(candidates, F):
        j = int(np.argmax(row))
        if row[j] > c[0]:
            c[3] = max(c[3], 0.0) + row[j] - c[0]
            c[0], c[2] = float(row[j]), Y[j].copy()


def _vertices(bounds: np.ndarray) -> np.ndarray:
    """The 2**d corners of a box, shape (2**d, d)."""
    d = len(bounds)
    bits = (np.arange(2**d)[:, None] >> np.arange(d)[None, :]) & 1
    return np.where(bits == 1, bounds[:, 1], bounds[:, 0])


def _distinct_best(X: np.ndarray, cost: np.ndarray, bounds: np.ndarray, k: int,
                   apart: float = _DISTINCT) -> list[np.ndarray]:
    """Up to ``k`` rows of X in increasing cost, each farther than
    ``apart`` (max-norm, as a fraction of the box) from those taken."""
    width = bounds[:, 1] - bounds[:, 0]
    taken: list[np.ndarray] = []
    for i in np.argsort(cost, kind="stable"):
        if len(taken) == k:
            break
        if all(np.max(np.abs(X[i] - t) / width) > apart for t in taken):
            taken.append(X[i].copy())
    return taken


class _Archive:
    """Worst-case adversaries kept for P1's fitness (Eq. 21).

    A new member within ``_ARCHIVE_SAME`` of an old one replaces it; a full
    archive drops the member that was least recently the worst case of an x
    evaluated by P1 (ties: the least threatening to the x just checked), so
    threats that still bind somewhere in the decision box stay."""

    def __init__(self, yb: np.ndarray, size: int):
        self.width = yb[:, 1] - yb[:, 0]
        self.size = size
        self.members = np.empty((0, len(yb)))
        self.used = np.empty(0)

    def mark_used(self, index: np.ndarray, it: int) -> None:
        index = index[(index >= 0) & (index < len(self.members))]
        self.used[index] = it

    def insert(self, y: np.ndarray, threat: np.ndarray, it: int) -> None:
        """Add ``y``; ``threat[i]`` is f(x, members[i]) for the x just checked."""
        if self.size == 0:
            return
        if len(self.members):
            dist = np.max(np.abs(self.members - y) / self.width, axis=1)
            same = np.flatnonzero(dist < _ARCHIVE_SAME)
            if same.size:
                self.members[same[0]] = y
                self.used[same[0]] = it
                return
        if len(self.members) < self.size:
            self.members = np.vstack([self.members, y[None, :]])
            self.used = np.append(self.used, it)
            return
        k = int(np.lexsort((threat, self.used))[0])
        self.members[k] = y
        self.used[k] = it


def _best_response(obj: _Objective, x: np.ndarray, seeds: np.ndarray, yb: np.ndarray,
                   yvmax: np.ndarray, n: int, generations: int, move: dict,
                   tick) -> tuple[np.ndarray, float, np.ndarray]:
    """Maximise f(x, y) over y for one fixed x by a single-swarm PSO.

    The swarm starts from the ``n // 2`` most threatening of ``seeds`` (the
    adversaries co-evolution found) with the rest of the swarm drawn
    uniformly, so it refines known threats and still looks elsewhere; the
    ring (lbest) topology keeps a far-away worse case from being dragged
    onto the first threat found, as a single global best would. With
    ``generations = 0`` it returns the worst seed. Returns (y, f(x, y),
    f(x, seeds))."""
    rng = move["rng"]
    seed_values = obj.pairs(x[None, :], seeds)[0]
    order = np.argsort(-seed_values, kind="stable")
    if generations == 0:
        return seeds[order[0]].copy(), float(seed_values[order[0]]), seed_values
    keep = order[: n // 2]
    s = _init_swarm(n, yb, rng)
    s.pos[: len(keep)] = seeds[keep]
    s.best = s.pos.copy()
    s.best_cost = np.empty(n)
    s.best_cost[: len(keep)] = -seed_values[keep]
    X = np.repeat(x[None, :], n, axis=0)
    s.best_cost[len(keep):] = -obj.rows(X[len(keep):], s.pos[len(keep):])
    for _ in range(generations):
        _move(s, yb[:, 0], yb[:, 1], yvmax, **move, ring=True)
        _update_best(s, -obj.rows(X, s.pos))
        tick(-s.best_cost[s.g])
    return s.best[s.g].copy(), float(-s.best_cost[s.g]), seed_values
