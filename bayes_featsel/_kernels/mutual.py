r"""Posterior moments of a conditional mutual information under a Dirichlet (floor 0).

Model (b) of the coherent posterior of Δ_f (DESIGN §3): within each coarse context c of
Φ−f, the fine cells (v, a) — every value v of f, observed or not, times every action — carry
one Dirichlet, p_c ~ Dir(β_c) with β_cva = n_cva + α⁰_a.  Then

.. math::
    I_c = H(V) + H(A) - H(V, A) \ge 0

is the mutual information of the value and the action inside c (all entropies of p_c), and
Δ_f = Σ_c w_c I_c with the data weights w_c = n_c/N.  By aggregation the coarse row is
Dir(n_c· + K_f·α⁰) and each fine row's conditional is Dir(n_cv· + α⁰), independent of the
row masses (neutrality).

Mean (exact).  With ρ_v = Σ_a β_va, γ_a = Σ_v β_va, B = Σ β:

.. math::
    E[I_c] = \psi(B+1) + \frac{1}{B}\Big[\sum_{va}\beta_{va}\psi(\beta_{va}+1)
      - \sum_v \rho_v\psi(\rho_v+1) - \sum_a \gamma_a\psi(\gamma_a+1)\Big].

Variance (exact for B ≤ :data:`EXACT_BELOW`).  Var = E[H_V²] + E[H_A²] + E[H_VA²]
+ 2E[H_V H_A] − 2E[H_V H_VA] − 2E[H_A H_VA] − E[I]².  The squares are the Dirichlet entropy
second moments; the nested pairs follow from H_VA = H_V + Σ_v r_v h_v (h_v the entropy of row
v's conditional, independent of r):

.. math::
    E[H_V H_{VA}] = E[H_V^2] + \sum_v E[h_v]\,E[H_V r_v],\quad
    E[H_V r_v] = -\frac{\rho_v}{B(B+1)}\big(T_V + 1 + \psi(\rho_v+1) - \psi(B+2)\big),

:math:`T_V = \sum_u \rho_u(\psi(\rho_u+1) - \psi(B+2))`, and the same over actions.  The
crossed pair is a sum over cells of E[r ln r · c ln c] (r the row, c the column through the
cell): size-biasing by r·c = x² + xy + xz + yz (x the cell, y the rest of its row, z the rest
of its column) turns each into E[ln r ln c] under a shifted Dirichlet, and with (x, y, z) of
parameters (b_x, b_y, b_z), B₃ = b_x + b_y + b_z,

.. math::
    \operatorname{Cov}(\ln r, \ln c) = \psi'(B_3) - \psi'(B) + S
      - (\psi(b_x+b_z) - \psi(B_3))(\psi(b_x+b_y) - \psi(B_3)),\quad
    S = \sum_{k\ge1}\frac{1}{k}\frac{(b_y)_k}{(B_3)_k}\,[\psi(B_3+k) - \psi(b_x+b_y+k)]

(S is symmetric in b_y, b_z; the smaller one is expanded, and the tail past the last term is
added by Euler–Maclaurin on its k^(−2−b_x−b_z) decay).  For integer counts the crossed terms
of small cells repeat across contexts (thin contexts hold a few counts), so they are cached on
the integer lattice of (cell, rest of row, rest of column) counts.

Variance (B > :data:`EXACT_BELOW`).  The exact sum cancels there (E[I²] ≈ E[I]² to
1/B² relative), so the second-order expansion of Hutter & Zaffalon (2005) is used, with π the
posterior mean and L_va = ln(π_va / (π_v· π_·a)):

.. math::
    Var[I] \approx \frac{K - J^2}{B+1} + \frac{M + (r-1)(s-1)(\tfrac12 - J) - Q}{(B+1)(B+2)},

J = Σ π L, K = Σ π L², M = Σ (1/β_va − 1/ρ_v − 1/γ_a + 1/B) β_va L_va,
Q = 1 − Σ π_va²/(π_v· π_·a), r and s the numbers of values and actions.  Where every cell
holds many counts they agree to better than 0.3 % of the sd from B ≈ 10³ on; the expansion is
18–56 % off for thin tables, and it also fails where some values hold almost no mass (a value
never observed in a context of many counts: measured 66 % off in sd at B = 6·10⁴, where the
exact form matches a Monte Carlo), which is why the exact form is kept up to 10⁵ counts, the
most where its cancellation was measured harmless.  Above that, such values still make the
variance approximate.

All entropies here are in nats.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from bayes_featsel._kernels.rng import gamma, log_gamma, stream
from bayes_featsel._kernels.sampling import LOG_SPACE_BELOW
from bayes_featsel._kernels.special import _digamma, _trigamma

#: Contexts with B = n_c + K_f·Σα⁰ above this use the second-order expansion for Var[I].
EXACT_BELOW = 1.0e5

#: Integer counts up to this (per cell, rest of row, rest of column) use the lattice cache.
LATTICE_MAX = 40

_MAX_TERMS = 1_000_000


def new_cache(n_classes: int) -> np.ndarray:
    """An empty lattice cache for :func:`mutual_information_moments` (NaN = not computed)."""
    side = LATTICE_MAX + 3
    return np.full((n_classes, side, side, side, 3), np.nan)


@njit(cache=True)
def _series(bx: float, by: float, bz: float) -> float:
    """S(b_x, b_y, b_z) of the module docstring (symmetric in b_y, b_z)."""
    if by > bz:
        by, bz = bz, by
    if by <= 0.0:
        return 0.0
    b3 = bx + by + bz
    q = 2.0 + bx + bz
    lead = bx + by
    pk = 1.0
    dk = _digamma(b3) - _digamma(lead)
    s = 0.0
    t = 0.0
    k = 0
    while k < _MAX_TERMS:
        k += 1
        pk *= (by + k - 1.0) / (b3 + k - 1.0)
        # ψ(B₃+k) − ψ(b_x+b_y+k) by its recurrence, as one quotient (no cancellation)
        dk -= bz / ((b3 + k - 1.0) * (lead + k - 1.0))
        t = pk * dk / k
        s += t
        # a fast (geometric) decay stops at 1e-17; a slow power law (small parameters) stops
        # at 1e-12 after 50 terms, and its Euler–Maclaurin tail below keeps S to ~1e-11
        if t <= 1e-17 * s or (k >= 50 and t <= 1e-12 * s) or t < 1e-300:
            break
    # Euler–Maclaurin tail of a k^(−q) decay past the last term
    return s + t * (k / (q - 1.0) - 0.5 + q / (12.0 * k))


@njit(cache=True)
def _crossed_parts(bx: float, by: float, bz: float) -> tuple[float, float, float]:
    """(G, ψ(b_x+b_y), ψ(b_x+b_z)): E[ln r ln c] = G − ψ′(B) + (P₁ − ψ(B))(P₂ − ψ(B))."""
    b3 = bx + by + bz
    p1 = _digamma(bx + by)
    p2 = _digamma(bx + bz)
    p3 = _digamma(b3)
    g = _trigamma(b3) + _series(bx, by, bz) - (p2 - p3) * (p1 - p3)
    return g, p1, p2


@njit(cache=True)
def _log_product_mean(
    bx: float, by: float, bz: float, psi_b: float, tri_b: float,
    cache: np.ndarray, ix: int, iy: int, iz: int,
) -> float:
    """E[ln r ln c] under a Dirichlet with cell/row-rest/column-rest (b_x, b_y, b_z), total B.

    ``psi_b``, ``tri_b`` are ψ(B), ψ′(B).  With ``ix >= 0`` the parts come from the lattice
    ``cache[ix, iy, iz]`` (NaN until first computed).
    """
    if ix >= 0:
        entry = cache[ix, iy, iz]
        if np.isnan(entry[0]):
            g, p1, p2 = _crossed_parts(bx, by, bz)
            entry[0] = g
            entry[1] = p1
            entry[2] = p2
        g, p1, p2 = entry[0], entry[1], entry[2]
    else:
        g, p1, p2 = _crossed_parts(bx, by, bz)
    return g - tri_b + (p1 - psi_b) * (p2 - psi_b)


@njit(cache=True)
def _entropy_m12(vals: np.ndarray, mult: np.ndarray, n: int) -> tuple[float, float]:
    """E[H] and E[H²] of Dir(vals[:n]) where entry k appears ``mult[k]`` times."""
    total = 0.0
    npos = 0.0
    for k in range(n):
        if vals[k] > 0.0:
            total += mult[k] * vals[k]
            npos += mult[k]
    if npos <= 1.0:
        return 0.0, 0.0
    psi2 = _digamma(total + 2.0)
    jac = _trigamma(total + 2.0)
    s_mean = 0.0
    su = 0.0
    sa2u2 = 0.0
    sa2 = 0.0
    diag = 0.0
    for k in range(n):
        a = vals[k]
        if a <= 0.0:
            continue
        m = mult[k]
        p1 = _digamma(a + 1.0)
        s_mean += m * a * p1
        u = p1 - psi2
        su += m * a * u
        sa2u2 += m * a * a * u * u
        sa2 += m * a * a
        u2 = u + 1.0 / (a + 1.0)
        diag += m * a * (a + 1.0) * (u2 * u2 + _trigamma(a + 2.0) - jac)
    mean = _digamma(total + 1.0) - s_mean / total
    cross = su * su - sa2u2 - jac * (total * total - sa2)
    return mean, (cross + diag) / (total * (total + 1.0))


@njit(cache=True)
def _lattice_index(count: float, limit: int) -> int:
    """``count`` as a lattice index when it is an integer in [0, limit], else −1."""
    if count >= 0.0 and count <= limit and count == np.floor(count):
        return int(count)
    return -1


@njit(cache=True)
def _second_order_var(
    cells: np.ndarray, r: int, u: float, a0: np.ndarray, rho: np.ndarray, gam: np.ndarray,
    b: float,
) -> float:
    """Hutter & Zaffalon's second-order Var[I] (module docstring) with multiplicities."""
    n_act = a0.shape[0]
    a0sum = 0.0
    for a in range(n_act):
        a0sum += a0[a]
    j = 0.0
    kk = 0.0
    m = 0.0
    q = 1.0
    n_rows = 0.0
    n_cols = 0.0
    for a in range(n_act):
        if gam[a] > 0.0:
            n_cols += 1.0
    for v in range(r + 1):
        mult = 1.0 if v < r else u
        if mult == 0.0:
            continue
        row_total = rho[v] if v < r else a0sum
        if row_total > 0.0:
            n_rows += mult
        for a in range(n_act):
            beta = cells[v, a] if v < r else a0[a]
            if beta <= 0.0:
                continue
            lg = np.log(beta * b / (row_total * gam[a]))
            pi = beta / b
            j += mult * pi * lg
            kk += mult * pi * lg * lg
            m += mult * (1.0 / beta - 1.0 / row_total - 1.0 / gam[a] + 1.0 / b) * beta * lg
            q -= mult * beta * beta / (row_total * gam[a])
    first = (kk - j * j) / (b + 1.0)
    second = (m + (n_rows - 1.0) * (n_cols - 1.0) * (0.5 - j) - q) / ((b + 1.0) * (b + 2.0))
    return first + second


@njit(cache=True)
def mutual_information_moments(
    rows: np.ndarray, starts: np.ndarray, n_values: int, a0: np.ndarray, action_class: np.ndarray,
    cache: np.ndarray, variance: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """E[I_c] and Var[I_c] (nats) of every coarse context c under model (b).

    Parameters
    ----------
    rows : (m, |A|) float64
        Counts n_cv· of the observed fine contexts, grouped by coarse context.
    starts : (G + 1,) int64
        Group c holds ``rows[starts[c]:starts[c+1]]`` (its observed values of f).
    n_values : int
        K_f; the K_f − (observed) values of a group are rows of α⁰ alone.
    a0 : (|A|,) float64
        α⁰ per action (≥ 0).
    action_class : (|A|,) int64
        Lattice-cache class of each action (actions with equal α⁰ share one).
    cache : np.ndarray
        Lattice cache from :func:`new_cache` (one class per action class), filled here; it
        depends on K_f and α⁰ only, so it may be kept across calls with the same pair.
    variance : bool
        Compute Var[I_c] too (else zeros).

    Returns
    -------
    (mean, var) : (G,) float64 each
    """
    n_groups = starts.shape[0] - 1
    n_act = rows.shape[1]
    mean = np.zeros(n_groups)
    var = np.zeros(n_groups)
    a0sum = 0.0
    for a in range(n_act):
        a0sum += a0[a]
    lim = LATTICE_MAX
    # the α⁰-only row's conditional entropy moments, shared by every unobserved value
    ones = np.ones(n_act)
    h0, _ = _entropy_m12(a0, ones, n_act)
    max_rows = 0
    for c in range(n_groups):
        max_rows = max(max_rows, starts[c + 1] - starts[c])
    cells = np.empty((max_rows + 1, n_act))
    rho = np.empty(max_rows + 1)
    gam = np.empty(n_act)
    ncol = np.empty(n_act)
    flat = np.empty((max_rows + 1) * n_act)
    fmult = np.empty((max_rows + 1) * n_act)
    vals = np.empty(max(max_rows + 1, n_act))
    vmult = np.empty(max(max_rows + 1, n_act))
    hv = np.empty(max_rows + 1)
    for c in range(n_groups):
        lo = starts[c]
        r = starts[c + 1] - lo
        u = float(n_values - r)
        total_n = 0.0
        ncol[:] = 0.0
        for i in range(r):
            rho_i = 0.0
            for a in range(n_act):
                x = rows[lo + i, a]
                cells[i, a] = x + a0[a]
                rho_i += cells[i, a]
                ncol[a] += x
                total_n += x
            rho[i] = rho_i
        b = total_n + n_values * a0sum
        n_cols = 0
        for a in range(n_act):
            gam[a] = ncol[a] + n_values * a0[a]
            if gam[a] > 0.0:
                n_cols += 1
        n_rows = r + (n_values - r if a0sum > 0.0 else 0)
        if n_cols <= 1 or n_rows <= 1:
            continue  # one action or one value with mass: I_c = 0 in every draw, exactly
        psi_b1 = _digamma(b + 1.0)
        # mean: ψ(B+1) + [Σ β ψ(β+1) − Σ ρ ψ(ρ+1) − Σ γ ψ(γ+1)] / B
        acc = 0.0
        for i in range(r):
            acc -= rho[i] * _digamma(rho[i] + 1.0)
            for a in range(n_act):
                if cells[i, a] > 0.0:
                    acc += cells[i, a] * _digamma(cells[i, a] + 1.0)
        if u > 0.0:
            if a0sum > 0.0:
                acc -= u * a0sum * _digamma(a0sum + 1.0)
            for a in range(n_act):
                if a0[a] > 0.0:
                    acc += u * a0[a] * _digamma(a0[a] + 1.0)
        for a in range(n_act):
            if gam[a] > 0.0:
                acc -= gam[a] * _digamma(gam[a] + 1.0)
        m_i = psi_b1 + acc / b
        mean[c] = m_i
        if not variance:
            continue
        if b > EXACT_BELOW:
            var[c] = max(_second_order_var(cells, r, u, a0, rho, gam, b), 0.0)
            continue
        # --- squares: E[H_V²], E[H_A²], E[H_VA²]
        for i in range(r):
            vals[i] = rho[i]
            vmult[i] = 1.0
        vals[r] = a0sum
        vmult[r] = u
        ev, ev2 = _entropy_m12(vals, vmult, r + 1)
        for a in range(n_act):
            vals[a] = gam[a]
            vmult[a] = 1.0
        ea, ea2 = _entropy_m12(vals, vmult, n_act)
        k = 0
        for i in range(r):
            for a in range(n_act):
                flat[k] = cells[i, a]
                fmult[k] = 1.0
                k += 1
        for a in range(n_act):
            flat[k] = a0[a]
            fmult[k] = u
            k += 1
        eva, eva2 = _entropy_m12(flat, fmult, k)
        # --- nested pairs
        psi_b2 = _digamma(b + 2.0)
        norm = b * (b + 1.0)
        t_v = 0.0
        for i in range(r):
            t_v += rho[i] * (_digamma(rho[i] + 1.0) - psi_b2)
        psi_a0 = _digamma(a0sum + 1.0) if a0sum > 0.0 else 0.0
        if u > 0.0 and a0sum > 0.0:
            t_v += u * a0sum * (psi_a0 - psi_b2)
        ev_va = ev2
        for i in range(r):
            hv_i, _ = _entropy_m12(cells[i], ones, n_act)
            hv[i] = hv_i
            ev_va -= hv_i * rho[i] / norm * (t_v + 1.0 + _digamma(rho[i] + 1.0) - psi_b2)
        if u > 0.0 and a0sum > 0.0:
            ev_va -= u * h0 * a0sum / norm * (t_v + 1.0 + psi_a0 - psi_b2)
        t_a = 0.0
        for a in range(n_act):
            if gam[a] > 0.0:
                t_a += gam[a] * (_digamma(gam[a] + 1.0) - psi_b2)
        ea_va = ea2
        for a in range(n_act):
            if gam[a] <= 0.0:
                continue
            for i in range(r):
                vals[i] = cells[i, a]
                vmult[i] = 1.0
            vals[r] = a0[a]
            vmult[r] = u
            ha, _ = _entropy_m12(vals, vmult, r + 1)
            ea_va -= ha * gam[a] / norm * (t_a + 1.0 + _digamma(gam[a] + 1.0) - psi_b2)
        # --- crossed pair: Σ over cells of E[r ln r · c ln c]
        bs = b + 2.0
        psi_bs = _digamma(bs)
        tri_bs = _trigamma(bs)
        cross = 0.0
        for i in range(r + 1):
            mult = 1.0 if i < r else u
            if mult == 0.0:
                continue
            row_total = rho[i] if i < r else a0sum
            for a in range(n_act):
                bx = cells[i, a] if i < r else a0[a]
                by = row_total - bx
                bz = gam[a] - bx
                # integer counts of the cell, the rest of its row, the rest of its column
                nx = bx - a0[a]
                ix = _lattice_index(nx, lim)
                iy = _lattice_index(by - (a0sum - a0[a]), lim)
                iz = _lattice_index(bz - (n_values - 1) * a0[a], lim)
                if ix < 0 or iy < 0 or iz < 0:
                    ix = -1
                cls = cache[action_class[a]]
                term = 0.0
                if bx > 0.0:
                    term += bx * (bx + 1.0) * _log_product_mean(
                        bx + 2.0, by, bz, psi_bs, tri_bs, cls, ix + 2 if ix >= 0 else -1, iy, iz
                    )
                    if by > 0.0:
                        term += bx * by * _log_product_mean(
                            bx + 1.0, by + 1.0, bz, psi_bs, tri_bs, cls,
                            ix + 1 if ix >= 0 else -1, iy + 1, iz,
                        )
                    if bz > 0.0:
                        term += bx * bz * _log_product_mean(
                            bx + 1.0, by, bz + 1.0, psi_bs, tri_bs, cls,
                            ix + 1 if ix >= 0 else -1, iy, iz + 1,
                        )
                if by > 0.0 and bz > 0.0:
                    term += by * bz * _log_product_mean(
                        bx, by + 1.0, bz + 1.0, psi_bs, tri_bs, cls, ix, iy + 1, iz + 1
                    )
                cross += mult * term / norm
        second = ev2 + ea2 + eva2 + 2.0 * cross - 2.0 * ev_va - 2.0 * ea_va
        var[c] = max(second - m_i * m_i, 0.0)
    return mean, var


@njit(parallel=True, cache=True)
def mutual_information_draws(
    rows: np.ndarray, starts: np.ndarray, group_values: np.ndarray, group_weight: np.ndarray,
    group_feature: np.ndarray, n_features: int, a0: np.ndarray, seeds: np.ndarray,
) -> np.ndarray:
    """Draws of Δ_f = Σ_c w_c I_c for every feature, each I_c from one draw of p_c.

    Parameters
    ----------
    rows : (m, |A|) float64
        Observed fine rows, grouped by coarse context (all features' groups concatenated).
    starts : (G + 1,) int64
        Group bounds in ``rows``.
    group_values, group_feature : (G,) int64
        K_f and the feature index f of each group.
    group_weight : (G,) float64
        w_c = n_c/N of each group within its feature.
    n_features : int
        Number of features.
    a0 : (|A|,) float64
        α⁰ per action.
    seeds : (D,) uint64
        Per-draw seeds; draw d uses the stream ``rng.stream(seeds[d], d)``.

    Returns
    -------
    (D, n_features) float64
        Every entry is a weighted sum of mutual informations, ≥ 0 up to rounding (nothing
        is clipped).
    """
    n_draws = seeds.shape[0]
    n_groups = starts.shape[0] - 1
    n_act = rows.shape[1]
    max_values = 1
    for c in range(n_groups):
        max_values = max(max_values, group_values[c])
    small = False
    for a in range(n_act):
        if 0.0 < a0[a] < LOG_SPACE_BELOW:
            small = True
    out = np.zeros((n_draws, n_features))
    for d in prange(n_draws):
        state = stream(seeds[d], d)
        g = np.empty((max_values, n_act))
        col = np.empty(n_act)
        acc = np.zeros(n_features)
        for c in range(n_groups):
            lo = starts[c]
            r = starts[c + 1] - lo
            k_f = group_values[c]
            log_space = small
            if not log_space:
                for i in range(r):
                    for a in range(n_act):
                        x = rows[lo + i, a] + a0[a]
                        if 0.0 < x < LOG_SPACE_BELOW:
                            log_space = True
            # draw every cell (log variates, shifted by their maximum, in the log-space case)
            top = -np.inf
            for v in range(k_f):
                for a in range(n_act):
                    beta = (rows[lo + v, a] if v < r else 0.0) + a0[a]
                    if beta <= 0.0:
                        g[v, a] = -np.inf if log_space else 0.0
                    elif log_space:
                        lg = log_gamma(beta, state)
                        g[v, a] = lg
                        top = max(top, lg)
                    else:
                        g[v, a] = gamma(beta, state)
            s_cell = 0.0
            s_row = 0.0
            total = 0.0
            for a in range(n_act):
                col[a] = 0.0
            for v in range(k_f):
                row_total = 0.0
                for a in range(n_act):
                    if log_space:
                        if g[v, a] == -np.inf:
                            continue
                        x = np.exp(g[v, a] - top)
                        s_cell += x * (g[v, a] - top)
                    else:
                        x = g[v, a]
                        if x <= 0.0:
                            continue
                        s_cell += x * np.log(x)
                    row_total += x
                    col[a] += x
                if row_total > 0.0:
                    s_row += row_total * np.log(row_total)
                total += row_total
            s_col = 0.0
            for a in range(n_act):
                if col[a] > 0.0:
                    s_col += col[a] * np.log(col[a])
            if total > 0.0:
                info = (s_cell - s_row - s_col) / total + np.log(total)
                acc[group_feature[c]] += group_weight[c] * info
        out[d, :] = acc
    return out
