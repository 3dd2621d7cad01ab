"""The seed's Mamdani fuzzy path-tracking controller (seed §3.2, Table 1, Figs. 4–5).

Inputs are the cross-track error e (m, + when the vehicle is to the RIGHT,
starboard, of the path; see :mod:`twin.paths`) and its rate ė (m/s). Each has
seven Gaussian terms NB, NM, NS, ZO, PS, PM, PB,

    μ_i(x) = exp(−(x − m_i)² / (2 σ_i²)),

with means λ1 < … < λ7 for e and β1 < … < β7 for ė and one width per term.
The output u (rad) has seven Gaussian terms too, means γ1 < … < γ7; the 21
means are the seed's decision variables (x_m, y_m, z_m) of Eq. 20.

Inference is Mamdani, as scikit-fuzzy 0.5's ``ControlSystemSimulation.compute()``
computes it, so the two agree to rounding:

1. the inputs saturate at the outer means [λ1, λ7], [β1, β7] (inside the
   universes): beyond its outer mean an input reads as that mean, where its
   NB or PB term fires fully, so no input leaves every rule unfired;
2. fuzzification interpolates linearly between the MF's values at the two
   grid nodes around the input (scikit-fuzzy's ``interp_membership`` of the
   MF sampled on the universe grid — not the analytic Gaussian);
3. rule (a, b) of Table 1 fires at min(μ_e,a, μ_ė,b); the rules of one
   output term combine by max into its cut c_j;
4. the output MFs M_j, sampled on the output grid, are clipped at their
   cuts and aggregated by max: A(x) = max_j min(c_j, M_j(x));
5. u is the centroid ∫x A dx / ∫A dx of the piecewise-linear A through the
   grid nodes and the points where each M_j crosses its cut (scikit-fuzzy
   adds those points to the output universe).

When no rule fires (all cuts 0) u = 0, where scikit-fuzzy raises.

Sign. Table 1 (rows e, columns ė) is read in its own output variable u:
its labels grow with e and ė (e PB, ė PB → PB), the usual PD-like table.
With e > 0 meaning right of the path, turning toward the path is a turn to
port, Δψ < 0, so the controller returns **Δψ = −u**: Table 1's PB is a big
turn to port. E.g. e = +2 m, ė = 0 (right of path, parallel) gives Δψ < 0.

Table 1 at ė = 0 is ZO for e from NM to PM (its ZO column), so the e
feedback there comes only from the outer terms and from the ė terms next
to ZO. The "traditional" defaults therefore pack the inner terms close to
zero; their outer means (λ7 = 3 m, β7 = 0.15 m/s, the seed's speed) are
where the inputs saturate.

Widths. ``sigma_* = None`` (default) sets each term's width from its
means: σ_i = (mean gap to its neighbours) / (2 √(2 ln 2)), so neighbours
cross near μ = 0.5 whatever the tuner does with the means (evenly spread
means give one width, spacing / 2.355). A number or 7 numbers fix them.

Defaults (the seed prints no numbers; set by hand, as the seed's
"traditional" controller was):

    e   universe ±8 m,      λ = −3, −1, −0.4, 0, 0.4, 1, 3 m,        801 points (0.02 m)
    ė   universe ±0.3 m/s,  β = −0.15, −0.1, −0.03, 0, …, 0.15 m/s,  601 points (0.001 m/s)
    u   universe ±90°,      γ = −80°, −60°, −40°, 0°, 40°, 60°, 80°, 361 points (0.5°)

so every default mean is a grid node. The outer output terms are cut by
the universe, so |Δψ| stays below 80° even when PB fires fully.

Compute. Steps 1–5 are written once, as loops over plain arrays compiled
by numba (``mamdani``), for one (e, ė) pair and for n pairs alike; a batch
row may carry its own means (``evaluate_batch``, the tuner's candidates).
As scikit-fuzzy does, the terms are sampled on their universes once, when
a controller (or a batch's distinct rows) is set up, and step 2 reads the
two nodes around the input from those tables.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numba
import numpy as np

from twin.errors import DataError, ParameterError

TERMS = ("NB", "NM", "NS", "ZO", "PS", "PM", "PB")

# Seed Table 1, copied as printed: rows e = NB..PB, columns ė = NB..PB.
TABLE_1 = (
    ("NB", "NB", "NM", "NS", "NS", "ZO", "PM"),
    ("NB", "NM", "NS", "ZO", "ZO", "PS", "PM"),
    ("NB", "NM", "NS", "ZO", "PS", "PS", "PM"),
    ("NB", "NM", "NS", "ZO", "PS", "PM", "PB"),
    ("NM", "NS", "NS", "ZO", "PS", "PM", "PB"),
    ("NM", "NS", "ZO", "ZO", "PS", "PM", "PB"),
    ("NM", "ZO", "PS", "PS", "PM", "PB", "PB"),
)

# RULES[a, b] = index in TERMS of the output term of rule (e = a, ė = b).
RULES = np.array([[TERMS.index(label) for label in row] for row in TABLE_1], dtype=np.intp)
# The 49 rules grouped by output term: rules RULE_START[j]..RULE_START[j+1]−1
# of (RULE_E, RULE_E_DOT) have consequent j.
_BY_TERM = np.argsort(RULES.reshape(-1), kind="stable")
RULE_E, RULE_E_DOT = _BY_TERM // 7, _BY_TERM % 7
RULE_START = np.searchsorted(RULES.reshape(-1)[_BY_TERM], np.arange(8))

# Full width at half maximum of a Gaussian over σ: σ = gap / FWHM makes
# neighbours cross at μ = 0.5.
FWHM = 2.0 * math.sqrt(2.0 * math.log(2.0))

TRADITIONAL_LAM = (-3.0, -1.0, -0.4, 0.0, 0.4, 1.0, 3.0)
TRADITIONAL_BETA = (-0.15, -0.1, -0.03, 0.0, 0.03, 0.1, 0.15)
TRADITIONAL_OUT = tuple(math.radians(d) for d in (-80.0, -60.0, -40.0, 0.0, 40.0, 60.0, 80.0))
_DEG90 = math.pi / 2.0


def auto_widths(means):
    """Widths (..., 7) from means (..., 7): mean gap to the neighbours / FWHM (end terms: their one gap)."""
    means = np.asarray(means, dtype=float)
    gaps = np.diff(means, axis=-1)
    padded = np.concatenate([gaps[..., :1], gaps, gaps[..., -1:]], axis=-1)
    return 0.5 * (padded[..., :-1] + padded[..., 1:]) / FWHM


@dataclass(frozen=True)
class FuzzyParams:
    """Parameters of the Table 1 controller; validated at construction.

    lam          means λ1..λ7 of the e terms NB..PB (m), strictly increasing,
                 inside e_range
    beta         means β1..β7 of the ė terms NB..PB (m/s), strictly
                 increasing, inside e_dot_range
    sigma_e      widths of the e terms (m): None (from the means, see the
                 module docstring), one number, or 7 numbers, all > 0
    sigma_e_dot  widths of the ė terms (m/s): None, one or 7
    e_range      universe [e_min, e_max] of e (m); inputs are clipped to it
    e_dot_range  universe [ė_min, ė_max] of ė (m/s); inputs are clipped to it
    out_means    means of the output terms NB..PB in Table 1's variable u
                 (rad), strictly increasing, inside out_range; Δψ = −u
    sigma_out    widths of the output terms (rad): None, one or 7
    out_range    universe of u (rad), default ±60°
    n_e, n_e_dot, n_out   points of the sampled universes (≥ 3)

    Defaults are the "traditional" hand-set controller of the module
    docstring.
    """

    lam: tuple[float, ...] = TRADITIONAL_LAM
    beta: tuple[float, ...] = TRADITIONAL_BETA
    sigma_e: float | tuple[float, ...] | None = None
    sigma_e_dot: float | tuple[float, ...] | None = None
    e_range: tuple[float, float] = (-8.0, 8.0)
    e_dot_range: tuple[float, float] = (-0.3, 0.3)
    out_means: tuple[float, ...] = TRADITIONAL_OUT
    sigma_out: float | tuple[float, ...] | None = None
    out_range: tuple[float, float] = (-_DEG90, _DEG90)
    n_e: int = 801
    n_e_dot: int = 601
    n_out: int = 361

    def __post_init__(self):
        for name in ("e_range", "e_dot_range", "out_range"):
            lo, hi = _pair(name, getattr(self, name))
            object.__setattr__(self, name, (lo, hi))
        for name in ("n_e", "n_e_dot", "n_out"):
            n = getattr(self, name)
            if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 3:
                raise ParameterError(f"{name} = {n!r} must be an integer >= 3 (grid points of the universe)")
            object.__setattr__(self, name, int(n))
        for name, symbol, universe, unit in (
            ("lam", "λ", self.e_range, "m"),
            ("beta", "β", self.e_dot_range, "m/s"),
            ("out_means", "out_mean_", self.out_range, "rad"),
        ):
            object.__setattr__(self, name, _check_means(name, symbol, getattr(self, name), universe, unit))
        for name, unit in (("sigma_e", "m"), ("sigma_e_dot", "m/s"), ("sigma_out", "rad")):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _check_widths(name, value, unit))

    @property
    def means(self) -> np.ndarray:
        """The 21 means [λ1..λ7, β1..β7, γ1..γ7] as one array: the e terms (m),
        the ė terms (m/s) and the output terms ``out_means`` (rad), the seed's
        decision variables (x_m, y_m, z_m) of Eq. 20."""
        return np.array(self.lam + self.beta + self.out_means)

    @property
    def widths_e(self) -> np.ndarray:
        """σ of the 7 e terms (m), resolved from the means when sigma_e is None."""
        return auto_widths(self.lam) if self.sigma_e is None else np.array(self.sigma_e)

    @property
    def widths_e_dot(self) -> np.ndarray:
        """σ of the 7 ė terms (m/s), resolved from the means when sigma_e_dot is None."""
        return auto_widths(self.beta) if self.sigma_e_dot is None else np.array(self.sigma_e_dot)

    @property
    def widths_out(self) -> np.ndarray:
        """σ of the 7 output terms (rad), resolved from out_means when sigma_out is None."""
        return auto_widths(self.out_means) if self.sigma_out is None else np.array(self.sigma_out)

    def with_means(self, means) -> "FuzzyParams":
        """A copy with the means replaced (validated): 14 values [λ1..λ7,
        β1..β7] keep the output terms, 21 replace them too (γ1..γ7, rad)."""
        means = np.asarray(means, dtype=float)
        if means.shape not in ((14,), (21,)):
            raise ParameterError(f"means has shape {means.shape}; give 14 values [λ1..λ7, β1..β7] or 21 [.., γ1..γ7]")
        out = tuple(means[14:]) if means.size == 21 else self.out_means
        return dataclasses.replace(self, lam=tuple(means[:7]), beta=tuple(means[7:14]), out_means=out)


def _pair(name, value) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} must be a pair (min, max) of numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ParameterError(f"{name} = ({lo}, {hi}) must be finite with min < max")
    return lo, hi


def _check_means(name, symbol, value, universe, unit) -> tuple[float, ...]:
    try:
        m = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} must be 7 numbers ({symbol}1..{symbol}7, {unit})") from None
    if m.shape != (7,):
        raise ParameterError(f"{name} has {m.size} values; give 7 ({symbol}1..{symbol}7 for NB..PB, {unit})")
    _check_increasing(m, symbol, name, universe, unit)
    return tuple(float(v) for v in m)


def _check_increasing(m: np.ndarray, symbol: str, name: str, universe, unit: str, row: str = "") -> None:
    """Raise ParameterError unless the 7 means in m are finite, strictly increasing, in universe."""
    for i in range(7):
        if not math.isfinite(m[i]):
            raise ParameterError(f"{row}{symbol}{i + 1} = {m[i]} must be finite ({name}, {unit})")
    for i in range(6):
        if not m[i + 1] > m[i]:
            raise ParameterError(
                f"{row}{symbol}{i + 2} = {m[i + 1]:g} {unit} must be greater than {symbol}{i + 1} = {m[i]:g}:"
                f" the 7 means of {name} must be strictly increasing (NB..PB)"
            )
    lo, hi = universe
    if m[0] < lo or m[6] > hi:
        bad = 1 if m[0] < lo else 7
        raise ParameterError(
            f"{row}{symbol}{bad} = {m[bad - 1]:g} {unit} lies outside the universe [{lo:g}, {hi:g}] of {name};"
            f" keep the means inside it or widen the universe"
        )


def _check_widths(name, value, unit) -> tuple[float, ...]:
    try:
        s = np.broadcast_to(np.asarray(value, dtype=float), (7,))
    except (TypeError, ValueError):
        raise ParameterError(f"{name} = {value!r} must be one width or 7 widths ({unit})") from None
    for i, v in enumerate(s):
        if not (math.isfinite(v) and v > 0.0):
            raise ParameterError(f"{name}[{i}] = {v} must be a finite width > 0 ({unit}, term {TERMS[i]})")
    return tuple(float(v) for v in s)


# --- the compiled inference (steps 1–5 of the module docstring) -------------

_EPS = float(np.finfo(float).eps)
_JIT = dict(cache=True, error_model="numpy")  # IEEE division: no ZeroDivisionError checks
# Kernels that allocate nothing, without numba's reference counting: every
# array argument and view would otherwise cost two atomic operations a call.
_LEAF = dict(_JIT, _nrt=False)


@numba.njit(**_LEAF)
def gaussian(x, mean, sigma):
    """Gaussian membership exp(−(x − mean)² / (2 σ²)) of one x (x, mean, σ
    in one unit), in scikit-fuzzy's operation order."""
    return np.exp(-((x - mean) ** 2.0) / (2.0 * sigma**2.0))


@numba.njit(**_LEAF)
def grid_cell(x, grid):
    """Index k of the cell [grid[k], grid[k+1]] of the uniform grid (K,) that
    holds x ∈ [grid[0], grid[-1]] (a node may land in either neighbouring
    cell; interpolation is continuous there)."""
    step = (grid[-1] - grid[0]) / (grid.size - 1)
    return min(int((x - grid[0]) / step), grid.size - 2)


@numba.njit(**_LEAF)
def sample_terms(grid, means, sigmas, table):
    """The 7 Gaussian terms (means, sigmas (7,), the grid's unit) sampled on
    the grid (K,), node by node: table[k, i] = μ_i(grid[k]) (K, 7) written —
    the sampled MFs scikit-fuzzy holds, the node's 7 values side by side."""
    for k in range(grid.size):
        for i in range(7):
            table[k, i] = gaussian(grid[k], means[i], sigmas[i])


@numba.njit(**_LEAF)
def fuzzify(x, grid, table, mu):
    """Step 2: memberships mu (7,) of x in the terms sampled on the uniform
    grid (``sample_terms``' table (K, 7)): in the cell [x0, x1] holding x,
    μ_i = μ_i(x0) + (μ_i(x1) − μ_i(x0)) t with t = (x − x0) / (x1 − x0)."""
    k = grid_cell(x, grid)
    x0, x1 = grid[k], grid[k + 1]
    t = (x - x0) / (x1 - x0)
    for i in range(7):
        f0 = table[k, i]
        mu[i] = f0 + (table[k + 1, i] - f0) * t


@numba.njit(**_LEAF)
def fire_rules(mu_e, mu_e_dot, cuts):
    """Step 3: cut c_j (7,) of each output term NB..PB, the max over the
    Table 1 rules (a, b) with consequent j of min(μ_e[a], μ_ė[b])."""
    for j in range(7):
        c = 0.0
        for r in range(RULE_START[j], RULE_START[j + 1]):
            c = max(c, min(mu_e[RULE_E[r]], mu_e_dot[RULE_E_DOT[r]]))
        cuts[j] = c


@numba.njit(**_LEAF)
def rule_cuts(e, e_dot, means, e_grid, e_terms, e_dot_grid, e_dot_terms, mu_e, mu_e_dot, cuts):
    """Steps 1–3 for one pair e (m), ė (m/s): cuts (7,) of the output terms.

    means: a row of the kernel rows (its first 14 entries, the input terms'
    λ, β); e_terms, e_dot_terms their ``sample_terms`` tables on e_grid,
    e_dot_grid; mu_e, mu_e_dot (7,) scratch for the memberships."""
    e = min(max(e, means[0]), means[6])
    e_dot = min(max(e_dot, means[7]), means[13])
    fuzzify(e, e_grid, e_terms, mu_e)
    fuzzify(e_dot, e_dot_grid, e_dot_terms, mu_e_dot)
    fire_rules(mu_e, mu_e_dot, cuts)


@numba.njit(**_LEAF)
def _rise_cell(m, c, k, p):
    """Cell [k, k+1] left of the peak node p where the sampled MF m rises
    through c: the last k < p with m[k] < c (−1 when m ≥ c from node 0 on),
    searched from the guess k; m is non-decreasing up to p and m[p] ≥ c."""
    k = min(max(k, -1), p - 1)
    while k >= 0 and m[k] >= c:
        k -= 1
    while k + 1 < p and m[k + 1] < c:
        k += 1
    return k


@numba.njit(**_LEAF)
def _fall_cell(m, c, k, p):
    """Cell [k, k+1] right of the peak node p where m falls through c: the
    first k ≥ p with m[k+1] < c (K − 1 when m ≥ c up to the last node),
    searched from the guess k; m is non-increasing from p on and m[p] ≥ c."""
    last = m.size - 1
    k = min(max(k, p), last)
    while k < last and m[k + 1] >= c:
        k += 1
    while k > p and m[k] < c:
        k -= 1
    return k


@numba.njit(fastmath={"reassoc", "nsz"}, **_LEAF)
def centroid(y, mfs, means, widths, peaks, cuts, agg, cells, zs):
    """Steps 4–5: centroid u (y's unit) of A(x) = max_j min(c_j, M_j(x)).

    y (K,) uniform output grid, step h; mfs (7, K) the Gaussian output MFs
    sampled on it, means and widths (7,) theirs, peaks (7,) the node nearest
    each mean (``peak_nodes``); cuts (7,) in [0, 1]; agg
    (K,), cells (14,) and zs (14,) scratch.

    On the grid alone, A is piecewise linear between the nodes, so the
    composite trapezoid rule is exact for ∫A and, with an end correction,
    for ∫xA (quadratic on each cell):

        ∫A = h [Σ A_k − (A_0 + A_K−1) / 2],
        ∫xA = h [Σ y_k A_k − (y_0 A_0 + y_K−1 A_K−1) / 2] + h² (A_0 − A_K−1) / 6.

    The points added are where M_j crosses c_j > 0: in the cell [y_k, y_k+1]
    where M_j ≥ c_j changes (one each side of its peak at most; found from
    the Gaussian's own crossings m_j ± σ_j √(2 ln(1/c_j)) and the sampled
    values), z = y_k + (c_j − M_jk)(y_k+1 − y_k) / (M_j,k+1 − M_jk). Each z,
    inserted in order between its neighbours L ≤ z ≤ R (the previous point
    in its cell or y_k, and y_k+1), adds the triangle

        ΔA = [(R − L) A_z − (R − z) A_L − (z − L) A_R] / 2,   Δ∫xA = ΔA (L + z + R) / 3,

    with A_z from the MFs interpolated linearly at z. Returns
    ∫xA / max(∫A, eps): 0 when nothing fires. (fastmath reassoc lets the
    sums over the grid be vectorised: rounding only.)
    """
    K = y.size
    h = (y[-1] - y[0]) / (K - 1)
    area = 0.0
    moment = 0.0
    for k in range(K):
        a = 0.0
        for j in range(7):
            a = max(a, min(cuts[j], mfs[j, k]))
        agg[k] = a
        area += a
        moment += y[k] * a
    area = h * (area - (agg[0] + agg[K - 1]) / 2.0)
    moment = h * (moment - (y[0] * agg[0] + y[K - 1] * agg[K - 1]) / 2.0) + h * h * (agg[0] - agg[K - 1]) / 6.0
    # The crossings, as (cell, z).
    n = 0
    for j in range(7):
        c, m, p = cuts[j], mfs[j], peaks[j]
        if c == 0.0 or m[p] < c:
            continue
        half = widths[j] * math.sqrt(-2.0 * math.log(c))
        rise = _rise_cell(m, c, int(math.floor((means[j] - half - y[0]) / h)), p)
        fall = _fall_cell(m, c, int(math.floor((means[j] + half - y[0]) / h)), p)
        for k in (rise, fall):
            if 0 <= k < K - 1:
                cells[n] = k
                zs[n] = y[k] + (c - m[k]) * (y[k + 1] - y[k]) / (m[k + 1] - m[k])
                n += 1
    # In order of (cell, z), by insertion.
    for i in range(1, n):
        k, z = cells[i], zs[i]
        at = i
        while at > 0 and (cells[at - 1] > k or (cells[at - 1] == k and zs[at - 1] > z)):
            cells[at], zs[at] = cells[at - 1], zs[at - 1]
            at -= 1
        cells[at], zs[at] = k, z
    a_prev = 0.0
    for i in range(n):
        k, z = cells[i], zs[i]
        t = (z - y[k]) / (y[k + 1] - y[k])
        a_z = 0.0
        for j in range(7):
            a_z = max(a_z, min(cuts[j], mfs[j, k] + (mfs[j, k + 1] - mfs[j, k]) * t))
        if i > 0 and cells[i - 1] == k:
            x_l, a_l = zs[i - 1], a_prev
        else:
            x_l, a_l = y[k], agg[k]
        x_r, a_r = y[k + 1], agg[k + 1]
        d_area = ((x_r - x_l) * a_z - (x_r - z) * a_l - (z - x_l) * a_r) / 2.0
        area += d_area
        moment += d_area * (x_l + z + x_r) / 3.0
        a_prev = a_z
    return moment / max(area, _EPS)


@numba.njit(**_LEAF)
def peak_nodes(y, means, peaks):
    """peaks (7,) written: the node of the uniform grid y nearest each of
    the 7 means (clipped to the grid)."""
    h = (y[-1] - y[0]) / (y.size - 1)
    for j in range(7):
        peaks[j] = min(max(int(math.floor((means[j] - y[0]) / h + 0.5)), 0), y.size - 1)


@numba.njit(**_JIT)
def mamdani(e, e_dot, rows, u):
    """Steps 1–5 for n pairs: u (n,) Table 1's output (rad; Δψ = −u).

    e, e_dot  (n,) cross-track error (m) and its rate (m/s)
    rows      the kernel rows (``FuzzyController.kernel_rows``): (row_of,
              in_means, e_grid, e_terms, e_dot_grid, e_dot_terms, out_of,
              out_means, out_widths, y, out_mfs, peaks) —
              row_of      (n,) the input row pair i uses, or (0,): row 0 for all
              in_means    (m, 14) rows [λ1..λ7, β1..β7] (m, m/s)
              e_grid, e_dot_grid      the uniform grids of e and ė
              e_terms, e_dot_terms    (m, K_e, 7), (m, K_ė, 7) the input
                          terms sampled on them (``sample_terms``)
              out_of      (n,) the output row pair i uses, or (0,): row 0
              out_means, out_widths   (m', 7) rows [γ1..γ7] (rad) and σ
              y           the uniform grid of u (rad)
              out_mfs     (m', 7, K) the output terms sampled on y
              peaks       (m', 7) the node of y nearest each γ (``peak_nodes``)
    u         (n,) written
    """
    row_of, in_means, e_grid, e_terms, e_dot_grid, e_dot_terms, out_of, out_means, out_widths, y, out_mfs, peaks = rows
    mu_e, mu_e_dot, cuts = np.empty(7), np.empty(7), np.empty(7)
    agg, cells, zs = np.empty(y.size), np.empty(14, np.intp), np.empty(14)
    for i in range(e.size):
        r = row_of[i] if row_of.size > 0 else 0
        o = out_of[i] if out_of.size > 0 else 0
        rule_cuts(e[i], e_dot[i], in_means[r], e_grid, e_terms[r], e_dot_grid, e_dot_terms[r], mu_e, mu_e_dot, cuts)
        u[i] = centroid(y, out_mfs[o], out_means[o], out_widths[o], peaks[o], cuts, agg, cells, zs)


@numba.njit(**_JIT)
def cut_levels(e, e_dot, rows, cuts):
    """Steps 1–3 for n pairs: cuts (n, 7) written, pair by pair; arguments as ``mamdani``."""
    row_of, in_means, e_grid, e_terms, e_dot_grid, e_dot_terms = rows[:6]
    mu_e, mu_e_dot = np.empty(7), np.empty(7)
    for i in range(e.size):
        r = row_of[i] if row_of.size > 0 else 0
        rule_cuts(e[i], e_dot[i], in_means[r], e_grid, e_terms[r], e_dot_grid, e_dot_terms[r], mu_e, mu_e_dot,
                  cuts[i])


@numba.njit(**_LEAF)
def sample_inputs(means, widths, e_grid, e_dot_grid, e_terms, e_dot_terms):
    """The input terms of m rows of means and widths (m, 14) [λ, β] sampled
    on their grids: e_terms (m, K_e, 7), e_dot_terms (m, K_ė, 7) written
    (``sample_terms``)."""
    for r in range(means.shape[0]):
        sample_terms(e_grid, means[r, :7], widths[r, :7], e_terms[r])
        sample_terms(e_dot_grid, means[r, 7:], widths[r, 7:], e_dot_terms[r])


@numba.njit(**_LEAF)
def sample_outputs(means, widths, y, out_mfs, peaks):
    """The output terms of m rows of means and widths (m, 7) [γ] sampled on
    y: out_mfs (m, 7, K) and peaks (m, 7) (``peak_nodes``) written."""
    for r in range(means.shape[0]):
        for j in range(7):
            for k in range(y.size):
                out_mfs[r, j, k] = gaussian(y[k], means[r, j], widths[r, j])
        peak_nodes(y, means[r], peaks[r])


class FuzzyController:
    """Seed Table 1 Mamdani controller: (e, ė) → heading correction Δψ (rad).

    ``evaluate`` and ``evaluate_batch`` are pure: the controller holds only
    its parameters, its grids and its terms sampled on them.
    """

    def __init__(self, params: FuzzyParams | None = None):
        self.params = FuzzyParams() if params is None else params
        p = self.params
        self.e_grid = np.linspace(*p.e_range, p.n_e)
        self.e_dot_grid = np.linspace(*p.e_dot_range, p.n_e_dot)
        self.out_grid = np.linspace(*p.out_range, p.n_out)
        # The controller's own rows, as ``mamdani`` takes them.
        none = np.zeros(0, np.intp)
        self._own = self._sampled(none, np.array([p.lam + p.beta]), np.concatenate([p.widths_e, p.widths_e_dot])[None],
                                  none, np.array([p.out_means]), p.widths_out[None])
        self.out_mfs = self._own[10][0]  # (7, K) the output terms sampled on out_grid
        self._rows = None  # the last evaluate_batch means and their kernel rows

    def _inputs(self, e, e_dot):
        """Validated float arrays of one (broadcast) shape."""
        e = _finite("e", e)
        e_dot = _finite("e_dot", e_dot)
        if e.shape != e_dot.shape:
            try:
                e, e_dot = np.broadcast_arrays(e, e_dot)
            except ValueError:
                raise DataError(f"e and e_dot have shapes {e.shape} and {e_dot.shape}, which do not broadcast") from None
        return e, e_dot

    def cuts(self, e, e_dot):
        """Cut levels (7, ...) of the output terms NB..PB for inputs e (m), ė (m/s)."""
        e, e_dot = self._inputs(e, e_dot)
        cuts = np.empty((e.size, 7))
        cut_levels(_flat(e), _flat(e_dot), self._own, cuts)
        return cuts.T.reshape((7,) + e.shape)

    def table_output(self, e, e_dot, *, check: bool = True):
        """Defuzzified u (rad) in Table 1's own sign (PB > 0); Δψ = −u.

        e, e_dot: arrays of any broadcastable shapes; returns the broadcast
        shape. check=False skips the input validation: e, e_dot must then be
        finite float arrays of one shape (what the caller has already made
        sure of, e.g. the guidance output inside ``twin.control.stack``)."""
        if check:
            e, e_dot = self._inputs(e, e_dot)
        elif e.shape != e_dot.shape:  # the compiled loop reads both by index
            raise DataError(f"e and e_dot have shapes {e.shape} and {e_dot.shape}; give one shape (check=False)")
        u = np.empty(e.shape)
        mamdani(_flat(e), _flat(e_dot), self._own, u.reshape(-1))
        return u

    def evaluate(self, e, e_dot, *, check: bool = True):
        """Heading correction Δψ = −u (rad) for cross-track error e (m) and ė (m/s).

        e, e_dot: arrays of any broadcastable shapes (one call evaluates the
        whole batch); returns an array of the broadcast shape. e > 0 (right
        of the path) with ė ≥ 0 gives Δψ < 0 (turn to port, toward the path).
        check=False: see ``table_output``.
        """
        u = self.table_output(e, e_dot, check=check)
        return np.negative(u, out=u)

    def check_means(self, means) -> np.ndarray:
        """means as a float array (n, 14) or (n, 21), each row validated as
        in FuzzyParams (finite, each group of 7 strictly increasing, inside
        its universe); ParameterError naming the first bad row otherwise."""
        means = _finite("means", means, ParameterError)
        if means.ndim != 2 or means.shape[1] not in (14, 21):
            raise ParameterError(f"means has shape {means.shape}; give (n, 14) rows [λ1..λ7, β1..β7]"
                                 f" or (n, 21) rows [λ1..λ7, β1..β7, γ1..γ7]")
        p = self.params
        groups = [("λ", "lam", means[:, :7], p.e_range, "m"), ("β", "beta", means[:, 7:14], p.e_dot_range, "m/s")]
        if means.shape[1] == 21:
            groups.append(("γ", "out_means", means[:, 14:], p.out_range, "rad"))
        for symbol, name, m, universe, unit in groups:
            bad = ~(np.all(np.diff(m, axis=1) > 0, axis=1) & (m[:, 0] >= universe[0]) & (m[:, 6] <= universe[1]))
            if bad.any():
                i = int(np.argmax(bad))
                _check_increasing(m[i], symbol, name, universe, unit, row=f"means row {i}: ")
        return means

    def evaluate_batch(self, means, e, e_dot, *, check: bool = True):
        """Δψ (rad) for n vehicles, vehicle i using its own means.

        means     (n, 14) rows [λ1..λ7, β1..β7] (m, m/s), or (n, 21) rows
                  that add the output means [γ1..γ7] (rad), each validated
                  as in FuzzyParams; widths follow the means as this
                  controller's do; universes (and, for 14 columns, the
                  output terms) are this controller's
        e, e_dot  (n,) cross-track error (m) and its rate (m/s) of vehicle i
        returns   (n,) Δψ_i, equal to
                  FuzzyController(params.with_means(means[i])).evaluate(e[i], e_dot[i])

        check=False skips the validation: means must then have passed
        ``check_means`` (e.g. once, when a ``ControlStack`` is built) and e,
        e_dot be finite float arrays (n,).
        """
        if check:
            means = self.check_means(means)
            n = means.shape[0]
            e, e_dot = _finite("e", e), _finite("e_dot", e_dot)
            if e.shape != (n,) or e_dot.shape != (n,):
                raise DataError(f"e and e_dot have shapes {e.shape}, {e_dot.shape}; give ({n},) to match means ({n}, {means.shape[1]})")
        rows = self._batch_rows(means)
        n = rows[0].size
        if e.shape != (n,) or e_dot.shape != e.shape:  # the compiled loop reads all by index
            raise DataError(f"e and e_dot have shapes {e.shape}, {e_dot.shape}; give ({n},) to match means")
        u = np.empty(e.shape)
        mamdani(_flat(e), _flat(e_dot), rows, u)
        return np.negative(u, out=u)

    def kernel_rows(self, means=None) -> tuple:
        """What ``mamdani`` takes of this controller after the inputs (see
        there), for its own means (None: one row for every pair) or for mean
        rows (n, 14 or 21) that passed ``check_means`` (pair i: row i)."""
        return self._own if means is None else self._batch_rows(means)

    def _batch_rows(self, means):
        """The kernel rows of mean rows (n, 14 or 21): 14 columns take this
        controller's output terms; the widths follow the means as this
        controller's do; the input and the output terms are sampled once per
        distinct row of each (``row_of``, ``out_of`` map the n pairs to
        them). Those of the last means are kept, since a batch keeps its
        means for a whole run."""
        last = self._rows
        if last is not None and last[0].shape == means.shape and np.array_equal(last[0], means):
            return last[1]
        p = self.params
        inputs, row_of = np.unique(means[:, :14], axis=0, return_inverse=True)
        m = inputs.shape[0]
        in_widths = np.concatenate([
            auto_widths(inputs[:, :7]) if p.sigma_e is None else np.broadcast_to(p.widths_e, (m, 7)),
            auto_widths(inputs[:, 7:]) if p.sigma_e_dot is None else np.broadcast_to(p.widths_e_dot, (m, 7)),
        ], axis=1)
        if means.shape[1] == 14:
            outputs, out_of, out_widths = self._own[7], self._own[6], self._own[8]
        else:
            outputs, out_of = np.unique(means[:, 14:], axis=0, return_inverse=True)
            out_of = out_of.reshape(-1).astype(np.intp)
            out_widths = auto_widths(outputs) if p.sigma_out is None else np.broadcast_to(p.widths_out, outputs.shape)
        self._rows = (means.copy(), self._sampled(row_of.reshape(-1).astype(np.intp), inputs, in_widths,
                                                  out_of, outputs, out_widths))
        return self._rows[1]

    def _sampled(self, row_of, in_means, in_widths, out_of, out_means, out_widths) -> tuple:
        """The kernel rows of ``mamdani``: input rows of means and widths
        (m, 14), output rows (m', 7), their terms sampled on this
        controller's grids (``sample_inputs``, ``sample_outputs``)."""
        in_means, in_widths = np.ascontiguousarray(in_means), np.ascontiguousarray(in_widths)
        out_means, out_widths = np.ascontiguousarray(out_means), np.ascontiguousarray(out_widths)
        m, m_out = in_means.shape[0], out_means.shape[0]
        e_terms = np.empty((m, self.e_grid.size, 7))
        e_dot_terms = np.empty((m, self.e_dot_grid.size, 7))
        sample_inputs(in_means, in_widths, self.e_grid, self.e_dot_grid, e_terms, e_dot_terms)
        out_mfs = np.empty((m_out, 7, self.out_grid.size))
        peaks = np.empty((m_out, 7), np.intp)
        sample_outputs(out_means, out_widths, self.out_grid, out_mfs, peaks)
        return (row_of, in_means, self.e_grid, e_terms, self.e_dot_grid, e_dot_terms, out_of, out_means, out_widths,
                self.out_grid, out_mfs, peaks)


def _flat(a: np.ndarray) -> np.ndarray:
    """a (float) as a contiguous 1-d array (a view when it already is one)."""
    return np.ascontiguousarray(a, dtype=float).reshape(-1)


def _finite(name, value, error=DataError) -> np.ndarray:
    """value as a float array; ``error`` naming ``name`` if not numeric or not finite."""
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise error(f"{name} = {value!r} is not numeric; give an array of numbers") from None
    if not (math.isfinite(a) if a.ndim == 0 else np.isfinite(a).all()):
        at = tuple(int(i) for i in np.argwhere(~np.isfinite(a))[0]) if a.ndim else ()
        raise error(f"{name} holds a non-finite value {a[at]} at index {at}; it must be finite")
    return a


def skfuzzy_reference(controller: FuzzyController):
    """The same controller built with scikit-fuzzy's control API (the
    independent reference of the tests and the benchmark): the same
    universes, Gaussian terms and Table 1 rules. Returns a
    ``ControlSystemSimulation`` whose output "u" is Table 1's variable
    (Δψ = −u). Needs scikit-fuzzy (the ``test`` extra)."""
    import skfuzzy as fuzz
    from skfuzzy import control as ctrl

    p = controller.params
    e = ctrl.Antecedent(controller.e_grid, "e")
    e_dot = ctrl.Antecedent(controller.e_dot_grid, "e_dot")
    out = ctrl.Consequent(controller.out_grid, "u", defuzzify_method="centroid")
    for var, means, sigmas in ((e, p.lam, p.widths_e), (e_dot, p.beta, p.widths_e_dot), (out, p.out_means, p.widths_out)):
        for label, m, s in zip(TERMS, means, sigmas):
            var[label] = fuzz.gaussmf(var.universe, m, s)
    rules = [ctrl.Rule(e[TERMS[a]] & e_dot[TERMS[b]], out[TABLE_1[a][b]]) for a in range(7) for b in range(7)]
    return ctrl.ControlSystemSimulation(ctrl.ControlSystem(rules))
