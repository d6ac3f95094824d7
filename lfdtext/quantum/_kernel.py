"""Compiled solver of the quantum responsibilities, row by row.

Private. Same mathematics as ``lfdtext.quantum._secular``: for the sorted
poles ``p`` of a row, ``A = diag(p - gamma) + gamma 1 1^T`` has its
eigenvalues at the roots of ``1 + gamma sum_k 1 / (p_k - lambda) = 0`` (one
above the largest pole, one in every gap) and the eigenvector of a root has
components ``v_k ~ 1 / (p_k - lambda)``. Written as one loop over rows,
compiled with numba, in these steps per row:

1. one pass over the poles for the largest, second largest and smallest,
   and bounds on the top root: the root of the two-pole truncation (below
   it) and that with all other poles lumped at the second largest (above);
2. if the lower bound leaves room for several eigenvalues of weight above
   ``e^-37`` and no pole lies more than 1000 nats below the top: the top
   root, coarsely (an upper bound proven within 0.5 nat, usually after one
   evaluation of the secular function), by a rational iteration that
   keeps the top pole exact and models all the others by one pole at the
   second largest (value and slope matched), on the poles in their own
   order; if it confirms several weighty eigenvalues (overlapping
   components), the diagonal of ``exp(A - lambda I)`` for an upper bound
   ``lambda`` within about 0.5 nat of the top eigenvalue, as
   ``r(A - lambda I)`` with ``r`` the type (14, 14) rational approximation of
   ``exp`` on ``(-inf, 0]`` of Caratheodory-Fejer type (Trefethen, Weideman
   and Schmelzer, 2006; uniform error 4.3e-14, checked by the tests): the
   resolvent's diagonal at each of its 7 conjugate pole pairs is, by the
   Sherman-Morrison formula, ``u_k + gamma u_k^2 / (1 - gamma sum_j u_j)``
   with ``u_k = 1 / (z - e_k)``, so the cost is ``7 K`` complex divisions
   whatever the number of eigenvalues (absolute accuracy ~1e-13), and no
   sorting is needed;
3. otherwise the poles are sorted and the top root is iterated to
   round-off (from the coarse one), then each of the others by the
   rational iteration of LAPACK's ``dlaed4`` (the poles on each side of the
   root modelled by one pole at that end of its gap), measured from the
   nearer pole so that it keeps full relative accuracy however close the
   poles are, in a bracket with bisection as a fallback, stopped when the
   step is below the accuracy its weight needs (a root of weight ``w``
   contributes ``w v_k^2``: relative accuracy ``1e-17 / w`` at most,
   ``4 eps`` at best); the eigenvector comes from the last evaluation of
   the secular function; roots proven to weigh less than ``e^-37`` are left
   out.

The rows of step 2 are gathered in blocks of ``_LANES`` and run in
lockstep: the coarse top root and the rational approximation loop over the
rows of a block innermost, so that the compiler issues one vector
instruction for several rows (measured 2x faster than one row at a time
on 5-component mixtures), and a row whose iteration has stopped keeps its
values while the others go on. No reassociation or contraction is allowed
anywhere, so every row goes through the same correctly rounded operations,
in the same order, whether it is computed in a vector lane or alone, in a
full block or in the last, partial one: a row gives the same bits alone as
in any batch, at any position.

``_rows`` is the loop over rows and its three queues; each step is a
function of its own (``_extremes``, ``_contour_route``, ``_run_candidates``,
``_run_contour``, ``_secular_row`` with ``_sort_row``, ``_top_row`` and
``_interior_root``, ...), compiled by :func:`_compile` into the same
machine code for every row.

``kernel()`` returns the compiled function or ``None`` when numba is not
installed (the caller then uses the numpy paths of ``_secular``). The
compiled code is cached on disk where numba finds a writable cache directory
(beside this file, else the user's cache directory) and compiled in memory at
first use otherwise.

References
----------
Li, R.-C. (1993). Solving secular equations stably and efficiently.
LAPACK Working Note 89 (the iteration of ``dlaed4``).

Trefethen, L. N., Weideman, J. A. C. and Schmelzer, T. (2006). Talbot
quadratures and rational approximations. *BIT Numerical Mathematics* 46,
653-670.

Chatzis, S. P., Korkinof, D. and Demiris, Y. (2012). A quantum-statistical
approach toward robot learning by demonstration. *IEEE Transactions on
Robotics* 28(6), 1371-1381.
"""
from __future__ import annotations

import math
from typing import Any, Callable

import numpy as np

_EPS = float(np.finfo(np.float64).eps)
_NEGLIGIBLE = 37.0          # as _secular: weight exp(-37) ~ 8.5e-17
_MIN_GAP = 2.0 ** -48       # as _secular._separate_ties
_MAX_ITER = 60
# Rows with at least _CONTOUR_MIN eigenvalues of weight > e^-37 (or 2 for
# K <= _CONTOUR_SMALL_K, where the contour is cheap), and every pole within
# _CONTOUR_WINDOW nats of the top eigenvalue, use the contour integral: an
# absolute accuracy of ~1e-13 (a weight w >= (gamma / 1000)^2 / K keeps a
# relative accuracy of ~1e-13 / w). Measured faster than the roots there.
_CONTOUR_MIN = 3
_CONTOUR_SMALL_K = 8
_CONTOUR_WINDOW = 1000.0
# The contour integral takes an upper bound on the top eigenvalue close to
# it (its error grows like exp(shift - lambda_top), relative to the trace):
# the coarse top root stops at a model root proven to be within _SLACK nats
# above the root (the tests check the contour to 1e-12 with shifts up to
# 0.6 nat above it; at 1 nat and K = 30 round-off reaches 1.2e-12), or after
# a step below _COARSE nats
_SLACK = 0.5
_COARSE = 0.25
_STALL = 8                # iterations after which a step of 64 eps is round-off
_LOG_1E17 = math.log(1e-17)
# Rows run in lockstep (a multiple of the vector width; 16 to 32 measured
# alike, 8 slower)
_LANES = 24
_ACTIVE = 3.0             # state of a lane still iterating in _top_lanes


def _contour_lanes(nl, E, k, gamma, zr, zi, wr, wi, UR, UI, H0, H1, S0, S1, acc,
                   tot):  # pragma: no cover - compiled
    """Diagonal of ``exp(A')`` for the rows ``l < nl`` of a block, as that
    of the rational function ``r(A') = _R0 I + sum_m 2 Re(w_m (z_m I -
    A')^-1)`` (``r ~ exp`` on ``(-inf, 0]``; see ``_NODES``).

    ``A' = diag(e) + gamma 1 1^T`` with ``e = E[:k, l]`` the poles of row
    ``l`` in the frame of an upper bound on its top eigenvalue (``shift >=
    lambda_top + gamma``, so that the spectrum of ``A'`` is in ``(-inf, 0]``;
    the result does not depend on the shift beyond its error, ~4e-14
    relative to the largest ``exp``); the resolvent's diagonal is, by
    Sherman-Morrison, ``u_k + gamma u_k^2 / (1 - gamma sum_j u_j)`` with
    ``u_k = 1 / (z - e_k)``. Poles ``z = zr + i zi`` and weights ``w`` of the
    upper half plane (the others are their complex conjugates). Writes the
    diagonal into ``acc[:k, l]`` and the trace into ``tot[l]``; ``UR``,
    ``UI`` (M, K, L), ``H0``, ``H1`` (M, L), ``S0`` and ``S1`` (L,) are work
    arrays. The rows are the innermost loop (one vector instruction serves
    several): each goes through the same operations as alone.
    """
    nm = zr.shape[0]
    for i in range(k):
        for l in range(nl):
            acc[i, l] = _R0
    # u = 1 / (z - e) at every node, and h = w gamma / (1 - gamma sum u)
    for m in range(nm):
        a = zr[m]
        b = zi[m]
        b2 = b * b
        for l in range(nl):
            S0[l] = 0.0
            S1[l] = 0.0
        for i in range(k):
            for l in range(nl):
                dr = a - E[i, l]
                q = 1.0 / (dr * dr + b2)
                vr = dr * q
                vi = -b * q
                UR[m, i, l] = vr
                UI[m, i, l] = vi
                S0[l] += vr
                S1[l] += vi
        cr = wr[m]
        ci = wi[m]
        for l in range(nl):
            dr = 1.0 - gamma * S0[l]
            di = -gamma * S1[l]
            q = gamma / (dr * dr + di * di)
            gr = dr * q
            gi = -di * q
            H0[m, l] = cr * gr - ci * gi
            H1[m, l] = cr * gi + ci * gr
    for m in range(nm):
        cr = wr[m]
        ci = wi[m]
        for i in range(k):
            for l in range(nl):
                vr = UR[m, i, l]
                vi = UI[m, i, l]
                # 2 Re(w u) + 2 Re(h u^2)
                acc[i, l] += 2.0 * ((cr * vr - ci * vi)
                                    + (H0[m, l] * (vr * vr - vi * vi)
                                       - H1[m, l] * (2.0 * vr * vi)))
    for l in range(nl):
        tot[l] = 0.0
    for i in range(k):
        for l in range(nl):
            v = max(acc[i, l], 0.0)    # round-off below an entry's accuracy
            acc[i, l] = v
            tot[l] += v


def _contour_one(E, k, gamma, zr, zi, wr, wi, UR, UI, H0, H1, acc, tot
                 ):  # pragma: no cover - compiled
    """:func:`_contour_lanes` for one row (lane 0), without the loops over
    lanes (whose set-up costs more than one row's work): the same operations
    in the same order, so the same bits (checked by the tests)."""
    nm = zr.shape[0]
    for i in range(k):
        acc[i, 0] = _R0
    for m in range(nm):
        a = zr[m]
        b = zi[m]
        b2 = b * b
        s0 = 0.0
        s1 = 0.0
        for i in range(k):
            dr = a - E[i, 0]
            q = 1.0 / (dr * dr + b2)
            vr = dr * q
            vi = -b * q
            UR[m, i, 0] = vr
            UI[m, i, 0] = vi
            s0 += vr
            s1 += vi
        cr = wr[m]
        ci = wi[m]
        dr = 1.0 - gamma * s0
        di = -gamma * s1
        q = gamma / (dr * dr + di * di)
        gr = dr * q
        gi = -di * q
        H0[m, 0] = cr * gr - ci * gi
        H1[m, 0] = cr * gi + ci * gr
    for m in range(nm):
        cr = wr[m]
        ci = wi[m]
        for i in range(k):
            vr = UR[m, i, 0]
            vi = UI[m, i, 0]
            acc[i, 0] += 2.0 * ((cr * vr - ci * vi)
                                + (H0[m, 0] * (vr * vr - vi * vi)
                                   - H1[m, 0] * (2.0 * vr * vi)))
    t = 0.0
    for i in range(k):
        v = max(acc[i, 0], 0.0)
        acc[i, 0] = v
        t += v
    tot[0] = t


def _top_lanes(nl, P, k, gamma, d2, delta, lo, hi, upper, state, S0, S1, S2, slack,
               coarse):  # pragma: no cover - compiled
    """The top root ``delta`` of the rows ``l < nl`` of a block, in lockstep.

    Row ``l`` has the poles ``P[:k, l]`` relative to its top one, the second
    largest at ``d2[l]``, the bracket ``(lo[l], hi[l])`` and the start
    ``delta[l]``. The top pole is kept exact, the others are modelled by one
    pole at the second largest (value and slope matched). Each of the others,
    ``1 / (delta - q)``, lies below its model (their difference is
    ``(d2 - q) x^2 / (a^2 (b - x)(a - x)) >= 0`` with ``a = delta0 - q``,
    ``b = delta0 - d2`` and ``x = delta0 - delta``), so the secular function
    lies above its model and the model's root is an upper bound on the root.
    From a point above the root (``G < 1``), with ``x`` the step to the
    model's root, the secular function is at most ``gamma x^2 S2 / (b - x)``
    or ``gamma x^2 b (S2 - b S3) / (b - x)^2`` there (``S2``, ``S3`` the sums
    of the squares and cubes of the other terms at the point; bounding
    ``1 / (a - x)`` by ``1 / (b - x)`` or by ``b / (a (b - x))``), and its
    slope is at least ``gamma (delta^-2 + S2)`` on the way down to the root:
    the excess is at most their ratio. A row stops when the step is at round-off
    (state 0; a few eps may persist: after ``_STALL`` iterations 64 eps is
    accepted), when the model's root is proven within ``slack`` of the root,
    or when the step is below ``coarse`` from above the root or moving up
    (state 1); state 2: no convergence. Where the model's root leaves the
    bracket (far from the root), Newton's step on ``1 / G`` replaces it below
    the root (``1 / G`` is increasing and concave: the step stays below the
    root), bisection above it.

    Writes ``delta``, ``lo``, ``hi``, ``state`` and ``upper``, an upper
    bound on the root: ``delta`` itself in states 0 and 2; in state 1 the
    model's root proven within ``slack``, else ``delta`` before the last step
    if it was above the root, or the model's root plus the step. Each row
    goes through the same operations, in the same order, as alone (no
    branches: a stopped row keeps its values while the others go on); the
    secular path repeats this iteration for one row to round-off. ``S0``,
    ``S1`` and ``S2`` (L,) are work arrays.
    """
    eps4 = 4.0 * _EPS
    for l in range(nl):
        state[l] = _ACTIVE
    for it in range(_MAX_ITER):
        for l in range(nl):
            S0[l] = 0.0
            S1[l] = 0.0
            S2[l] = 0.0
        for i in range(k):
            for l in range(nl):
                ti = 1.0 / (delta[l] - P[i, l])
                t2 = ti * ti
                S0[l] += ti
                S1[l] += t2
                S2[l] += t2 * ti
        tol = eps4 if it < _STALL else 64.0 * _EPS
        n_act = 0
        for l in range(nl):
            # one step, without branches (a stopped row keeps its values); the
            # stop is tested before the bracket (the model may land one ulp outside)
            dl = delta[l]
            lo_l = lo[l]
            hi_l = hi[l]
            d2l = d2[l]
            sq = S1[l]
            g = gamma * S0[l]
            right = g > 1.0
            lo_n = dl if right else lo_l
            hi_n = hi_l if right else dl
            inv = 1.0 / dl
            w2 = dl - d2l
            dpsi = gamma * (sq - inv * inv)
            A = 1.0 - g + gamma * inv + dpsi * w2
            B = A * d2l + gamma + dpsi * w2 * w2
            C = gamma * d2l
            disc = math.sqrt(max(B * B - 4.0 * A * C, 0.0))
            new = (B + disc) / (2.0 * A) if B >= 0.0 else 2.0 * C / (B - disc)
            step = abs(new - dl)
            at = g == 1.0
            fin0 = at | (step <= tol * dl)
            above = g < 1.0
            # the model's root is proven within slack of the root (either
            # bound of the docstring; multiplied out: no division)
            sn = sq - inv * inv
            nn = new * new
            gap = new - d2l
            x2 = step * step
            slope = sn * nn + 1.0
            proven = above & ((x2 * sn * nn <= slack * gap * slope)
                              | (x2 * w2 * (sn - w2 * (S2[l] - inv * inv * inv)) * nn
                                 <= slack * gap * gap * slope))
            fin1 = proven | ((step <= coarse) & (above | (new > dl)))
            mid = 0.5 * (lo_n + hi_n)
            alt = dl + g * (g - 1.0) / (gamma * sq) if right else mid
            alt = alt if (alt > lo_n) & (alt < hi_n) else mid
            nxt = new if (new > lo_n) & (new < hi_n) else alt
            act = state[l] == _ACTIVE
            st = 0.0 if fin0 else (1.0 if fin1 else _ACTIVE)
            up = dl if fin0 else (new if proven else (dl if above else new + step))
            state[l] = st if act else state[l]
            delta[l] = (dl if fin0 else (new if fin1 else nxt)) if act else dl
            upper[l] = up if act else upper[l]
            lo[l] = (lo_l if at else lo_n) if act else lo_l
            hi[l] = (hi_l if at else hi_n) if act else hi_l
            n_act += (st == _ACTIVE) & act
        if n_act == 0:
            return
    for l in range(nl):
        if state[l] == _ACTIVE:
            state[l] = 2.0
            upper[l] = delta[l]


def _bounds_py(d2, gamma, k):  # pragma: no cover - compiled
    """Bounds ``(lo, hi)`` on the top root: the root of the two-pole
    truncation (below it) and that with all other poles at the second
    largest, ``d2`` (above it)."""
    bq = d2 + 2.0 * gamma
    sq = math.sqrt(bq * bq - 4.0 * gamma * d2)
    if bq >= 0.0:
        lo = 0.5 * (bq + sq)
    else:
        lo = -2.0 * gamma * d2 / (sq - bq)
    bu = d2 + gamma * k
    hi = 0.5 * (bu + math.sqrt(bu * bu - 4.0 * gamma * d2))
    return lo, hi


def _extremes_py(s, r, k):  # pragma: no cover - compiled
    """The largest, second largest and smallest entry of row ``r`` of ``s``
    (in any order: without branches, as the order is random, and in two
    independent chains; max and min are exact, so the order of the updates
    is free)."""
    top = s[r, 0]
    sec = -math.inf
    low = top
    top2 = -math.inf
    sec2 = -math.inf
    low2 = math.inf
    for i in range(1, k - 1, 2):
        v = s[r, i]
        sec = max(sec, min(top, v))
        top = max(top, v)
        low = min(low, v)
        v = s[r, i + 1]
        sec2 = max(sec2, min(top2, v))
        top2 = max(top2, v)
        low2 = min(low2, v)
    if k % 2 == 0:
        v = s[r, k - 1]
        sec = max(sec, min(top, v))
        top = max(top, v)
        low = min(low, v)
    return max(top, top2), max(max(sec, sec2), min(top, top2)), min(low, low2)


def _contour_route_py(s, r, k, top, low, delta, upper):  # pragma: no cover - compiled
    """Whether row ``r`` (top pole ``top``, lowest ``low``) goes to the
    rational approximation: several eigenvalues that may weigh more than
    ``e^-37`` for a top root ``delta`` (poles above ``top + delta - 37``) and
    no pole more than ``_CONTOUR_WINDOW`` nats below ``upper``, a bound on
    the top root."""
    n_near = 0
    cut = top + (delta - _NEGLIGIBLE)
    for i in range(k):
        n_near += s[r, i] >= cut
    return ((n_near >= _CONTOUR_MIN or (n_near == 2 and k <= _CONTOUR_SMALL_K))
            and low - top >= upper - _CONTOUR_WINDOW)


def _buffers_py(n, k):  # pragma: no cover - compiled
    """The three queues of :func:`_rows` and their work arrays, as views of a
    few buffers (few allocations and no reshapes: this matters for a single
    row). Returns the tuples ``cand`` (queue 1, the candidates for the
    rational approximation: their rows, top, lowest and second largest
    poles, bracket, coarse top root, its upper bound and state, and poles
    relative to the top one), ``rat`` (queue 2, the rows confirmed for it, up
    to ``2 nlanes - 1`` at a time: rows, top poles, shifts and poles relative
    to the shift), ``work`` (the work arrays of the lockstep blocks), ``sec``
    (queue 3, the rows for the secular roots, up to ``nlanes + 1`` at a time:
    rows, top poles, second largest relative to it, coarse top root and
    bracket) and ``row`` (one row's sorted poles and their order, and the
    work arrays of its roots)."""
    nm = _ZR.shape[0]
    nlanes = max(1, min(n, _LANES))   # any width gives the same results
    ints = np.empty(k + 4 * nlanes + 1, np.int64)
    vec = np.empty((4, k))
    F = np.empty((12 + 2 * k + 2 * nm, nlanes))
    UU = np.empty((2 * nm, k, nlanes))
    R = np.empty((2 + k, 2 * nlanes))
    Q = np.empty((5, nlanes + 1))
    cand = (ints[k:k + nlanes], F[0], F[1], F[2], F[3], F[4], F[5], F[6], F[7],
            F[12:12 + k])
    rat = (ints[k + nlanes:k + 3 * nlanes], R[0], R[1], R[2:])
    work = (F[9], F[10], F[11], UU[:nm], UU[nm:], F[12 + 2 * k:12 + 2 * k + nm],
            F[12 + 2 * k + nm:], F[12 + k:12 + 2 * k], F[8])
    sec = (ints[k + 3 * nlanes:], Q[0], Q[1], Q[2], Q[3], Q[4])
    row = (ints[:k], vec[0], vec[1], vec[2], vec[3])
    return nlanes, cand, rat, work, sec, row


def _push_candidate_py(cand, n1, s, r, k, top, low, d2, lo, hi):  # pragma: no cover - compiled
    """Append row ``r`` to queue 1, its coarse top root to start from ``hi``
    (from above: the model's root is then proven close)."""
    c_row, c_top, c_low, c_d2, c_lo, c_hi, c_delta, _, _, c_pole = cand
    c_row[n1] = r
    c_top[n1] = top
    c_low[n1] = low
    c_d2[n1] = d2
    c_lo[n1] = lo
    c_hi[n1] = hi
    c_delta[n1] = hi
    for i in range(k):
        c_pole[i, n1] = s[r, i] - top


def _push_secular_py(sec, n3, r, top, d2, delta, lo, hi):  # pragma: no cover - compiled
    """Append row ``r`` to queue 3."""
    q_row, q_top, q_d2, q_delta, q_lo, q_hi = sec
    q_row[n3] = r
    q_top[n3] = top
    q_d2[n3] = d2
    q_delta[n3] = delta
    q_lo[n3] = lo
    q_hi[n3] = hi


def _run_candidates_py(n1, cand, rat, n2, sec, n3, work, s, k, gamma
                       ):  # pragma: no cover - compiled
    """Queue 1: the coarse top roots of its ``n1`` rows in lockstep, then each
    row to queue 2 (the rational approximation confirmed) or queue 3.
    Returns the new lengths of queues 2 and 3."""
    c_row, c_top, c_low, c_d2, c_lo, c_hi, c_delta, c_upper, c_state, c_pole = cand
    r_row, r_top, r_shift, r_pole = rat
    L0, L1, L2 = work[0], work[1], work[2]
    _top_block(n1, c_pole, k, gamma, c_d2, c_delta, c_lo, c_hi, c_upper, c_state,
               L0, L1, L2, _SLACK, _COARSE)
    for j in range(n1):
        rj = c_row[j]
        top = c_top[j]
        if c_state[j] != 2.0 and _contour_route(s, rj, k, top, c_low[j], c_delta[j],
                                                c_upper[j]):
            r_row[n2] = rj
            r_top[n2] = top
            r_shift[n2] = c_upper[j]
            for i in range(k):
                r_pole[i, n2] = c_pole[i, j] - c_upper[j]
            n2 += 1
        else:
            _push_secular(sec, n3, rj, top, c_d2[j], c_delta[j], c_lo[j], c_hi[j])
            n3 += 1
    return n2, n3


def _run_contour_py(n2, nlanes, rat, work, k, gamma, resp, log_tr, status
                    ):  # pragma: no cover - compiled
    """Queue 2: the rational approximation for up to ``nlanes`` of its ``n2``
    rows in lockstep; the rest waits for the next block. Returns the new
    length of the queue."""
    r_row, r_top, r_shift, r_pole = rat
    L0, L1, UR, UI, H0, H1, r_diag, r_trace = (work[0], work[1], work[3], work[4],
                                               work[5], work[6], work[7], work[8])
    nl = min(n2, nlanes)
    if nl > 1:
        _contour(nl, r_pole, k, gamma, _ZR, _ZI, _WR, _WI, UR, UI, H0, H1, L0, L1,
                 r_diag, r_trace)
    else:
        _contour_single(r_pole, k, gamma, _ZR, _ZI, _WR, _WI, UR, UI, H0, H1, r_diag,
                        r_trace)
    for j in range(nl):
        rj = r_row[j]
        trace = r_trace[j]
        inv_tr = 1.0 / trace
        for i in range(k):
            resp[rj, i] = r_diag[i, j] * inv_tr
        log_tr[rj] = r_top[j] + (r_shift[j] - gamma) + math.log(trace)
        if not math.isfinite(log_tr[rj]):   # the trace sums every entry
            status[rj] = 1
    for j in range(nl, n2):
        r_row[j - nl] = r_row[j]
        r_top[j - nl] = r_top[j]
        r_shift[j - nl] = r_shift[j]
        for i in range(k):
            r_pole[i, j - nl] = r_pole[i, j]
    return n2 - nl


def _sort_row_py(s, r, k, p, order):  # pragma: no cover - compiled
    """The poles of row ``r`` sorted into ``p`` and their columns into
    ``order`` (insertion sort of the indices: K is small), then exactly tied
    poles pushed apart (top pole fixed)."""
    for i in range(k):
        v = s[r, i]
        j = i - 1
        while j >= 0 and p[j] > v:
            p[j + 1] = p[j]
            order[j + 1] = order[j]
            j -= 1
        p[j + 1] = v
        order[j + 1] = i
    for j in range(k - 2, -1, -1):
        lim = p[j + 1] - _MIN_GAP * max(1.0, abs(p[j + 1]))
        if p[j] > lim:
            p[j] = lim


def _top_row_py(p, k, top, delta, lo, hi, d2, gamma, t):  # pragma: no cover - compiled
    """The top root of one row to round-off, from ``delta`` in ``(lo, hi)``.

    The iteration of :func:`_top_lanes` for the sorted poles ``p`` (top
    ``top``, second largest at ``d2`` relative to it), stopped at round-off
    only. Returns the root, the sum ``S2`` of the squares of the terms
    ``t = 1 / (delta - (p - top))`` left in ``t`` by its last evaluation,
    and whether it converged.
    """
    eps4 = 4.0 * _EPS
    S2 = 0.0
    for it in range(_MAX_ITER):
        f1 = 0.0
        S2 = 0.0
        for i in range(k):
            ti = 1.0 / (delta - (p[i] - top))
            t[i] = ti
            f1 += ti
            S2 += ti * ti
        g = gamma * f1
        if g == 1.0:
            return delta, S2, True
        if g > 1.0:
            lo = delta
        else:
            hi = delta
        inv = 1.0 / delta
        w2 = delta - d2
        dpsi = gamma * (S2 - inv * inv)
        A = 1.0 - g + gamma * inv + dpsi * w2
        B = A * d2 + gamma + dpsi * w2 * w2
        C = gamma * d2
        disc = math.sqrt(max(B * B - 4.0 * A * C, 0.0))
        if B >= 0.0:
            new = (B + disc) / (2.0 * A)
        else:
            new = 2.0 * C / (B - disc)
        step = abs(new - delta)
        if step <= (eps4 if it < _STALL else 64.0 * _EPS) * delta:
            return delta, S2, True
        if not (new > lo and new < hi):
            new = delta + g * (g - 1.0) / (gamma * S2) if g > 1.0 else 0.5 * (lo + hi)
            if not (new > lo and new < hi):
                new = 0.5 * (lo + hi)
        delta = new
    return delta, S2, False


def _gap_sums_py(p, j, k, org, x, t):  # pragma: no cover - compiled
    """The terms ``t_i = 1 / ((p_i - org) - x)`` of the secular function (into
    ``t``) and the sums of the terms and of their squares over the poles
    below and above the gap ``(p[j], p[j + 1])``."""
    f1 = 0.0
    f2 = 0.0
    d1 = 0.0
    e2 = 0.0
    for i in range(j + 1):
        ti = 1.0 / ((p[i] - org) - x)
        t[i] = ti
        f1 += ti
        d1 += ti * ti
    for i in range(j + 1, k):
        ti = 1.0 / ((p[i] - org) - x)
        t[i] = ti
        f2 += ti
        e2 += ti * ti
    return f1, f2, d1, e2


def _gap_model_py(a, b, org, sg, y, psi1, psi2, dpsi1, dpsi2
                  ):  # pragma: no cover - compiled
    """Root ``y`` (distance from the origin ``org``, an end of the gap
    ``(a, b)``; ``sg`` +1 from ``a``, -1 from ``b``) of the model of
    ``dlaed4``: the poles on each side of the root lumped at that end of the
    gap (value ``psi`` and slope ``dpsi`` of each side matched at ``y``).
    Returns -1 where the model has no root."""
    gap = b - a
    x = sg * y
    u = (a - org) - x             # signed distances to the gap's ends
    w = (b - org) - x
    c = 1.0 + (psi1 - dpsi1 * u) + (psi2 - dpsi2 * w)
    b1 = dpsi1 * u * u
    b2 = dpsi2 * w * w
    if sg > 0.0:
        cc = c
        bb1 = b1
        bb2 = b2
    else:
        cc = -c
        bb1 = b2
        bb2 = b1
    Bq = cc * gap + bb1 + bb2
    Cq = bb1 * gap
    disc = math.sqrt(max(Bq * Bq - 4.0 * cc * Cq, 0.0))
    if Bq >= 0.0:
        return 2.0 * Cq / (Bq + disc)
    if cc != 0.0:
        return (Bq - disc) / (2.0 * cc)
    return -1.0


def _interior_root_py(p, j, k, top, delta, gamma, t, tmid):  # pragma: no cover - compiled
    """The root in the gap ``(p[j], p[j + 1])`` of one row's sorted poles
    (top pole ``top``, top root ``delta`` relative to it).

    The secular function at the middle of the gap tells which end is the
    nearer pole (the origin); the root is then iterated in the frame of the
    origin, ``x = sg * y`` with ``y`` in ``(0, gap)``, by :func:`_gap_model`
    in a bracket with bisection as a fallback, stopped when the step is
    below the accuracy its weight needs. Leaves the terms of the secular
    function at the root in ``t`` and returns ``(weight, state)``: state 0
    for a root proven to weigh less than ``e^-37`` (left out), 1 converged,
    2 not converged.
    """
    eps4 = 4.0 * _EPS
    a = p[j]
    b = p[j + 1]
    half = 0.5 * (b - a)
    mid = a + half
    # the secular function at the middle of the gap: which end is nearer
    f1, f2, d1, e2 = _gap_sums(p, j, k, mid, 0.0, tmid)
    f = 1.0 + gamma * (f1 + f2)
    upper = f < 0.0               # root in the upper half: origin b
    if not upper and mid - top < delta - _NEGLIGIBLE:
        return 0.0, 0             # root below the middle: weight < e^-37
    org = b if upper else a
    sg = -1.0 if upper else 1.0
    gap = b - a
    y = half
    # a root of weight w needs relative accuracy 1e-17 / (w (y + 2)) only,
    # and w is at most exp(b - top - delta)
    tol_w = math.exp(min(_LOG_1E17 - (b - top - delta), 0.0))
    blo = 0.0                     # bracket on y
    bhi = gap
    for i in range(k):
        t[i] = tmid[i]
    conv = False
    for it in range(_MAX_ITER):
        if it:
            f1, f2, d1, e2 = _gap_sums(p, j, k, org, sg * y, t)
            f = 1.0 + gamma * f1 + gamma * f2
            # f increases with x: in the y frame it increases iff sg > 0
            if (f < 0.0) == (sg > 0.0):
                blo = y
            else:
                bhi = y
            if f == 0.0:
                conv = True
                break
            # weight proven below e^-37 (root below a + bhi or b - blo): drop it
            if (a + bhi if sg > 0.0 else b - blo) - top < delta - _NEGLIGIBLE:
                return 0.0, 0
        new = _gap_model(a, b, org, sg, y, gamma * f1, gamma * f2, gamma * d1, gamma * e2)
        # converged (tested before the bracket: the model may land one ulp
        # outside it), or the bracket is at round-off
        step = abs(new - y)
        if it and (step <= (eps4 if it < _STALL else 64.0 * _EPS) * y
                   or (step <= 0.01 * y and step * (y + 2.0) <= tol_w * y)):
            conv = True
            break
        if bhi - blo <= eps4 * bhi:
            conv = True
            break
        if not (new > blo and new < bhi):
            new = 0.5 * (blo + bhi)
        y = new
    return math.exp((org - top) + sg * y - delta), 1 if conv else 2


def _secular_row_py(rq, top, d2, delta, lo, hi, row, s, k, gamma, resp, log_tr, status
                    ):  # pragma: no cover - compiled
    """Responsibilities of row ``rq`` by the secular roots: on the sorted
    poles, the top root to round-off (from the coarse one, if computed),
    then the interior roots from the top gap down while they carry weight,
    each eigenvector from the last evaluation of the secular function."""
    order, p, t, tmid, acc = row
    _sort_row(s, rq, k, p, order)
    if p[k - 2] - top != d2:          # a tie pushed apart: new bounds
        d2 = p[k - 2] - top
        lo, hi = _bounds(d2, gamma, k)
        if not (delta > lo and delta < hi):
            delta = hi if d2 >= -gamma else lo
    delta, S2, ok = _top_row(p, k, top, delta, lo, hi, d2, gamma, t)
    if not ok:
        status[rq] = 1
    for i in range(k):
        ti = t[i]
        acc[i] = ti * ti / S2
    trace = 1.0
    for j in range(k - 2, -1, -1):
        if p[j + 1] - top < delta - _NEGLIGIBLE:
            break
        wgt, state = _interior_root(p, j, k, top, delta, gamma, t, tmid)
        if state == 0:
            continue
        if state == 2:
            status[rq] = 1
        S2 = 0.0
        for i in range(k):
            S2 += t[i] * t[i]
        cst = wgt / S2
        for i in range(k):
            ti = t[i]
            acc[i] += cst * ti * ti
        trace += wgt
    inv_tr = 1.0 / trace
    tot = 0.0
    for i in range(k):
        v = acc[i] * inv_tr
        resp[rq, order[i]] = v
        tot += v
    log_tr[rq] = top + (delta - gamma) + math.log(trace)
    if not math.isfinite(log_tr[rq] + tot):
        status[rq] = 1


def _run_secular_py(n3, sec, row, s, k, gamma, resp, log_tr, status
                    ):  # pragma: no cover - compiled
    """Queue 3: the secular roots of each of its ``n3`` rows, one by one."""
    q_row, q_top, q_d2, q_delta, q_lo, q_hi = sec
    for j in range(n3):
        _secular_row(q_row[j], q_top[j], q_d2[j], q_delta[j], q_lo[j], q_hi[j], row, s, k,
                     gamma, resp, log_tr, status)


# the names _rows and its stages call (resolved as globals when compiled);
# _compile rebinds them to the compiled stages
_contour = _contour_lanes
_contour_single = _contour_one
_bounds = _bounds_py
_top_block = _top_lanes
_extremes = _extremes_py
_contour_route = _contour_route_py
_buffers = _buffers_py
_push_candidate = _push_candidate_py
_push_secular = _push_secular_py
_run_candidates = _run_candidates_py
_run_contour = _run_contour_py
_sort_row = _sort_row_py
_top_row = _top_row_py
_gap_sums = _gap_sums_py
_gap_model = _gap_model_py
_interior_root = _interior_root_py
_secular_row = _secular_row_py
_run_secular = _run_secular_py
_STAGES = {name: globals()[name] for name in (
    "_contour", "_contour_single", "_bounds", "_top_block", "_extremes", "_contour_route",
    "_buffers", "_push_candidate", "_push_secular", "_run_candidates", "_run_contour",
    "_sort_row", "_top_row", "_gap_sums", "_gap_model", "_interior_root", "_secular_row",
    "_run_secular",
)}
_INLINED = ("_contour", "_contour_single", "_bounds", "_top_block", "_buffers")


def _rows(s, gamma, resp, log_tr, status):  # pragma: no cover - compiled
    """Responsibilities of every row of ``s`` (rows with maximum 0), gamma > 0.

    Writes ``resp`` (N, K) and ``log_tr`` (N,); ``status[n]`` is 0 on
    success and 1 if some root did not converge or a result is not finite
    (the caller recomputes that row by another solver).

    Rows flow through three queues: the candidates for the rational
    approximation (their coarse top root is found in lockstep once
    ``_LANES`` have gathered), the rows confirmed for it (run in lockstep
    once ``_LANES`` have gathered) and the rows for the secular roots (one by
    one, at once). The last blocks are run when the rows run out.
    """
    n, k = s.shape
    nlanes, cand, rat, work, sec, row = _buffers(n, k)
    n1 = 0
    n2 = 0
    n3 = 0
    for r in range(n + 1):
        if r < n:
            status[r] = 0
            if k == 1:
                resp[r, 0] = 1.0
                log_tr[r] = s[r, 0]
                continue
            top, second, low = _extremes(s, r, k)
            # bounds on the top root, delta = lambda - top in (0, gamma K]
            d2 = second - top
            lo, hi = _bounds(d2, gamma, k)
            # the rational approximation of exp over the resolvent where
            # several eigenvalues carry weight and no pole is far below (its
            # cost does not depend on them; its shift need only be an upper
            # bound close to the top eigenvalue), in the poles' own order:
            # decided from a coarse top root (queue 1), unless the lower bound
            # already rules it out
            if _contour_route(s, r, k, top, low, lo, lo):
                _push_candidate(cand, n1, s, r, k, top, low, d2, lo, hi)
                n1 += 1
            else:
                # with another pole within gamma of the top (overlapping
                # components) the root lies nearer the upper bound: start there
                _push_secular(sec, n3, r, top, d2, hi if d2 >= -gamma else lo, lo, hi)
                n3 += 1
        if n1 == nlanes or (r == n and n1 > 0):
            n2, n3 = _run_candidates(n1, cand, rat, n2, sec, n3, work, s, k, gamma)
            n1 = 0
        while n2 >= nlanes or (r == n and n2 > 0):
            n2 = _run_contour(n2, nlanes, rat, work, k, gamma, resp, log_tr, status)
        _run_secular(n3, sec, row, s, k, gamma, resp, log_tr, status)
        n3 = 0


_SIGNATURE = "void(float64[:, :], float64, float64[:, ::1], float64[::1], int8[::1])"
_COMPILED = None
_TRIED = False


# The type (14, 14) rational approximation of exp on (-inf, 0] by the
# Caratheodory-Fejer method (Trefethen, Weideman and Schmelzer, 2006: 60
# Chebyshev coefficients of exp transplanted to [-1, 1] with scale 9,
# 1024-point FFTs), written as
# exp(x) ~ _R0 + sum_m 2 Re(w_m / (z_m - x)) over its 7 poles z_m of positive
# imaginary part (the other 7 are their conjugates), the constant set to the
# middle of the error range: uniform error 4.3e-14 on (-inf, 0] (checked by
# the tests against numpy's exp). Computed once; stored to full precision.
_POLE_RE = (-8.897735628525504, -3.70323936160992, -0.20872398128523825, 2.2698163202791024,
            3.99340022372102, 5.089374359784133, 5.623171330581815)
_POLE_IM = (16.630935137236452, 13.656333429494445, 10.991232006058883, 8.4617177929237,
            6.00481804992818, 3.588816088929925, 1.1940664263281835)
_WEIGHT_RE = (7.153875774074486e-05, -0.009438718113070503, 0.3763632835873822,
              -4.807232296814631, 23.49897461225894, -46.93489516324762, 27.876156743487815)
_WEIGHT_IM = (-0.00014361899183944104, 0.01718573309756302, -0.33520462134607076,
              1.321111993978937, 5.808217783455156, -45.64453414654393, 102.14998518842788)
_R0 = 4.221626439268947e-14
_NODES = tuple(np.array(v) for v in (_POLE_RE, _POLE_IM, _WEIGHT_RE, _WEIGHT_IM))
# compiled into _rows as constants (passing arrays costs ~0.3 us each per call)
_ZR, _ZI, _WR, _WI = _NODES


def _compile(cache: bool = True) -> Callable[..., Any]:
    """``_rows`` compiled by numba; cached on disk when ``cache`` and a
    writable cache directory exists (numba looks beside this file, then in
    the user's cache directory), compiled in memory otherwise."""
    import numba

    def build(on_disk, counted=False):
        opts = {"cache": on_disk, "nogil": True, "error_model": "numpy"}
        g = globals()                  # the stages _rows calls, resolved as globals
        # no fastmath: every row must round as it would alone (see the
        # module docstring), and vectorising across rows needs no licence.
        # The stages called per row or per iteration allocate nothing (_rows
        # holds every array) and are compiled without reference counting:
        # counting the references to their arrays at every call, inlined or
        # not, made the kernel 2.5 to 7 times slower (measured on 20,000 rows
        # of 5 and 12 components); the buffers and the block kernels are inlined
        # "_nrt" is an option of numba's own (0.68) rather than of its documented
        # interface: a numba without it gets every stage inlined (``counted``),
        # the same results, more slowly
        for name, stage in _STAGES.items():
            if name in _INLINED or counted:
                g[name] = numba.njit(inline="always", **opts)(stage)
            else:
                g[name] = numba.njit(_nrt=False, **opts)(stage)  # type: ignore[call-overload]
        return numba.njit(_SIGNATURE, **opts)(_rows)

    def build_any(on_disk):
        try:
            return build(on_disk)
        except (TypeError, KeyError, numba.core.errors.NumbaError) as exc:
            if isinstance(exc, numba.core.errors.NumbaError) and "_nrt" not in str(exc):
                raise
            return build(on_disk, counted=True)

    if cache:
        try:
            return build_any(True)
        except RuntimeError:   # "cannot cache function": no writable cache directory
            pass
    return build_any(False)


def kernel() -> Callable[..., Any] | None:
    """The compiled row solver, or ``None`` when numba is not installed."""
    global _COMPILED, _TRIED
    if not _TRIED:
        _TRIED = True
        try:
            _COMPILED = _compile()
        except ImportError:
            _COMPILED = None
    return _COMPILED


def responsibilities(s: np.ndarray, gamma: float
                     ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Responsibilities (N, K), ``log tr exp`` (N,) and a failure flag (N,) for
    rows ``s`` with maximum 0 and ``gamma > 0``, or ``None`` without numba."""
    fn = kernel()
    if fn is None:
        return None
    s = np.asarray(s, dtype=np.float64)      # any memory layout
    n, k = s.shape
    resp = np.empty((n, k))
    log_tr = np.empty(n)
    status = np.empty(n, np.int8)
    fn(s, float(gamma), resp, log_tr, status)
    return resp, log_tr, status != 0
