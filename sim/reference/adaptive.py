"""Mirror of ``adaptive.hpp``: adaptive update (eqs. 2-4, 8-11) and deadbeat law.

Models 0, 1, 2 are the paper's models 1, 2, 3. 2Mo-2Me-2Ad keeps one set
(index 1) and reads it for model 3 as (a2, -b2, c2), eq. 14. Every
expression below has the same operands in the same order as adaptive.cpp.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from legswing.sim.reference.numeric import abs_value, clamp, is_finite
from legswing.sim.reference.params import (
    B_MIN_MAGNITUDE,
    Formulation,
    Law,
    MeasFilter,
    Params,
    RlsP0Shape,
    RlsProj,
    Variant,
)

# eps's table minimum: the least the normaliser n^2 may be (adaptive.cpp).
NORMALISER_MIN = 1e-6
RLS_N = 3  # RLS covariance over w = [a, b, c], row-major 3x3 per stored set


@dataclass
class Pending:
    valid: bool = False
    model: int = 0
    dz: float = 0.0
    du: float = 0.0


@dataclass
class AdaptState:
    a: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    b: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    c: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    cov: list[list[float]] = field(default_factory=lambda: [[0.0] * 9 for _ in range(3)])
    kf_var: float = 0.0  # Kalman: variance of pending.dz's estimate (z^2)
    pending: Pending = field(default_factory=Pending)


@dataclass
class EventResult:
    acted: bool = False
    adapted: int = 0  # model number 1..3 adapted at this event, 0 none
    pred_error: float = 0.0
    dz: float = 0.0
    dz_est: float = 0.0  # the dz the law acted on: dz, or its Kalman estimate
    u_cmd: float = 0.0
    u_applied: float = 0.0
    numeric_fault: bool = False  # nothing updated, no pulse: the core latches NUMERIC


def _shared_halves(p: Params) -> bool:
    return p.variant == Variant.V2MO_2ME_2AD


def _storage_of(p: Params, m: int) -> int:
    return 1 if (_shared_halves(p) and m == 2) else m


def _b_sign_of(p: Params, m: int) -> float:
    return -1.0 if (_shared_halves(p) and m == 2) else 1.0


def _bounds_of(p: Params, m: int) -> tuple[float, float, float, float, float, float]:
    if m == 0:
        return (p.a1_lo, p.a1_hi, p.b1_lo, p.b1_hi, p.c1_lo, p.c1_hi)
    if m == 1 or _shared_halves(p):
        b2 = (p.a2_lo, p.a2_hi, p.b2_lo, p.b2_hi, p.c2_lo, p.c2_hi)
        if m == 1:
            return b2
        # 2Ad, model 3: b3 = -b2 lies in [-b2_hi, -b2_lo].
        return (b2[0], b2[1], -b2[3], -b2[2], b2[4], b2[5])
    return (p.a3_lo, p.a3_hi, p.b3_lo, p.b3_hi, p.c3_lo, p.c3_hi)


def _u0_of(p: Params, m: int) -> float:
    return -p.u0 if m == 2 else p.u0


def _model_opened(p: Params, direction: int) -> int:
    if p.variant == Variant.V1MO_1ME_1AD:
        return 0 if direction > 0 else -1
    return 1 if direction > 0 else 2


def _mirror_shared(p: Params, s: AdaptState) -> None:
    if not _shared_halves(p):
        return
    s.a[2] = s.a[1]
    s.b[2] = -s.b[1]
    s.c[2] = s.c[1]


def _initial_cov(p: Params, bd: tuple[float, float, float, float, float, float]) -> list[float]:
    """p0*I, or p0*diag((hi - lo)^2) of the bounds ``bd`` (rls_p0_shape 1; adaptive.cpp)."""
    if p.rls_p0_shape == RlsP0Shape.BOX:
        a_lo, a_hi, b_lo, b_hi, c_lo, c_hi = bd
        da = a_hi - a_lo
        db = b_hi - b_lo
        dc = c_hi - c_lo
        return [p.rls_p0 * (da * da), 0.0, 0.0,
                0.0, p.rls_p0 * (db * db), 0.0,
                0.0, 0.0, p.rls_p0 * (dc * dc)]
    return [p.rls_p0 if i % (RLS_N + 1) == 0 else 0.0 for i in range(RLS_N * RLS_N)]


def _rls_update(p: Params, bd: tuple[float, float, float, float, float, float], cov: list[float],
                phi: list[float], n: int, e: float, w: list[float]) -> bool:
    """RLS with forgetting and a trace bound; ``w``, ``cov`` in place; False: numeric fault."""
    pphi = [0.0, 0.0, 0.0]
    for i in range(n):
        for j in range(n):
            pphi[i] = pphi[i] + cov[i * RLS_N + j] * phi[j]
    den = p.rls_forget
    for i in range(n):
        den = den + phi[i] * pphi[i]
    if not is_finite(den):
        return False
    if not (den >= 0.5 * p.rls_forget):
        cov[:] = _initial_cov(p, bd)
        return True
    gain = [0.0, 0.0, 0.0]
    for i in range(n):
        gain[i] = pphi[i] / den
    for i in range(n):
        w[i] = w[i] + gain[i] * e
    trace = 0.0
    for i in range(n):
        for j in range(i, n):
            v = (cov[i * RLS_N + j] - gain[i] * pphi[j]) / p.rls_forget
            cov[i * RLS_N + j] = v
            cov[j * RLS_N + i] = v
        trace = trace + cov[i * RLS_N + i]
    if not is_finite(trace):
        return False
    if trace > p.rls_p_max:
        scale = p.rls_p_max / trace
        for i in range(n):
            for j in range(n):
                cov[i * RLS_N + j] = cov[i * RLS_N + j] * scale
    return True


# Law 1's projection: the pivot below which an estimate is clipped alone (adaptive.cpp).
COV_PIVOT_MIN = 1e-12


def _rls_project(cov: list[float], sign: float,
                 bd: tuple[float, float, float, float, float, float], w: list[float]) -> None:
    """Affine: onto the bounds in P's metric, a then b, then each clipped alone (adaptive.cpp).

    A clipped estimate moves the others by their regression on it (the RLS
    posterior's mean given that value) on a local copy of P.
    """
    a_lo, a_hi, b_lo, b_hi, c_lo, c_hi = bd
    # Columns a and b of P; b's becomes its conditional one once a is fixed.
    col = [[cov[i * RLS_N] for i in range(RLS_N)], [cov[i * RLS_N + 1] for i in range(RLS_N)]]
    fixed = [False, False, False]
    for j in range(2):
        sj = 1.0 if j == 0 else sign
        lo = a_lo if j == 0 else b_lo
        hi = a_hi if j == 0 else b_hi
        x = sj * clamp(sj * w[j], lo, hi)
        if x == w[j]:
            continue
        fixed[j] = True
        d = x - w[j]
        pjj = col[j][j]
        w[j] = x
        if not (pjj > COV_PIVOT_MIN):
            continue
        for i in range(RLS_N):
            if not fixed[i]:
                w[i] = w[i] + (col[j][i] / pjj) * d
        if j == 0:
            for i in range(RLS_N):
                col[1][i] = col[1][i] - col[0][i] * col[0][1] / pjj
    w[0] = clamp(w[0], a_lo, a_hi)
    w[1] = sign * clamp(sign * w[1], b_lo, b_hi)
    w[2] = clamp(w[2], c_lo, c_hi)


def _kalman_update(p: Params, s: AdaptState, a: float, y: float, e: float) -> float:
    """Scalar Kalman filter over the per-swing model (adaptive.cpp)."""
    r2 = p.kf_r_sd * p.kf_r_sd
    prior_var = a * a * s.kf_var + p.kf_q_sd * p.kf_q_sd
    innov_var = prior_var + r2
    if e * e > p.kf_gate * p.kf_gate * innov_var:
        s.kf_var = r2
        return y
    gain = prior_var / innov_var
    s.kf_var = (1.0 - gain) * prior_var
    return (y - e) + gain * e


def adapt_reset(s: AdaptState, p: Params) -> None:
    s.a[:] = [p.a1, p.a2, p.a3]
    s.b[:] = [p.b1, p.b2, p.b3]
    s.c[:] = [p.c1, p.c2, p.c3]
    _mirror_shared(p, s)
    s.cov = [_initial_cov(p, _bounds_of(p, k)) for k in range(3)]
    s.kf_var = p.kf_r_sd * p.kf_r_sd
    s.pending = Pending()


def adapt_invalidate(s: AdaptState) -> None:
    s.pending.valid = False


def on_event(p: Params, s: AdaptState, direction: int, z: float) -> EventResult:
    """One event: ``direction`` +1 (instants i) or -1 (i + 0.5), ``z`` measured."""
    r = EventResult()
    affine = p.formulation == Formulation.AFFINE
    kalman = p.meas_filter == MeasFilter.KALMAN
    opened = _model_opened(p, direction)
    dz = z - p.z0
    r.dz = dz
    r.dz_est = dz
    if opened < 0:
        return r

    closed = 0 if p.variant == Variant.V1MO_1ME_1AD else (2 if opened == 1 else 1)
    interval = s.pending.valid and s.pending.model == closed
    dz_est = dz
    if interval and (p.adaptive or kalman):
        k = _storage_of(p, closed)
        sign = _b_sign_of(p, closed)
        bd = _bounds_of(p, closed)
        a_lo, a_hi, b_lo, b_hi, c_lo, c_hi = bd
        a = s.a[k]
        b = sign * s.b[k]
        c = s.c[k] if affine else 0.0
        dz_k = s.pending.dz
        du_k = s.pending.du
        # eq. 2: e(k) = dz(k+1) - a dz(k) - b dU(k)   [- c s, affine]
        e = dz - a * dz_k - b * du_k
        if affine:
            e = e - c * p.c_scale
        if kalman:
            dz_est = _kalman_update(p, s, a, dz, e)
            if not (is_finite(dz_est) and is_finite(s.kf_var)):
                r.numeric_fault = True
                return r
        if p.adaptive:
            if p.law == Law.RLS:
                w = [a, s.b[k], c]
                if not _rls_update(p, bd, s.cov[k], [dz_k, sign * du_k, p.c_scale],
                                   3 if affine else 2, e, w):
                    r.numeric_fault = True
                    return r
                if affine and p.rls_proj == RlsProj.COV:
                    _rls_project(s.cov[k], sign, bd, w)
                    a_new, b_new, c_new = w[0], w[1], w[2]
                else:  # rls_proj = 0 (and delta): each estimate clipped on its own
                    a_new = clamp(w[0], a_lo, a_hi)
                    b_new = sign * clamp(sign * w[1], b_lo, b_hi)
                    c_new = clamp(w[2], c_lo, c_hi) if affine else 0.0
            else:
                # eq. 3: n^2 = eps + X'X, X = [dz(k), dU(k)]   [, s]
                n2 = p.eps + dz_k * dz_k + du_k * du_k
                if affine:
                    n2 = n2 + p.c_scale * p.c_scale
                if not (n2 >= NORMALISER_MIN):
                    r.numeric_fault = True
                    return r
                g = e / n2
                # eqs. 8-11: gradient step, then projection onto the bounds.
                a_new = clamp(a + p.lambda_a * g * dz_k, a_lo, a_hi)
                b_new = sign * clamp(b + p.lambda_b * g * du_k, b_lo, b_hi)
                c_new = clamp(c + p.lambda_c * g * p.c_scale, c_lo, c_hi) if affine else 0.0
            # clamp() passes NaN through: a NaN estimate must never be stored.
            if not (is_finite(e) and is_finite(a_new) and is_finite(b_new) and is_finite(c_new)):
                r.numeric_fault = True
                return r
            s.a[k] = a_new
            s.b[k] = b_new
            if affine:
                s.c[k] = c_new
            _mirror_shared(p, s)
            r.adapted = closed + 1
            r.pred_error = e
    elif kalman:
        s.kf_var = p.kf_r_sd * p.kf_r_sd
    r.dz_est = dz_est

    # Deadbeat: delta dU = -(a/b) dz ; affine dU = -(a dz + c s)/b  (dz: the estimate)
    k = _storage_of(p, opened)
    sign = _b_sign_of(p, opened)
    a = s.a[k]
    b = sign * s.b[k]
    if not (abs_value(b) >= B_MIN_MAGNITUDE):
        r.numeric_fault = True
        return r
    du = -(a / b) * dz_est
    if affine:
        du = -(a * dz_est + s.c[k] * p.c_scale) / b
    u0 = _u0_of(p, opened)
    if not (is_finite(dz) and is_finite(du) and is_finite(u0 + du)):
        r.numeric_fault = True
        return r
    r.u_cmd = u0 + du
    r.u_applied = clamp(clamp(r.u_cmd, p.u_min, p.u_max), -p.torque_limit, p.torque_limit)
    r.acted = True
    s.pending = Pending(True, opened, dz_est, r.u_applied - u0)
    return r
