"""Roots of the secular equation: the quantum responsibilities in ``O(K m)``.

Private. The matrix ``A = diag(s - gamma) + gamma 1 1^T`` of eqs. (21) and
(32) of Chatzis et al. (2012) is diagonal plus rank one, so its
eigenvalues are the roots of the secular equation

.. math::

    1 + \\gamma \\sum_k \\frac{1}{(s_k - \\gamma) - \\lambda} = 0

(one per gap between consecutive poles ``s_k - gamma`` and one above the
largest) and the eigenvector of ``lambda`` has components proportional to
``1 / (s_k - gamma - lambda)``. Two solvers of the same mathematics live here:

:func:`_secular_responsibilities`
    the safeguarded path: every root bracketed and iterated until it is as
    accurate as double precision allows;
:func:`_fast_secular_responsibilities`
    the batch path: all rows and roots iterated at once with early exits,
    every root verified by an exact evaluation at the end; rows that fail
    are recomputed by the safeguarded path.

Both take rows shifted to maximum 0 and ``gamma > 0``; the choice between
them and the ``eigh`` reference is made by ``lfdtext.quantum._solvers.solve``.

References
----------
Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381.
"""
from __future__ import annotations

import numpy as np

_EPS = np.finfo(np.float64).eps
# Eigenvalues more than this many nats below the largest one are skipped:
# their weight exp(-37) ~ 8.5e-17 is below double precision relative to 1.
_NEGLIGIBLE = 37.0
# Exactly tied poles are separated by this relative amount (a perturbation of
# the input far below the accuracy of any log-density).
_MIN_GAP = 2.0 ** -48
_MAX_ITER = 100


# ---------------------------------------------------------------- secular path
def _separate_ties(p: np.ndarray) -> np.ndarray:
    """Push apart exactly (or almost exactly) tied sorted poles, top pole fixed."""
    scale = np.maximum(1.0, np.abs(p))
    if not np.any(np.diff(p, axis=1) < _MIN_GAP * scale[:, 1:]):
        return p
    p = p.copy()
    for j in range(p.shape[1] - 2, -1, -1):
        p[:, j] = np.minimum(p[:, j], p[:, j + 1] - _MIN_GAP * scale[:, j + 1])
    return p


def _top_root(p: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Largest root of the secular equation, as the offset from the top pole.

    With ``G(delta) = gamma sum_k 1 / (delta - Delta_k)`` (``Delta_k <= 0`` the
    poles relative to the top one), the root solves ``G = 1``. ``1 / G`` is an
    increasing concave function of ``delta``, so Newton's method on
    ``1/G - 1`` started at the lower bound ``delta = gamma`` climbs
    monotonically to the root.

    Returns ``delta`` (N,) and ``t = 1 / (delta - Delta)`` (N, K).
    """
    Dt = p - p[:, -1:]
    n, k = p.shape
    delta = np.full(n, gamma)
    t = np.empty_like(Dt)
    active = None
    for _ in range(_MAX_ITER):
        if active is None:
            # Dense phase: update every row in place (cheaper than gathering
            # the unconverged rows while most of them are still moving).
            np.subtract(delta[:, None], Dt, out=t)
            np.reciprocal(t, out=t)
            G = gamma * t.sum(axis=1)
            G2 = gamma * np.einsum("nk,nk->n", t, t)
            step = G * (G - 1.0) / G2
            delta += step
            done = (np.abs(step) <= 4.0 * _EPS * delta) | (np.abs(G - 1.0) <= 8.0 * k * _EPS * G)
            if done.all():
                break
            if 2 * done.sum() > n:
                active = np.flatnonzero(~done)
        else:
            ta = 1.0 / (delta[active, None] - Dt[active])
            G = gamma * ta.sum(axis=1)
            G2 = gamma * np.einsum("nk,nk->n", ta, ta)
            step = G * (G - 1.0) / G2
            new = delta[active] + step
            delta[active] = new
            done = (np.abs(step) <= 4.0 * _EPS * new) | (np.abs(G - 1.0) <= 8.0 * k * _EPS * G)
            active = active[~done]
            if active.size == 0:
                break
    t = 1.0 / (delta[:, None] - Dt)
    return delta, t


def _interior_roots(p: np.ndarray, gamma: float, rows: np.ndarray, gap: np.ndarray,
                    mu_top: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots of the secular equation in the gaps ``(p[r, a], p[r, a + 1])``.

    Each root is written as ``p[origin] + delta`` with ``origin`` the nearer
    end of its gap. Iterates a rational model that keeps the two poles
    bounding the gap exact and fits the remaining poles on each side by one
    pole at the gap's end (value and slope matched), inside a shrinking
    bracket with bisection as a fallback (:func:`_interior_step`).

    Returns ``delta`` (R,), ``origin`` (R,) sorted-pole indices, and
    ``t = 1 / (Delta - delta)`` (R, K) at the root.
    """
    r_count, k = rows.size, p.shape[1]
    P = p[rows]                                           # (R, K)
    lo_val = P[np.arange(r_count), gap]
    hi_val = P[np.arange(r_count), gap + 1]
    width = hi_val - lo_val                               # > 0 after _separate_ties
    # Which half of the gap holds the root: f is increasing on the gap.
    t = 1.0 / ((P - lo_val[:, None]) - 0.5 * width[:, None])
    f_mid = 1.0 + gamma * t.sum(axis=1)
    from_hi = f_mid < 0.0
    origin = gap + from_hi
    D = P - np.where(from_hi, hi_val, lo_val)[:, None]   # poles relative to origin
    sgn = np.where(from_hi, -1.0, 1.0)
    half = 0.5 * width
    delta = sgn * half
    # the state of every unconverged root (see _interior_step), compacted as
    # they converge: poles relative to the origin, left-of-gap mask, side,
    # width, gap ends in the origin frame, origin pole, top eigenvalue,
    # bracket and iterate
    state = (D, (np.arange(k)[None, :] <= gap[:, None]).astype(np.float64), sgn, width,
             np.where(from_hi, -width, 0.0), np.where(from_hi, 0.0, width),
             np.where(from_hi, hi_val, lo_val) - gamma, mu_top[rows],
             np.where(from_hi, -half, 0.0), np.where(from_hi, 0.0, half), delta.copy())
    idx = np.arange(r_count)
    frozen = np.zeros(r_count, bool)
    for _ in range(_MAX_ITER):
        x, done, blo, bhi = _interior_step(state, gamma)
        # converged roots stay frozen until the arrays are compacted
        x = np.where(frozen, state[-1], x)
        done |= frozen
        state = state[:-3] + (blo, bhi, x)
        n_done = int(done.sum())
        if n_done == done.size:
            delta[idx] = x
            break
        if 4 * n_done >= done.size:   # compact once a quarter has converged
            delta[idx[done]] = x[done]
            keep = ~done
            idx = idx[keep]
            state = tuple(a[keep] for a in state)
            frozen = np.zeros(idx.size, bool)
        else:
            frozen = done
    else:
        delta[idx] = state[-1]
    t = 1.0 / (D - delta[:, None])
    return delta, origin, t


def _interior_step(state: tuple, gamma: float
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One step of :func:`_interior_roots` for every root of ``state``.

    ``state = (D, L, sg, wd, el, eh, po, mt, blo, bhi, dl)``: poles relative
    to the origin (R, K), mask of the poles left of the gap (R, K), side of
    the origin (+1 lower end, -1 upper), gap width, gap ends in the origin
    frame, origin pole, top eigenvalue, bracket ``(blo, bhi)`` and iterate
    ``dl``. Returns the next iterate, whether each root has converged, and
    the bracket updated by the sign of the secular function at ``dl``.
    """
    Dc, Lc, sg, wd, el, eh, po, mt, blo, bhi, dl = state
    k = Dc.shape[1]
    ta = Dc - dl[:, None]
    np.reciprocal(ta, out=ta)
    ta2 = ta * ta
    tot = gamma * ta.sum(axis=1)
    psi1 = gamma * np.einsum("rk,rk->r", ta, Lc)      # poles left of the gap (< 0)
    psi2 = tot - psi1                                 # poles right of it (> 0)
    dtot = gamma * ta2.sum(axis=1)
    dpsi1 = gamma * np.einsum("rk,rk->r", ta2, Lc)
    dpsi2 = dtot - dpsi1
    f = 1.0 + tot
    # rounding bound of f: once |f| is below it, delta is as good as it gets
    f_err = 8.0 * k * _EPS * (1.0 + psi2 - psi1)
    below = f < 0.0
    blo = np.where(below, dl, blo)
    bhi = np.where(below, bhi, dl)
    u = el - dl
    w = eh - dl
    b1 = dpsi1 * u * u
    b2 = dpsi2 * w * w
    c = 1.0 + (psi1 - dpsi1 * u) + (psi2 - dpsi2 * w)
    # Model root, written as y = |offset from origin| in (0, g).
    pos = sg > 0
    cc = sg * c
    bb1 = np.where(pos, b1, b2)
    bb2 = np.where(pos, b2, b1)
    B = cc * wd + bb1 + bb2
    C = bb1 * wd
    sq = np.sqrt(np.maximum(B * B - 4.0 * cc * C, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.where(B >= 0.0, 2.0 * C / (B + sq), (B - sq) / (2.0 * cc))
    x = sg * y
    bad = ~((x > blo) & (x < bhi))
    x = np.where(bad, 0.5 * (blo + bhi), x)
    at_root = np.abs(f) <= f_err
    x = np.where(at_root, dl, x)
    # A root of small weight w needs only ~1e-17 / w accuracy in its
    # contribution w * v_k^2 (relative error of v^2 ~ step / |x|).
    tol = np.maximum(4.0 * _EPS, 1e-17 / np.maximum(
        np.exp(np.minimum(po + x - mt, 0.0)), 1e-300)) * np.abs(x)
    done = at_root | (np.abs(x - dl) <= tol)
    done |= bhi - blo <= 4.0 * _EPS * np.maximum(np.abs(blo), np.abs(bhi))
    return x, done, blo, bhi


def _secular_responsibilities(s: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """Quantum responsibilities and ``log tr exp`` for rows with maximum 0, gamma > 0."""
    n, k = s.shape
    order = np.argsort(s, axis=1, kind="stable")
    p = _separate_ties(np.take_along_axis(s, order, axis=1))   # ascending, p[:, -1] = 0

    # Largest eigenvalue (always kept): mu_top = p_top - gamma + delta >= 0.
    delta_top, t_top = _top_root(p, gamma)
    mu_top = delta_top - gamma
    v2 = delta_top[:, None] * t_top
    v2 *= v2
    acc = v2 / v2.sum(axis=1, keepdims=True)                   # weight 1
    trace = np.ones(n)

    # Interior eigenvalues in the gaps whose upper pole is not negligible.
    if k > 1:
        n_act = np.minimum((p >= delta_top[:, None] - _NEGLIGIBLE).sum(axis=1), k - 1)
        rows = np.repeat(np.arange(n), n_act)
        if rows.size:
            starts = np.concatenate([[0], np.cumsum(n_act)[:-1]])
            pos = np.arange(rows.size) - np.repeat(starts, n_act)
            gap = (k - 2) - pos
            delta, origin, t = _interior_roots(p, gamma, rows, gap, mu_top)
            mu = p[rows, origin] - gamma + delta
            w = np.exp(mu - mu_top[rows])
            r = delta[:, None] * t
            r *= r
            contrib = r * (w / r.sum(axis=1))[:, None]
            has = n_act > 0
            acc[has] += np.add.reduceat(contrib, starts[has], axis=0)
            trace[has] += np.add.reduceat(w, starts[has])
    resp_sorted = acc / trace[:, None]
    resp = np.empty_like(resp_sorted)
    np.put_along_axis(resp, order, resp_sorted, axis=1)
    return resp, mu_top + np.log(trace)


# ---------------------------------------------------------------- fast secular path
# The batched solver below does the same mathematics as the one above with far
# fewer passes over the (roots, K) arrays: every root is iterated on all rows
# at once, converged roots are dropped in batches, iteration stops once the
# step is below ``_FAST_STEP`` (quadratic convergence: the error is then about
# the square of that), and a last exact evaluation in the caller's column
# order applies one Newton correction and checks that it was negligible
# (``_FAST_ACCEPT``). Rows that fail the check are recomputed by the safeguarded
# solver above, so the fast path never returns a less accurate answer.
_FAST_MAX_ITER = 12
_FAST_STEP = 1e-4
_FAST_ACCEPT = 1e-8
_FAST_BLOCK = 2500


def _relaxed(log_w: np.ndarray, y: np.ndarray, rtol: float) -> np.ndarray:
    """Relative accuracy needed by a root ``y`` (distance to its pole) of weight ``exp(log_w)``.

    Its contribution ``w v_k^2`` changes by about ``w (1 + 2 / y) dy`` for an
    error ``dy``; ``1e-17`` of that is below double precision of the result.
    Capped at 1% (which also keeps the weight estimate within 1%).
    """
    return np.clip(1e-17 * np.exp(np.minimum(-log_w, 700.0)) / (y + 2.0), rtol, 0.01)


def _sorted_poles(s: np.ndarray) -> np.ndarray:
    """Rows sorted ascending, exact ties pushed apart (see :func:`_separate_ties`)."""
    p = np.sort(s, axis=1)
    gaps = p[:, 1:] - p[:, :-1]
    # cheap conservative test first; the exact one only if it fires
    if gaps.min() < _MIN_GAP * max(1.0, -float(p[:, 0].min())):
        p = _separate_ties(p)
    return p


def _fast_top_root(pT: np.ndarray, gamma: float) -> np.ndarray:
    """Largest root ``delta`` of ``gamma sum_k 1 / (delta - p_k) = 1``.

    ``pT`` (K, N) holds the sorted poles of every row in a column (ascending,
    top pole 0). Starts from the root of the two-pole truncation (a lower
    bound) and iterates the rational model that keeps the top pole exact and
    fits all the others by one pole at the second largest (value and slope
    matched), inside a bracket ``[lo, hi]``, ``hi = gamma K``.
    """
    k, n = pT.shape
    d2 = pT[-2].copy()
    bq = d2 + 2.0 * gamma                 # delta^2 - bq delta + gamma d2 = 0, d2 < 0
    sq = np.sqrt(bq * bq - 4.0 * gamma * d2)
    delta = np.where(bq >= 0.0, 0.5 * (bq + sq), -2.0 * gamma * d2 / (sq - bq))
    lo, hi = delta.copy(), np.full(n, gamma * k)
    ones = np.ones(k)
    out, idx, P = delta, None, pT
    for _ in range(_FAST_MAX_ITER):
        t = delta - P                     # (K, m): one root per column
        np.reciprocal(t, out=t)
        g = gamma * (ones @ t)
        S2 = np.einsum("km,km->m", t, t)
        inv = 1.0 / delta
        right = g > 1.0
        np.copyto(lo, delta, where=right)
        np.copyto(hi, delta, where=~right)
        w2 = delta - d2
        dpsi = gamma * (S2 - inv * inv)
        A = 1.0 - g + gamma * inv + dpsi * w2
        B = A * d2 + gamma + dpsi * w2 * w2
        C = gamma * d2
        sq = np.sqrt(B * B - 4.0 * A * C)
        new = np.where(B >= 0.0, (B + sq) / (2.0 * A), 2.0 * C / (B - sq))
        bad = ~((new >= lo) & (new <= hi))
        if bad.any():
            new[bad] = 0.5 * (lo[bad] + hi[bad])
        at_root = np.abs(g - 1.0) <= (8.0 * k * _EPS) * g
        new[at_root] = delta[at_root]
        done = np.abs(new - delta) <= _FAST_STEP * new
        delta = new
        n_done = int(done.sum())
        if n_done == delta.size:
            break
        if 3 * n_done >= delta.size:      # drop the converged rows
            keep = np.flatnonzero(~done)
            if idx is None:
                out, idx = delta.copy(), keep
            else:
                out[idx] = delta
                idx = idx[keep]
            P = np.take(P, keep, axis=1)
            d2, lo, hi, delta = d2[keep], lo[keep], hi[keep], delta[keep]
    if idx is None:
        return delta
    out[idx] = delta
    return out


def _fast_interior_roots(pT: np.ndarray, gamma: float, rows: np.ndarray, gap: np.ndarray,
                         log_w_hi: np.ndarray, near: tuple[np.ndarray, ...]
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Roots in the gaps ``(p[r, gap], p[r, gap + 1])`` as ``origin + tau``.

    ``pT`` (K, N) holds the sorted poles of every row in a column. The
    secular function at the middle of the gap, estimated from the top ``m``
    poles of the row (exact) and a first-order expansion of the others about
    the top root (``near = (pT[-m:], z0, phi0, phi1)``), tells which end is
    the nearer pole (the origin) and gives the first step. Then ``y = |tau|``
    is iterated with exact sums, in the frame where the secular function
    ``F(y)`` increases from ``-inf`` at the origin, with the model
    ``-gamma / y + a + b y`` (origin pole exact, the rest linear), inside a
    bracket with bisection as fallback. ``log_w_hi`` bounds the log weight
    of the eigenvalue: roots of tiny weight need less relative accuracy, and
    roots proven to weigh less than ``e^-37`` are dropped (flag returned).
    Every kept root is checked exactly afterwards by the caller. Returns
    ``tau``, the origin poles and the dropped flags.
    """
    r_count, k = rows.size, pT.shape[0]
    ones = np.ones(k)
    lo_v, hi_v, S1, S2 = _fast_gap_middle(pT, rows, gap, near)
    half = 0.5 * (hi_v - lo_v)
    from_hi = S1 < -1.0 / gamma           # f(middle) < 0: root in the upper half
    sg = np.where(from_hi, -1.0, 1.0)
    org = np.where(from_hi, hi_v, lo_v)
    y = half
    # The whole gap is the bracket: the estimated side may be wrong for roots
    # near the middle (the caller rejects roots left closer to the far end).
    blo, bhi = np.zeros(r_count), 2.0 * half
    lw0 = log_w_hi + (org - hi_v)         # log weight of org + sg * y, less sg * y
    lwmax = log_w_hi.copy()               # proven upper bound of the log weight
    out, negl = np.empty(r_count), np.zeros(r_count, bool)
    idx: np.ndarray | None = None          # the rows still iterated (None: all)
    D: np.ndarray | None = None            # their pole offsets, set with idx
    gone: np.ndarray | None = None
    for it in range(_FAST_MAX_ITER):
        if it:
            t = D - sg * y                # (K, m): one root per column
            np.reciprocal(t, out=t)
            S1 = ones @ t
            S2 = np.einsum("kr,kr->r", t, t)
        S1 *= sg
        F = sg + gamma * S1
        if it:                            # the estimates of step 0 set no bracket
            below = F < 0.0
            np.copyto(blo, y, where=below)
            np.copyto(bhi, y, where=~below)
            # the root is proven below y (sg > 0, F >= 0) or above it (sg < 0, F < 0)
            np.minimum(lwmax, lw0 + sg * y, out=lwmax, where=(sg > 0.0) != below)
            gone = lwmax < -_NEGLIGIBLE   # weight < e^-37: contributes nothing
        new, done = _fast_gap_step(F, S1, S2, y, (blo, bhi), sg, lw0, gamma, k,
                                    exact=it > 0)
        if gone is None:                  # no root is accepted on estimates alone
            done[:] = False
        else:
            done |= gone
        y = new
        n_done = int(done.sum())
        if n_done == y.size:
            break
        if D is None or 2 * n_done >= y.size:   # drop the converged roots
            keep = np.flatnonzero(~done)
            if idx is None or D is None:  # (both None until the first drop)
                out[:] = y
                if gone is not None:
                    negl[:] = gone
                idx = keep
                D = np.take(pT, rows[idx], axis=1)
                D -= org[idx]
            else:
                out[idx] = y
                negl[idx] = gone
                idx = idx[keep]
                D = np.take(D, keep, axis=1)
            y, blo, bhi, sg, lw0 = y[keep], blo[keep], bhi[keep], sg[keep], lw0[keep]
            lwmax = lwmax[keep]
            if gone is not None:
                gone = gone[keep]
    if idx is None:
        out[:] = y
        if gone is not None:
            negl[:] = gone
    else:
        out[idx] = y
        if gone is not None:
            negl[idx] = gone
    return np.where(from_hi, -out, out), org, negl


def _fast_gap_middle(pT: np.ndarray, rows: np.ndarray, gap: np.ndarray,
                     near: tuple[np.ndarray, ...]
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Ends of the gaps of :func:`_fast_interior_roots` and the estimated sum
    of the terms ``1 / (p_k - z)`` and of their squares at their middles:
    the top ``m`` poles exact, the others by their expansion about the top
    root (``near = (pT[-m:], z0, phi0, phi1)``)."""
    lo_v = pT[gap, rows]
    hi_v = pT[gap + 1, rows]
    mid = lo_v + 0.5 * (hi_v - lo_v)
    pnT, z0, phi0, phi1 = near
    t = np.take(pnT, rows, axis=1)
    t -= mid
    np.reciprocal(t, out=t)
    S1 = np.ones(pnT.shape[0]) @ t + phi0[rows] + phi1[rows] * (mid - z0[rows])
    S2 = np.einsum("cr,cr->r", t, t) + phi1[rows]
    return lo_v, hi_v, S1, S2


def _fast_gap_step(F: np.ndarray, S1: np.ndarray, S2: np.ndarray, y: np.ndarray,
                   bracket: tuple[np.ndarray, np.ndarray], sg: np.ndarray, lw0: np.ndarray,
                   gamma: float, k: int, *, exact: bool) -> tuple[np.ndarray, np.ndarray]:
    """The next ``y`` of :func:`_fast_interior_roots` by the model ``-gamma / y
    + a + b y`` (origin pole exact, the rest linear; bisection where it
    leaves the bracket), and whether the step is below the accuracy the
    root's weight needs. ``F`` is the secular function at ``y``, ``S1`` and
    ``S2`` the sums of the terms and of their squares (``exact``: computed,
    not estimated: a root at rounding level keeps its ``y``; ``k`` poles)."""
    blo, bhi = bracket
    inv = 1.0 / y
    a = gamma * (S2 - inv * inv)
    b = (F + gamma * inv) - a * y
    sq = np.sqrt(b * b + 4.0 * gamma * a)
    new = np.where(b >= 0.0, 2.0 * gamma / (b + sq), (sq - b) / (2.0 * a))
    bad = ~((new >= blo) & (new <= bhi))
    if bad.any():
        new[bad] = 0.5 * (blo[bad] + bhi[bad])
    if exact:
        # |F| at rounding level (a lower estimate of the sum of |terms|)
        at_root = np.abs(F) <= (8.0 * k * _EPS) * (1.0 + gamma * (inv + np.abs(S1 + inv)))
        new[at_root] = y[at_root]
    return new, np.abs(new - y) <= _relaxed(lw0 + sg * new, new, _FAST_STEP) * new


def _fast_secular_responsibilities(s: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    """As :func:`_secular_responsibilities` (rows with maximum 0, gamma > 0, K >= 2)."""
    n = s.shape[0]
    # Overflow or 0/0 in a degenerate row only makes its final check fail.
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if n <= _FAST_BLOCK:
            return _fast_secular_core(s, gamma)
        # blocks of rows keep the working arrays in cache
        resp, log_tr = np.empty_like(s), np.empty(n)
        for i in range(0, n, _FAST_BLOCK):
            resp[i:i + _FAST_BLOCK], log_tr[i:i + _FAST_BLOCK] = _fast_secular_core(
                s[i:i + _FAST_BLOCK], gamma)
        return resp, log_tr


def _fast_secular_core(s: np.ndarray, gamma: float) -> tuple[np.ndarray, np.ndarray]:
    from scipy.sparse import csr_matrix as _csr_matrix   # at first use: slow to import

    n, k = s.shape
    ones = np.ones(k)
    p = _sorted_poles(s)
    pT = np.ascontiguousarray(p.T)        # one row's poles per column
    delta = _fast_top_root(pT, gamma)

    # Top eigenvector in the caller's column order, after one Newton step.
    t = delta[:, None] - s
    np.reciprocal(t, out=t)
    g = gamma * (t @ ones)
    S2 = np.einsum("nk,nk->n", t, t)
    corr = (g - 1.0) / (gamma * S2)
    ok = (np.abs(corr) <= _FAST_ACCEPT * delta) | (np.abs(g - 1.0) <= 16.0 * k * _EPS * g)
    z0 = delta.copy()
    delta += corr
    c = t * corr[:, None]                 # 1 / (delta + corr - s) = t / (1 + t corr)
    c += 1.0
    t /= c
    t *= t
    acc = t
    acc /= (t @ ones)[:, None]

    # Interior eigenvalues in the gaps whose upper pole is not negligible.
    n_act = np.minimum((p >= (delta - _NEGLIGIBLE)[:, None]).sum(axis=1), k - 1)
    rows = np.repeat(np.arange(n), n_act)
    indptr = np.zeros(n + 1, np.intp)
    np.cumsum(n_act, out=indptr[1:])
    r_count = rows.size
    gap = (k - 2) - (np.arange(r_count) - indptr[rows])
    hi_v = p[rows, gap + 1]
    near = _near_poles(pT, min(int(n_act.max(initial=0)) + 1, k), z0, g, S2, gamma)
    tau, org, negl = _fast_interior_roots(pT, gamma, rows, gap, hi_v - delta[rows], near)
    if negl.any():                         # proven weight < e^-37: left out
        kept = ~negl
        rows, tau, org, gap, hi_v = rows[kept], tau[kept], org[kept], gap[kept], hi_v[kept]
        r_count = rows.size
        np.cumsum(np.bincount(rows, minlength=n), out=indptr[1:])

    # Their eigenvectors in the caller's column order, after one Newton step.
    t = np.take(s, rows, axis=0)
    t -= org[:, None]
    t -= tau[:, None]
    np.reciprocal(t, out=t)
    S1 = t @ ones
    f = 1.0 + gamma * S1
    corr = -f / (gamma * np.einsum("rk,rk->r", t, t))
    tol = _relaxed(org + tau - delta[rows], np.abs(tau), _FAST_ACCEPT) * np.abs(tau)
    floor = (16.0 * k * _EPS) * (1.0 + gamma * (1.0 / np.abs(tau) + np.abs(S1 + 1.0 / tau)))
    ok_i = (np.abs(corr) <= tol) | (np.abs(f) <= floor)
    # tau is measured from the nearer end (up to 3/4 of the gap: full relative accuracy)
    ok_i &= np.abs(tau) <= 0.75 * (hi_v - p[rows, gap])
    tau += corr
    w = np.exp(org + tau - delta[rows])
    c = t * (-corr)[:, None]              # 1 / (D - tau - corr) = t / (1 - t corr)
    c += 1.0
    t /= c
    t *= t
    acc += _csr_matrix((w / (t @ ones), np.arange(r_count), indptr), shape=(n, r_count)) @ t
    trace = 1.0 + np.bincount(rows, weights=w, minlength=n)
    acc /= trace[:, None]
    log_tr = (delta - gamma) + np.log(trace)

    bad = ~ok
    bad[rows[~ok_i]] = True
    # a root on (numerically) tied poles can pass its check and still give a
    # 0/0 eigenvector: any row that is not finite goes to the safe solver too
    bad |= ~np.isfinite(log_tr)
    bad |= ~np.isfinite(acc).all(axis=1)
    if bad.any():                          # rare: the safeguarded solver
        acc[bad], log_tr[bad] = _secular_responsibilities(s[bad], gamma)
    return acc, log_tr


def _near_poles(pT: np.ndarray, m: int, z0: np.ndarray, g: np.ndarray, S2: np.ndarray,
                gamma: float) -> tuple[np.ndarray, ...]:
    """The ``m`` largest poles of every row (``pT[-m:]``) and the sum over the
    others of ``1 / (p_k - z)`` near the top root ``z0`` (value and slope),
    from ``g = gamma sum_k 1 / (z0 - p_k)`` and ``S2`` the sum of the squares
    of the terms: the interior starts of :func:`_fast_interior_roots`."""
    pnT = pT[pT.shape[0] - m:]
    tn = pnT - z0
    np.reciprocal(tn, out=tn)
    phi0 = -g / gamma - np.ones(m) @ tn
    phi1 = S2 - np.einsum("cn,cn->n", tn, tn)
    return pnT, z0, phi0, phi1
