#include "legswing/adaptive.hpp"

#include "legswing/numeric.hpp"

namespace legswing {

namespace {

struct Bounds {
  double a_lo, a_hi, b_lo, b_hi, c_lo, c_hi;
};

// The normaliser n^2 = eps + X'X divides the adaptive step: eps's table
// minimum. (Valid parameters keep n^2 >= eps and |b| >= kBMinMagnitude; the
// law checks both anyway, so no parameter path can make it divide by ~0.)
constexpr double kNormaliserMin = 1e-6;

bool shared_halves(const Params& p) { return p.variant == kVariant2Mo2Me2Ad; }

// Which stored parameter set model m reads and writes. 2Ad keeps one set
// (index 1) and reads it for model 3 with b's sign flipped.
int storage_of(const Params& p, int m) { return (shared_halves(p) && m == 2) ? 1 : m; }
double b_sign_of(const Params& p, int m) { return (shared_halves(p) && m == 2) ? -1.0 : 1.0; }

Bounds bounds_of(const Params& p, int m) {
  if (m == 0) return {p.a1_lo, p.a1_hi, p.b1_lo, p.b1_hi, p.c1_lo, p.c1_hi};
  if (m == 1 || shared_halves(p)) {
    const Bounds b2 = {p.a2_lo, p.a2_hi, p.b2_lo, p.b2_hi, p.c2_lo, p.c2_hi};
    if (m == 1) return b2;
    // 2Ad, model 3: b3 = -b2, so b3 lies in [-b2_hi, -b2_lo].
    return {b2.a_lo, b2.a_hi, -b2.b_hi, -b2.b_lo, b2.c_lo, b2.c_hi};
  }
  return {p.a3_lo, p.a3_hi, p.b3_lo, p.b3_hi, p.c3_lo, p.c3_hi};
}

// U0 of each model: the nominal torque of the second half swing points the
// other way (it must push a clockwise swing).
double u0_of(const Params& p, int m) { return m == 2 ? -p.u0 : p.u0; }

// Model whose interval this event opens; -1 if the variant ignores it.
int model_opened(const Params& p, int8_t direction) {
  if (p.variant == kVariant1Mo1Me1Ad) return direction > 0 ? 0 : -1;
  return direction > 0 ? 1 : 2;
}

// Keep the mirrored copy of 2Ad's shared set in step, for telemetry.
void mirror_shared(const Params& p, AdaptState* s) {
  if (!shared_halves(p)) return;
  s->a[2] = s->a[1];
  s->b[2] = -s->b[1];
  s->c[2] = s->c[1];
}

// Law 1's initial covariance for a set whose bounds are bd: p0*I, or with
// rls_p0_shape = 1 p0*diag((hi - lo)^2): each estimate's prior spread is its
// own bounds' width, so the first steps move c (wide bounds) more than a and
// b (narrow ones) instead of moving what the regressor's scale favours (dU's
// ~10 N*m loads an isotropic step onto b; docs/laws.md, the twin's start).
void rls_initial_cov(const Params& p, const Bounds& bd, double* cov) {
  for (int i = 0; i < kRlsN * kRlsN; ++i) cov[i] = 0.0;
  if (p.rls_p0_shape == kRlsP0Box) {
    const double da = bd.a_hi - bd.a_lo;
    const double db = bd.b_hi - bd.b_lo;
    const double dc = bd.c_hi - bd.c_lo;
    cov[0] = p.rls_p0 * (da * da);
    cov[kRlsN + 1] = p.rls_p0 * (db * db);
    cov[2 * kRlsN + 2] = p.rls_p0 * (dc * dc);
    return;
  }
  for (int i = 0; i < kRlsN; ++i) cov[i * (kRlsN + 1)] = p.rls_p0;
}

// Law 1: recursive least squares with forgetting f over the stored set
// w = [a, b, c] (b as stored: 2Ad's model 3 enters with phi_b = -dU), n = 3
// (affine) or 2 (delta: c is not adapted):
//   K = P phi / (f + phi' P phi),   w <- w + K e,   P <- (P - K phi' P) / f
// then trace(P) is scaled back to rls_p_max (no wind-up while the loop
// holds still and phi keeps one direction); the caller projects w.
// Returns false on a non-finite result (the caller reports a numeric fault).
bool rls_update(const Params& p, const Bounds& bd, double* cov, const double* phi, int n, double e,
                double* w) {
  double pphi[kRlsN] = {0.0, 0.0, 0.0};
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) pphi[i] = pphi[i] + cov[i * kRlsN + j] * phi[j];
  }
  double den = p.rls_forget;
  for (int i = 0; i < n; ++i) den = den + phi[i] * pphi[i];
  if (!is_finite(den)) return false;
  // den >= f >= 0.5 while P is positive semi-definite. Should rounding ever
  // break that, restart P instead of dividing by a number near zero.
  if (!(den >= 0.5 * p.rls_forget)) {
    rls_initial_cov(p, bd, cov);
    return true;
  }
  double gain[kRlsN] = {0.0, 0.0, 0.0};
  for (int i = 0; i < n; ++i) gain[i] = pphi[i] / den;
  for (int i = 0; i < n; ++i) w[i] = w[i] + gain[i] * e;
  // P stays symmetric: compute the upper triangle, mirror it.
  double trace = 0.0;
  for (int i = 0; i < n; ++i) {
    for (int j = i; j < n; ++j) {
      const double v = (cov[i * kRlsN + j] - gain[i] * pphi[j]) / p.rls_forget;
      cov[i * kRlsN + j] = v;
      cov[j * kRlsN + i] = v;
    }
    trace = trace + cov[i * kRlsN + i];
  }
  if (!is_finite(trace)) return false;
  if (trace > p.rls_p_max) {  // trace > p_max > 0: the division is safe
    const double scale = p.rls_p_max / trace;
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) cov[i * kRlsN + j] = cov[i * kRlsN + j] * scale;
    }
  }
  return true;
}

// Law 1's projection (affine) onto the bounds in P's metric, a then b: a
// clipped estimate moves the others by their regression on it, as the RLS
// posterior's mean given that value,
//   w_i <- w_i + (P_ij / P_jj) (x_j - w_j),   P <- P - P_:j P_j: / P_jj,
// on local copies of P's columns (the stored covariance is not changed); then
// every estimate is clipped on its own (c's bounds; a free a pushed out by
// b's move). Clipping each estimate alone
// instead keeps c's move along the direction the deadbeat loop never excites
// while undoing the a, b moves it compensates (docs/laws.md, the 2Mo-2Me-1Ad
// patch). P is positive semi-definite with trace <= rls_p_max, so
// |P_ij / P_jj| <= sqrt(rls_p_max / P_jj): the guard P_jj > kCovPivotMin
// keeps every ratio finite (below it the estimate is clipped alone).
constexpr double kCovPivotMin = 1e-12;

void rls_project(const double* cov, double sign, const Bounds& bd, double* w) {
  // Column j of P (P is symmetric); b's column becomes its conditional one
  // once a is fixed: the only entries of P - P_:a P_a: / P_aa used later.
  double col[2][kRlsN];
  for (int i = 0; i < kRlsN; ++i) {
    col[0][i] = cov[i * kRlsN];
    col[1][i] = cov[i * kRlsN + 1];
  }
  bool fixed[kRlsN] = {false, false, false};
  for (int j = 0; j < 2; ++j) {
    // b is stored as sign * (the model's b); its bounds are the model's.
    const double sj = j == 0 ? 1.0 : sign;
    const double lo = j == 0 ? bd.a_lo : bd.b_lo;
    const double hi = j == 0 ? bd.a_hi : bd.b_hi;
    const double x = sj * clamp(sj * w[j], lo, hi);
    if (x == w[j]) continue;
    fixed[j] = true;
    const double d = x - w[j];
    const double pjj = col[j][j];
    w[j] = x;
    if (!(pjj > kCovPivotMin)) continue;
    for (int i = 0; i < kRlsN; ++i) {
      if (!fixed[i]) w[i] = w[i] + (col[j][i] / pjj) * d;
    }
    if (j == 0) {
      for (int i = 0; i < kRlsN; ++i) col[1][i] = col[1][i] - col[0][i] * col[0][1] / pjj;
    }
  }
  w[0] = clamp(w[0], bd.a_lo, bd.a_hi);
  w[1] = sign * clamp(sign * w[1], bd.b_lo, bd.b_hi);
  w[2] = clamp(w[2], bd.c_lo, bd.c_hi);
}

// meas_filter = 1: scalar Kalman filter over the per-swing model
//   dz(k+1) = a dz(k) + b dU(k) + c s + w,   y = dz + v,   w ~ q^2, v ~ r^2.
// e = y - (model's prediction) is the innovation, so the prior is y - e:
//   P- = a^2 P + q^2,  S = P- + r^2,  K = P- / S,  dz = (y - e) + K e,  P = (1 - K) P-
// An innovation with e^2 > gate^2 S says the model is off, not the sensor:
// take the measurement (dz = y, P = r^2), as after a start.
double kalman_update(const Params& p, AdaptState* s, double a, double y, double e) {
  const double r2 = p.kf_r_sd * p.kf_r_sd;
  const double prior_var = a * a * s->kf_var + p.kf_q_sd * p.kf_q_sd;
  const double innov_var = prior_var + r2;  // >= r^2 >= 1e-6 (table): a safe divisor
  if (e * e > p.kf_gate * p.kf_gate * innov_var) {
    s->kf_var = r2;
    return y;
  }
  const double gain = prior_var / innov_var;
  s->kf_var = (1.0 - gain) * prior_var;
  return (y - e) + gain * e;
}

// Stored set k holds model k (2Ad's set 2 is a mirror: never updated).
void rls_reset(AdaptState* s, const Params& p) {
  for (int k = 0; k < 3; ++k) rls_initial_cov(p, bounds_of(p, k), s->cov[k]);
}

}  // namespace

void adapt_reset(AdaptState* s, const Params& p) {
  s->a[0] = p.a1; s->b[0] = p.b1; s->c[0] = p.c1;
  s->a[1] = p.a2; s->b[1] = p.b2; s->c[1] = p.c2;
  s->a[2] = p.a3; s->b[2] = p.b3; s->c[2] = p.c3;
  mirror_shared(p, s);
  rls_reset(s, p);
  s->kf_var = p.kf_r_sd * p.kf_r_sd;
  s->pending = {false, 0, 0.0, 0.0};
}

EventResult on_event(const Params& p, AdaptState* s, int8_t direction, double z) {
  EventResult r = {false, 0, 0.0, 0.0, 0.0, 0.0, 0.0, false};
  const bool affine = p.formulation == kFormulationAffine;
  const bool kalman = p.meas_filter == kMeasKalman;
  const int opened = model_opened(p, direction);
  const double dz = z - p.z0;
  r.dz = dz;
  r.dz_est = dz;
  if (opened < 0) return r;

  // The interval that ends here belongs to the model opened by the previous
  // event; in 1Mo that is model 1 again, in 2Mo the other half's model.
  const int closed = p.variant == kVariant1Mo1Me1Ad ? 0 : (opened == 1 ? 2 : 1);
  const bool interval = s->pending.valid && s->pending.model == closed;
  double dz_est = dz;
  if (interval && (p.adaptive || kalman)) {
    const int k = storage_of(p, closed);
    const double sign = b_sign_of(p, closed);
    const Bounds bd = bounds_of(p, closed);
    const double a = s->a[k];
    const double b = sign * s->b[k];
    const double c = affine ? s->c[k] : 0.0;
    const double dz_k = s->pending.dz;
    const double du_k = s->pending.du;
    // eq. 2: e(k) = dz(k+1) - a dz(k) - b dU(k)   [- c s, affine]
    double e = dz - a * dz_k - b * du_k;
    if (affine) e = e - c * p.c_scale;
    if (kalman) {
      dz_est = kalman_update(p, s, a, dz, e);
      if (!is_finite(dz_est) || !is_finite(s->kf_var)) {
        r.numeric_fault = true;
        return r;
      }
    }
    if (p.adaptive) {
      double a_new, b_new, c_new;
      if (p.law == kLawRls) {
        const double phi[kRlsN] = {dz_k, sign * du_k, p.c_scale};
        double w[kRlsN] = {a, s->b[k], c};
        if (!rls_update(p, bd, s->cov[k], phi, affine ? 3 : 2, e, w)) {
          r.numeric_fault = true;
          return r;
        }
        if (affine && p.rls_proj == kRlsProjCov) {
          rls_project(s->cov[k], sign, bd, w);
          a_new = w[0];
          b_new = w[1];
          c_new = w[2];
        } else {  // rls_proj = 0 (and delta): each estimate clipped on its own
          a_new = clamp(w[0], bd.a_lo, bd.a_hi);
          b_new = sign * clamp(sign * w[1], bd.b_lo, bd.b_hi);
          c_new = affine ? clamp(w[2], bd.c_lo, bd.c_hi) : 0.0;
        }
      } else {
        // eq. 3: n^2 = eps + X'X, X = [dz(k), dU(k)]   [, s]
        double n2 = p.eps + dz_k * dz_k + du_k * du_k;
        if (affine) n2 = n2 + p.c_scale * p.c_scale;
        if (!(n2 >= kNormaliserMin)) {
          r.numeric_fault = true;
          return r;
        }
        const double g = e / n2;
        // eqs. 8-11: h = w + lambda e/n^2 X, then projection onto the bounds.
        a_new = clamp(a + p.lambda_a * g * dz_k, bd.a_lo, bd.a_hi);
        b_new = sign * clamp(b + p.lambda_b * g * du_k, bd.b_lo, bd.b_hi);
        c_new = affine ? clamp(c + p.lambda_c * g * p.c_scale, bd.c_lo, bd.c_hi) : 0.0;
      }
      // clamp() passes NaN through: a NaN estimate must never be stored.
      if (!is_finite(e) || !is_finite(a_new) || !is_finite(b_new) || !is_finite(c_new)) {
        r.numeric_fault = true;
        return r;
      }
      s->a[k] = a_new;
      s->b[k] = b_new;
      if (affine) s->c[k] = c_new;
      mirror_shared(p, s);
      r.adapted = static_cast<uint8_t>(closed + 1);
      r.pred_error = e;
    }
  } else if (kalman) {
    // No prediction to weigh the measurement against: take it as it is.
    s->kf_var = p.kf_r_sd * p.kf_r_sd;
  }
  r.dz_est = dz_est;

  // Deadbeat (Sec. 3.2): choose dU so that the model predicts dz(k+1) = 0.
  //   delta:  dU = -(a/b) dz          affine:  dU = -(a dz + c s)/b
  // (dz is the Kalman estimate with meas_filter = 1.)
  const int k = storage_of(p, opened);
  const double sign = b_sign_of(p, opened);
  const double a = s->a[k];
  const double b = sign * s->b[k];
  if (!(abs_value(b) >= kBMinMagnitude)) {
    r.numeric_fault = true;
    return r;
  }
  double du = -(a / b) * dz_est;
  if (affine) du = -(a * dz_est + s->c[k] * p.c_scale) / b;
  const double u0 = u0_of(p, opened);
  if (!is_finite(dz) || !is_finite(du) || !is_finite(u0 + du)) {
    r.numeric_fault = true;
    return r;
  }
  r.u_cmd = u0 + du;
  r.u_applied = clamp(clamp(r.u_cmd, p.u_min, p.u_max), -p.torque_limit, p.torque_limit);
  r.acted = true;
  // The regressor uses the torque actually applied, not the one asked for.
  s->pending = {true, static_cast<uint8_t>(opened), dz_est, r.u_applied - u0};
  return r;
}

}  // namespace legswing
