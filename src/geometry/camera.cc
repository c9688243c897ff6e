// Camera models: validation, distortion with Jacobians, inversion (fast blocked Newton with a
// robust damped-Newton fallback), projection. The models and formulas are in camera.h.
#include "sospnp/camera.h"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <iterator>
#include <limits>
#include <utility>

#include "simd/dispatch.h"
#include "sospnp/errors.h"

#define SOSPNP_INLINE SOSPNP_ALWAYS_INLINE

namespace sospnp {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.14159265358979323846;

// OpenCV equidistant model: theta_d(theta) and its derivative.
double fisheye_theta_d(const std::vector<double>& k, double th, double* deriv = nullptr) {
  const double t2 = th * th;
  const double poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
  if (deriv) *deriv = 1.0 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
  return th * poly;
}

// Every model's distortion in one form (camera.h): of the undistorted normalised point (x, y),
// r2 = x^2 + y^2,
//   radial = (1 + a0 r2 + a1 r2^2 + a2 r2^3 + a3 r2^4) / (1 + b0 r2 + b1 r2^2 + b2 r2^3)
//   x' = x radial + 2 p1 x y + p2 (r2 + 2 x^2) + s0 r2 + s1 r2^2
//   y' = y radial + p1 (r2 + 2 y^2) + 2 p2 x y + s2 r2 + s3 r2^2
// then (opencv) the tilt homography H. For fisheye models (x, y) is the equidistant point.
struct Dist {
  double a[4] = {0, 0, 0, 0};
  double b[3] = {0, 0, 0};
  double p1 = 0, p2 = 0;
  double s[4] = {0, 0, 0, 0};
  bool radial_only = true;  // p = s = 0 and no tilt: a 1-D problem in the radius
  bool tilt = false;
  bool wrap = false;  // fisheye models: bearings from the equidistant point
  double tmax = 0;    // largest |x|^2 of the camera's branch (set by pixels_to_bearings)
  double rd_fold = std::numeric_limits<double>::infinity();  // radial-only: r_d(r_fold) (ditto)
  Eigen::Matrix3d H = Eigen::Matrix3d::Identity(), Hinv = Eigen::Matrix3d::Identity();
};

// cv::computeTiltProjectionMatrix.
Eigen::Matrix3d tilt_matrix(double tau_x, double tau_y) {
  const double cx = std::cos(tau_x), sx = std::sin(tau_x), cy = std::cos(tau_y), sy = std::sin(tau_y);
  Eigen::Matrix3d rx, ry, pz;
  rx << 1, 0, 0, 0, cx, sx, 0, -sx, cx;
  ry << cy, 0, -sy, 0, 1, 0, sy, 0, cy;
  const Eigen::Matrix3d rxy = ry * rx;
  pz << rxy(2, 2), 0, -rxy(0, 2), 0, rxy(2, 2), -rxy(1, 2), 0, 0, 1;
  return pz * rxy;
}

Dist dist_of(const Camera& c) {
  Dist D;
  const std::vector<double>& d = c.dist;
  if (c.model == CameraModel::kOpenCV) {
    const size_t n = d.size();
    D.a[0] = d[0];
    D.a[1] = d[1];
    D.p1 = d[2];
    D.p2 = d[3];
    if (n > 4) D.a[2] = d[4];
    if (n > 5)
      for (int i = 0; i < 3; ++i) D.b[i] = d[5 + i];
    if (n > 8)
      for (int i = 0; i < 4; ++i) D.s[i] = d[8 + i];
    if (n > 12 && (d[12] != 0.0 || d[13] != 0.0)) {
      D.tilt = true;
      D.H = tilt_matrix(d[12], d[13]);
      D.Hinv = D.H.inverse();
    }
  } else if (c.model == CameraModel::kFisheye) {
    for (int i = 0; i < 4; ++i) D.a[i] = d[i];
    D.wrap = true;
  } else if (c.model == CameraModel::kThinPrismFisheye) {  // k1, k2, p1, p2, k3, k4, sx1, sy1
    D.a[0] = d[0];
    D.a[1] = d[1];
    D.p1 = d[2];
    D.p2 = d[3];
    D.a[2] = d[4];
    D.a[3] = d[5];
    D.s[0] = d[6];
    D.s[2] = d[7];
    D.wrap = true;
  }
  D.radial_only =
      D.p1 == 0 && D.p2 == 0 && D.s[0] == 0 && D.s[1] == 0 && D.s[2] == 0 && D.s[3] == 0 && !D.tilt;
  return D;
}

// The distortion without the tilt, with its Jacobian (J may be null).
inline Eigen::Vector2d apply(const Dist& D, double x, double y, Eigen::Matrix2d* J) {
  const double r2 = x * x + y * y;
  const double num = 1.0 + r2 * (D.a[0] + r2 * (D.a[1] + r2 * (D.a[2] + r2 * D.a[3])));
  const double den = 1.0 + r2 * (D.b[0] + r2 * (D.b[1] + r2 * D.b[2]));
  const double radial = num / den;
  const double pr_x = r2 * (D.s[0] + r2 * D.s[1]), pr_y = r2 * (D.s[2] + r2 * D.s[3]);
  const Eigen::Vector2d xd(x * radial + 2 * D.p1 * x * y + D.p2 * (r2 + 2 * x * x) + pr_x,
                           y * radial + D.p1 * (r2 + 2 * y * y) + 2 * D.p2 * x * y + pr_y);
  if (J) {
    const double dnum = D.a[0] + r2 * (2 * D.a[1] + r2 * (3 * D.a[2] + 4 * D.a[3] * r2));
    const double dden = D.b[0] + r2 * (2 * D.b[1] + 3 * D.b[2] * r2);
    const double drad = (dnum * den - num * dden) / (den * den);  // d radial / d r2
    const double dpx = D.s[0] + 2 * D.s[1] * r2, dpy = D.s[2] + 2 * D.s[3] * r2;
    (*J)(0, 0) = radial + 2 * x * x * drad + 2 * D.p1 * y + 6 * D.p2 * x + 2 * x * dpx;
    (*J)(0, 1) = 2 * x * y * drad + 2 * D.p1 * x + 2 * D.p2 * y + 2 * y * dpx;
    (*J)(1, 0) = 2 * x * y * drad + 2 * D.p1 * x + 2 * D.p2 * y + 2 * x * dpy;
    (*J)(1, 1) = radial + 2 * y * y * drad + 6 * D.p1 * y + 2 * D.p2 * x + 2 * y * dpy;
  }
  return xd;
}

// The tilt homography of a distorted point, with its Jacobian (J may be null).
inline Eigen::Vector2d apply_tilt(const Eigen::Matrix3d& H, const Eigen::Vector2d& p, Eigen::Matrix2d* J) {
  const Eigen::Vector3d h = H * Eigen::Vector3d(p[0], p[1], 1.0);
  const double iw = h[2] != 0 ? 1.0 / h[2] : 1.0;  // as cv::projectPoints
  const Eigen::Vector2d out(h[0] * iw, h[1] * iw);
  if (J) {
    for (int i = 0; i < 2; ++i)
      for (int j = 0; j < 2; ++j) (*J)(i, j) = (H(i, j) - out[i] * H(2, j)) * iw;
  }
  return out;
}

// The robust inverse of apply (no tilt): damped Newton from xd. ok: converged, det J > 0.
Eigen::Vector2d undistort_core(const Dist& D, const Eigen::Vector2d& xd, bool* ok) {
  Eigen::Vector2d x = xd;
  Eigen::Matrix2d J;
  Eigen::Vector2d r = apply(D, x[0], x[1], &J) - xd;
  double rn = r.norm();
  const double tol = 1e-15 * std::max(1.0, xd.norm());
  for (int it = 0; it < 100 && rn > tol; ++it) {
    const Eigen::Vector2d step = J.fullPivLu().solve(r);
    if (!step.allFinite()) break;
    double alpha = 1.0;
    bool improved = false;
    for (int ls = 0; ls < 30; ++ls) {
      const Eigen::Vector2d xt = x - alpha * step;
      Eigen::Matrix2d Jt;
      const Eigen::Vector2d rt = apply(D, xt[0], xt[1], &Jt) - xd;
      if (rt.norm() < rn) {
        x = xt;
        J = Jt;
        r = rt;
        rn = rt.norm();
        improved = true;
        break;
      }
      alpha *= 0.5;
    }
    if (!improved) break;
  }
  // on the camera's branch: det J > 0 and a positive radial factor (num, den > 0)
  const double r2 = x.squaredNorm();
  const double num = 1.0 + r2 * (D.a[0] + r2 * (D.a[1] + r2 * (D.a[2] + r2 * D.a[3])));
  const double den = 1.0 + r2 * (D.b[0] + r2 * (D.b[1] + r2 * D.b[2]));
  if (ok) *ok = rn <= 1e-10 * std::max(1.0, xd.norm()) && J.determinant() > 0 && num > 0 && den > 0;
  return x;
}

// From here to the end of the fast inversion: no FMA contraction (target("avx512f") would allow
// it), so that every copy of the chunk kernels gives the bits of the portable one; no trapping
// math, so that the selects of the iterations (a step computed for every point, kept for those
// that have not passed) vectorise: it changes no value, only which floating-point exception
// flags may be raised.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC push_options
#pragma GCC optimize("fp-contract=off", "no-trapping-math")
#elif defined(__clang__)
#pragma clang fp contract(off)
#endif

// sin(th) / th and cos(th) for th in [0, pi] (to ~2e-16, vectorisable): Taylor series of
// a = th / 4, then two angle doublings.
SOSPNP_INLINE void sinc_cos(double th, double* sinc, double* cos) {
  const double a = 0.25 * th, t = a * a;
  // sin(a) / a and cos(a): the series to t^8 and t^9 (remainders < 1e-19 for a <= pi / 4)
  const double S =
      1.0 +
      t * (-1.0 / 6 +
           t * (1.0 / 120 +
                t * (-1.0 / 5040 + t * (1.0 / 362880 +
                                        t * (-1.0 / 39916800 + t * (1.0 / 6227020800.0 +
                                                                    t * (-1.0 / 1307674368000.0 +
                                                                         t * (1.0 / 355687428096000.0))))))));
  const double C =
      1.0 +
      t * (-0.5 + t * (1.0 / 24 +
                       t * (-1.0 / 720 +
                            t * (1.0 / 40320 +
                                 t * (-1.0 / 3628800 + t * (1.0 / 479001600 +
                                                            t * (-1.0 / 87178291200.0 +
                                                                 t * (1.0 / 20922789888000.0 +
                                                                      t * (-1.0 / 6402373705728000.0)))))))));
  const double sa = a * S;
  const double c_half = 1.0 - 2.0 * sa * sa;  // cos(th / 2)
  *sinc = S * C * c_half;                     // sin(th) / th = 4 sin(a) cos(a) cos(th/2) / (4 a)
  *cos = 1.0 - 8.0 * sa * sa * C * C;         // 1 - 2 sin^2(th / 2)
}

// A bearing from an undistorted point of the model's normalised coordinates.
inline Eigen::Vector3d bearing_of(const Dist& D, double x, double y) {
  if (!D.wrap) return Eigen::Vector3d(x, y, 1.0).normalized();
  const double th = std::hypot(x, y);
  if (!(th <= kPi)) return Eigen::Vector3d::Constant(kNaN);
  double sc, c;
  sinc_cos(th, &sc, &c);
  return Eigen::Vector3d(sc * x, sc * y, c);
}

// ---- the fast inversion (pixels_to_bearings) --------------------------------------------------
// Points go in chunks of kChunk, structure of arrays on the stack; each stage is a loop over the
// chunk without branches, so that the compiler vectorises it (AVX-512 and AVX2 copies of the
// chunk kernels are chosen at run time on x86-64; no FMA in any copy (fp-contract off), so all
// give the bits of the portable one):
//   1. pixel -> distorted normalised point (K^-1, then the inverse tilt homography);
//   2. from a first-order start, steps until every point of the chunk passes the accuracy check
//      or kRadialMax / kGeneralMax steps are done; each pass evaluates the model at every
//      point's iterate, checks it, and steps only the points that have not yet passed (a select,
//      no branch): a point keeps its first iterate that passes, so its bits do not depend on the
//      other points of its chunk (pixel_to_bearing is this path for n = 1). Radial-only models
//      solve the 1-D h(c) = c num(c^2 s) - den(c^2 s) = 0 for the scale c of x = c x_d
//      (s = |x_d|^2) by Halley steps from c0 = den(s) / num(s); the others the 2-D
//      G(x) = x num(r^2) + den(r^2) (T(x) - x_d) = 0 (= den F: no division but 1 / det J) by
//      Newton steps from x0 = (x_d - T(x_d)) den(|x_d|^2) / num(|x_d|^2). The polynomials are
//      instantiated for their degree (1, 2 or 4 radial coefficients; rational; prism terms);
//   3. the accuracy check at an iterate: |distort(x) - x_d| <= 1e-15 |(x_d, 1)|, on the camera's
//      branch (det J > 0, den > 0, num > 0 (radial: h' > 0, c > 0), |x| < kRmax, fisheye models
//      theta <= pi); radial-only models: |x_d| >= r_d(r_fold) (beyond the fold) is NaN at once,
//      as the robust path would give;
//   4. the bearing, normalize(x, y, 1) or (sin(theta) / theta (x, y), cos(theta)).
// Points that fail the check after the last step (near the fold, or without an inverse) take the
// robust path: radial-only models a safeguarded Newton on [0, r_fold] of the radius (r_fold: the
// first zero of d r_d / d r, computed once per set of coefficients), the others the damped
// Newton of undistort().
constexpr int kChunk = 64;
constexpr int kRadialMax = 6;    // Halley steps at most (cubic convergence; 3 suffice in images)
constexpr int kGeneralMax = 8;   // Newton steps at most (quadratic; 5 suffice in images)
constexpr int kGeneralFree = 3;  // the first Newton steps, taken without the check
constexpr double kTol = 1e-15;
constexpr double kRmax = 1e4;  // largest undistorted radius of the pinhole models (89.994 deg)

// sqrt in the vectorised loops (CMakeLists.txt builds this file with -fno-math-errno: no branch).
SOSPNP_INLINE double fsqrt(double x) { return std::sqrt(x); }

// The pixel -> distorted normalised point map.
struct Frame {
  double ifx, ify, cx, cy, skew;
  bool tilt;
  double G[9];  // inverse tilt homography, row-major
};

SOSPNP_INLINE void normalise(const Frame& F, const double* __restrict p, int m, double* __restrict xd,
                             double* __restrict yd) {
  const double ifx = F.ifx, ify = F.ify, cx = F.cx, cy = F.cy, skew = F.skew;
  for (int i = 0; i < m; ++i) {
    const double y = (p[2 * i + 1] - cy) * ify;
    yd[i] = y;
    xd[i] = (p[2 * i] - cx - skew * y) * ifx;
  }
  if (F.tilt) {
    const double* G = F.G;
    for (int i = 0; i < m; ++i) {
      const double x = xd[i], y = yd[i];
      const double iw = 1.0 / (G[6] * x + G[7] * y + G[8]);
      xd[i] = (G[0] * x + G[1] * y + G[2]) * iw;
      yd[i] = (G[3] * x + G[4] * y + G[5]) * iw;
    }
  }
}

// The radial numerator num(t) = 1 + a0 t + a1 t^2 + a2 t^3 + a3 t^4 of NA (1, 2 or 4)
// coefficients and its first two derivatives in t.
template <int NA>
SOSPNP_INLINE double num_of(const double* a, double t) {
  if constexpr (NA == 1) return 1.0 + t * a[0];
  if constexpr (NA == 2) return 1.0 + t * (a[0] + t * a[1]);
  return 1.0 + t * (a[0] + t * (a[1] + t * (a[2] + t * a[3])));
}
template <int NA>
SOSPNP_INLINE double dnum_of(const double* a, double t) {
  if constexpr (NA == 1) return a[0];
  if constexpr (NA == 2) return a[0] + t * (2 * a[1]);
  return a[0] + t * (2 * a[1] + t * (3 * a[2] + 4 * a[3] * t));
}
template <int NA>
SOSPNP_INLINE double ddnum_of(const double* a, double t) {
  if constexpr (NA == 1) return 0.0;
  if constexpr (NA == 2) return 2 * a[1];
  return 2 * a[1] + t * (6 * a[2] + 12 * a[3] * t);
}

// Radial-only models: Halley steps on h(c) until the chunk passes the check. okf: 1 accepted,
// 2 beyond the fold (NaN), 0 robust path.
template <int NA, bool Rational>
SOSPNP_INLINE void radial_solve(const Dist& D, const double* __restrict xd, const double* __restrict yd,
                                int m, double* __restrict xu, double* __restrict yu, double* __restrict okf) {
  const double a[4] = {D.a[0], D.a[1], D.a[2], D.a[3]};
  const double b0 = D.b[0], b1 = D.b[1], b2 = D.b[2];
  const double tmax = D.tmax, rd_fold = D.rd_fold;
  // the state of the iteration in arrays of this function: the selects then store unconditionally
  alignas(64) double s[kChunk], c[kChunk], acc[kChunk];
  for (int i = 0; i < m; ++i) {
    const double ss = xd[i] * xd[i] + yd[i] * yd[i];
    s[i] = ss;
    c[i] = (Rational ? 1.0 + ss * (b0 + ss * (b1 + ss * b2)) : 1.0) / num_of<NA>(a, ss);
    acc[i] = fsqrt(ss) < rd_fold ? 0.0 : 2.0;
  }
  for (int k = 0;; ++k) {
    for (int i = 0; i < m; ++i) {
      const double cc = c[i], ss = s[i], cs = cc * ss, t = cc * cs;
      const double num = num_of<NA>(a, t), dnum = dnum_of<NA>(a, t), ddnum = ddnum_of<NA>(a, t);
      double h = cc * num - 1.0, hp = num + 2 * t * dnum, hpp = cs * (6 * dnum + 4 * t * ddnum), den = 1.0;
      if (Rational) {
        den = 1.0 + t * (b0 + t * (b1 + t * b2));
        const double dden = b0 + t * (2 * b1 + 3 * b2 * t);
        const double ddden = 2 * b1 + 6 * b2 * t;
        h = cc * num - den;
        hp -= 2 * cs * dden;
        hpp -= 2 * ss * dden + 4 * cs * cs * ddden;
      }
      // |x(c) - x_d| = |h| / den |x_d| <= kTol |(x_d, 1)|, squared
      const bool ok =
          (h * h * ss <= kTol * kTol * den * den * (1.0 + ss)) & (den > 0) & (hp > 0) & (cc > 0) & (t < tmax);
      const double o = acc[i] != 0 ? acc[i] : (ok ? 1.0 : 0.0);
      acc[i] = o;
      const double next = cc - 2 * h * hp / (2 * hp * hp - h * hpp);
      c[i] = o != 0 ? cc : next;
    }
    long pending = 0;  // a reduction of its own: in the loop above it would stop the vectoriser
    for (int i = 0; i < m; ++i) pending += acc[i] == 0;
    if (pending == 0 || k == kRadialMax) break;
  }
  for (int i = 0; i < m; ++i) {
    xu[i] = c[i] * xd[i];
    yu[i] = c[i] * yd[i];
    okf[i] = acc[i];
  }
}

// G(u, v) = (u, v) num + den (T(u, v) - x_d) and its Jacobian (camera.h's distortion times den).
struct GEval {
  double gx, gy, j00, j01, j10, j11, num, den;
};

template <int NA, bool Rational, bool Prism>
SOSPNP_INLINE GEval g_eval(const double* a, const double* b, const double* q, const double* s, double u,
                           double v, double X, double Y) {
  const double p1 = q[0], p2 = q[1];
  const double r2 = u * u + v * v, uv = u * v;
  GEval e;
  e.num = num_of<NA>(a, r2);
  const double dnum = dnum_of<NA>(a, r2);
  e.den = Rational ? 1.0 + r2 * (b[0] + r2 * (b[1] + r2 * b[2])) : 1.0;
  const double dden = Rational ? b[0] + r2 * (2 * b[1] + 3 * b[2] * r2) : 0.0;
  double tx = 2 * p1 * uv + p2 * (r2 + 2 * u * u), ty = p1 * (r2 + 2 * v * v) + 2 * p2 * uv;
  double txu = 2 * p1 * v + 6 * p2 * u, txv = 2 * p1 * u + 2 * p2 * v;
  double tyu = txv, tyv = 6 * p1 * v + 2 * p2 * u;
  if (Prism) {
    tx += r2 * (s[0] + r2 * s[1]);
    ty += r2 * (s[2] + r2 * s[3]);
    const double dpx = 2 * (s[0] + 2 * s[1] * r2), dpy = 2 * (s[2] + 2 * s[3] * r2);
    txu += u * dpx;
    txv += v * dpx;
    tyu += u * dpy;
    tyv += v * dpy;
  }
  const double ex = tx - X, ey = ty - Y;
  e.gx = u * e.num + e.den * ex;
  e.gy = v * e.num + e.den * ey;
  // (without a denominator no 0 * ex: the compiler may not drop it)
  const double qx = Rational ? 2 * (u * dnum + dden * ex) : 2 * (u * dnum);
  const double qy = Rational ? 2 * (v * dnum + dden * ey) : 2 * (v * dnum);
  e.j00 = e.num + u * qx + e.den * txu;
  e.j01 = v * qx + e.den * txv;
  e.j10 = u * qy + e.den * tyu;
  e.j11 = e.num + v * qy + e.den * tyv;
  return e;
}

// mask ? a : b for a mask of all ones or all zeros, on the bits.
SOSPNP_INLINE double bits_select(uint64_t mask, double a, double b) {
  uint64_t ua, ub;
  std::memcpy(&ua, &a, 8);
  std::memcpy(&ub, &b, 8);
  const uint64_t r = (ua & mask) | (ub & ~mask);
  double out;
  std::memcpy(&out, &r, 8);
  return out;
}

// Models with tangential, prism or tilt terms: Newton steps on G until the chunk passes the
// check. okf: 1 accepted, 0 robust path.
template <int NA, bool Rational, bool Prism>
SOSPNP_INLINE void general_solve(const Dist& D, const double* __restrict xd, const double* __restrict yd,
                                 int m, double* __restrict xu, double* __restrict yu,
                                 double* __restrict okf) {
  const double a[4] = {D.a[0], D.a[1], D.a[2], D.a[3]}, b[3] = {D.b[0], D.b[1], D.b[2]};
  const double q[2] = {D.p1, D.p2}, s[4] = {D.s[0], D.s[1], D.s[2], D.s[3]};
  const double p1 = D.p1, p2 = D.p2;
  const double tmax = D.tmax;
  alignas(64) double u[kChunk], v[kChunk], acc[kChunk];  // the state, as in radial_solve
  for (int i = 0; i < m; ++i) {
    const double X = xd[i], Y = yd[i], r2 = X * X + Y * Y;
    const double den0 = Rational ? 1.0 + r2 * (b[0] + r2 * (b[1] + r2 * b[2])) : 1.0;
    double tx = 2 * p1 * X * Y + p2 * (r2 + 2 * X * X), ty = p1 * (r2 + 2 * Y * Y) + 2 * p2 * X * Y;
    if (Prism) {
      tx += r2 * (s[0] + r2 * s[1]);
      ty += r2 * (s[2] + r2 * s[3]);
    }
    const double inv = den0 / num_of<NA>(a, r2);
    u[i] = (X - tx) * inv;
    v[i] = (Y - ty) * inv;
    acc[i] = 0.0;
  }
  // The first steps unchecked: from the first-order start no point of an image passes before
  // them, and the check (with its selects) costs as much as a step.
  for (int k = 0; k < kGeneralFree; ++k)
    for (int i = 0; i < m; ++i) {
      const double X = xd[i], Y = yd[i], x = u[i], y = v[i];
      const GEval e = g_eval<NA, Rational, Prism>(a, b, q, s, x, y, X, Y);
      const double idet = 1.0 / (e.j00 * e.j11 - e.j01 * e.j10);
      u[i] = x - (e.j11 * e.gx - e.j01 * e.gy) * idet;
      v[i] = y - (e.j00 * e.gy - e.j10 * e.gx) * idet;
    }
  for (int k = kGeneralFree;; ++k) {
    for (int i = 0; i < m; ++i) {
      const double X = xd[i], Y = yd[i], x = u[i], y = v[i];
      const GEval e = g_eval<NA, Rational, Prism>(a, b, q, s, x, y, X, Y);
      const double det = e.j00 * e.j11 - e.j01 * e.j10;  // den^2 det J at a root
      const bool ok = (e.gx * e.gx + e.gy * e.gy <= kTol * kTol * (1.0 + (X * X + Y * Y)) * e.den * e.den) &
                      (det > 0) & (e.den > 0) & (e.num > 0) & (x * x + y * y < tmax);
      const double idet = 1.0 / det;
      const double xn = x - (e.j11 * e.gx - e.j01 * e.gy) * idet;
      const double yn = y - (e.j00 * e.gy - e.j10 * e.gx) * idet;
      // keep (x, y) where the point has passed, as a select of bits (with ?: the compiler
      // branches around the step in the portable copy, which then does not vectorise)
      const uint64_t keep = 0 - static_cast<uint64_t>((acc[i] != 0) | ok);
      acc[i] = bits_select(keep, 1.0, 0.0);
      u[i] = bits_select(keep, x, xn);
      v[i] = bits_select(keep, y, yn);
    }
    long pending = 0;  // a reduction of its own: in the loop above it would stop the vectoriser
    for (int i = 0; i < m; ++i) pending += acc[i] == 0;
    if (pending == 0 || k == kGeneralMax) break;
  }
  for (int i = 0; i < m; ++i) {
    xu[i] = u[i];
    yu[i] = v[i];
    okf[i] = acc[i];
  }
}

// Bearings of the undistorted points, interleaved into out; Beyond: okf == 2 gives NaN.
template <bool Wrap, bool Beyond>
SOSPNP_INLINE void write_bearings(const double* __restrict xu, const double* __restrict yu,
                                  const double* __restrict okf, int m, double* __restrict out) {
  for (int i = 0; i < m; ++i) {
    const double x = xu[i], y = yu[i], q = x * x + y * y;
    double bx, by, bz;
    if (!Wrap) {
      const double in = 1.0 / fsqrt(q + 1.0);
      bx = x * in;
      by = y * in;
      bz = in;
    } else {
      const double th = fsqrt(q);
      // accepted points have theta^2 < tmax <= pi^2; the others are overwritten
      double sc;
      sinc_cos(th, &sc, &bz);
      bx = sc * x;
      by = sc * y;
    }
    if (Beyond) {
      const bool nan = okf[i] == 2.0;
      bx = nan ? kNaN : bx;
      by = nan ? kNaN : by;
      bz = nan ? kNaN : bz;
    }
    out[3 * i] = bx;
    out[3 * i + 1] = by;
    out[3 * i + 2] = bz;
  }
}

// The kernel of a model class: General (2-D Newton) or radial-only, NA radial coefficients,
// Rational, Prism (thin prism terms), Wrap (fisheye models: bearings from the equidistant point).
template <bool General, int NA, bool Rational, bool Prism, bool Wrap>
struct Kernel {
  // One chunk of m <= kChunk points: out (3m) and okf (m: 0 = robust path).
  static SOSPNP_INLINE void run(const Dist& D, const Frame& F, const double* px, int m, double* out,
                                double* okf) {
    alignas(64) double xd[kChunk], yd[kChunk], xu[kChunk], yu[kChunk];
    normalise(F, px, m, xd, yd);
    if constexpr (General)
      general_solve<NA, Rational, Prism>(D, xd, yd, m, xu, yu, okf);
    else
      radial_solve<NA, Rational>(D, xd, yd, m, xu, yu, okf);
    write_bearings<Wrap, !General>(xu, yu, okf, m, out);
  }
};

using ChunkFn = void (*)(const Dist&, const Frame&, const double*, int, double*, double*);

#ifdef SOSPNP_SIMD_X86
#define SOSPNP_CAMERA_SIMD 1
#define SOSPNP_AVX2 __attribute__((target("avx2")))
#ifdef __clang__  // Clang spells GCC's prefer-vector-width as an attribute of its own
#define SOSPNP_AVX512 __attribute__((target("avx512f,avx512dq,avx512vl"), min_vector_width(512)))
#else
#define SOSPNP_AVX512 __attribute__((target("avx512f,avx512dq,avx512vl,prefer-vector-width=512")))
#endif
#endif

// The copies of a kernel Impl (a struct with a static run(A...)): portable, AVX2, AVX-512, and
// the one this CPU runs (simd/dispatch.h), for every kernel of this file.
template <class Impl, class... A>
void copy_portable(A... a) {
  Impl::run(a...);
}
#ifdef SOSPNP_CAMERA_SIMD
template <class Impl, class... A>
SOSPNP_AVX2 void copy_avx2(A... a) {
  Impl::run(a...);
}
template <class Impl, class... A>
SOSPNP_AVX512 void copy_avx512(A... a) {
  Impl::run(a...);
}
#endif

// The widest copy in use: 0 the portable one, 1 AVX2, 2 AVX-512 (simd/dispatch.h).
int simd_level() { return detail::simd_level(); }

template <class Impl, class... A>
auto pick_copy() -> void (*)(A...) {
#ifdef SOSPNP_CAMERA_SIMD
  const int level = simd_level();
  if (level == 2) return &copy_avx512<Impl, A...>;
  if (level == 1) return &copy_avx2<Impl, A...>;
#endif
  return &copy_portable<Impl, A...>;
}

template <class K>
ChunkFn pick() {
  return pick_copy<K, const Dist&, const Frame&, const double*, int, double*, double*>();
}

// The pinhole path: normalize(Kinv [u, v, 1]) for n points with the operations of Eigen's
// (Kinv * Vector3d(u, v, 1)).normalized(): x = (k00 u + k01 v) + k02, ..., |x|^2 = (x^2 + y^2)
// + z^2, x / sqrt(|x|^2) (|x|^2 >= z^2 > 0 for finite pixels: Kinv's last row is (0, 0, 1)), in
// chunks the compiler vectorises. No FMA in any copy (fp-contract off): all give the bits of the
// scalar expression (tests/cpp/test_camera.cc).
SOSPNP_INLINE void pinhole_impl(const double* __restrict k, const double* __restrict px, Eigen::Index n,
                                double* __restrict out) {
  const double k00 = k[0], k10 = k[1], k20 = k[2], k01 = k[3], k11 = k[4], k21 = k[5], k02 = k[6], k12 = k[7],
               k22 = k[8];
  alignas(64) double x[kChunk], y[kChunk], z[kChunk];
  for (Eigen::Index i0 = 0; i0 < n; i0 += kChunk) {
    const int m = static_cast<int>(std::min<Eigen::Index>(kChunk, n - i0));
    const double* p = px + 2 * i0;
    for (int i = 0; i < m; ++i) {
      const double u = p[2 * i], v = p[2 * i + 1];
      const double a = (k00 * u + k01 * v) + k02, b = (k10 * u + k11 * v) + k12,
                   c = (k20 * u + k21 * v) + k22;
      const double r = fsqrt((a * a + b * b) + c * c);
      x[i] = a / r;
      y[i] = b / r;
      z[i] = c / r;
    }
    double* o = out + 3 * i0;
    for (int i = 0; i < m; ++i) {
      o[3 * i] = x[i];
      o[3 * i + 1] = y[i];
      o[3 * i + 2] = z[i];
    }
  }
}
struct Pinhole {
  static SOSPNP_INLINE void run(const double* k, const double* px, Eigen::Index n, double* out) {
    pinhole_impl(k, px, n, out);
  }
};

void pinhole(const double* k, const double* px, Eigen::Index n, double* out) {
  pick_copy<Pinhole, const double*, const double*, Eigen::Index, double*>()(k, px, n, out);
}

// The number of radial coefficients to evaluate: 1 (k1), 2 (k1, k2) or 4.
int radial_degree(const Dist& D) {
  if (D.a[2] != 0 || D.a[3] != 0) return 4;
  return D.a[1] != 0 ? 2 : 1;
}

ChunkFn chunk_fn(const Dist& D) {
  const bool rational = D.b[0] != 0 || D.b[1] != 0 || D.b[2] != 0;
  const bool prism = D.s[0] != 0 || D.s[1] != 0 || D.s[2] != 0 || D.s[3] != 0;
  const int na = radial_degree(D);
  if (D.radial_only) {
    if (D.wrap) {  // fisheye
      if (na == 1) return pick<Kernel<false, 1, false, false, true>>();
      if (na == 2) return pick<Kernel<false, 2, false, false, true>>();
      return pick<Kernel<false, 4, false, false, true>>();
    }
    if (rational) return pick<Kernel<false, 4, true, false, false>>();
    if (na == 1) return pick<Kernel<false, 1, false, false, false>>();
    if (na == 2) return pick<Kernel<false, 2, false, false, false>>();
    return pick<Kernel<false, 4, false, false, false>>();
  }
  if (D.wrap) return pick<Kernel<true, 4, false, true, true>>();  // thin_prism_fisheye
  if (rational)
    return prism ? pick<Kernel<true, 4, true, true, false>>() : pick<Kernel<true, 4, true, false, false>>();
  if (na <= 2)
    return prism ? pick<Kernel<true, 2, false, true, false>>() : pick<Kernel<true, 2, false, false, false>>();
  return prism ? pick<Kernel<true, 4, false, true, false>>() : pick<Kernel<true, 4, false, false, false>>();
}
// ---- project_many for the pinhole and the untilted OpenCV model (the LM's per-point kernel) ----
// The operations of in_domain_with and project_with (apply() without the tilt) as loops over a
// chunk without branches (structure of arrays; the AVX-512 and AVX2 copies are chosen at run
// time, no FMA: all give the bits of the portable copy), with project_with's operations, so the
// same bits as Camera::project (but for the sign of zero; without rational coefficients den = 1
// and the divisions by it are skipped: the same values). The pinhole model runs it with zero
// coefficients (the same values as without).
struct RadTan {
  double fx, fy, cx, cy, sk, a0, a1, a2, a3, b0, b1, b2, p1, p2, s0, s1, s2, s3, fold2;
};

template <bool Rational>
SOSPNP_INLINE void radtan_impl(const RadTan& C, const double* __restrict Xc, int m, double* __restrict px,
                               double* __restrict J, unsigned char* __restrict ok) {
  const double fx = C.fx, fy = C.fy, cx = C.cx, cy = C.cy, sk = C.sk, a0 = C.a0, a1 = C.a1, a2 = C.a2,
               a3 = C.a3, b0 = C.b0, b1 = C.b1, b2 = C.b2, p1 = C.p1, p2 = C.p2, s0 = C.s0, s1 = C.s1,
               s2 = C.s2, s3 = C.s3, fold2 = C.fold2;
  const bool no_fold = !(fold2 < std::numeric_limits<double>::infinity());  // pinhole: z > 0 is the domain
  alignas(64) double X[kChunk], Y[kChunk], Z[kChunk], u[kChunk], v[kChunk], inb[kChunk];
  alignas(64) double j0[kChunk], j1[kChunk], j2[kChunk], j3[kChunk], j4[kChunk], j5[kChunk];
  for (int i = 0; i < m; ++i) {
    X[i] = Xc[3 * i];
    Y[i] = Xc[3 * i + 1];
    Z[i] = Xc[3 * i + 2];
  }
  for (int i = 0; i < m; ++i) {
    const double PX = X[i], PY = Y[i], PZ = Z[i];
    // in the domain: finite, z > 0, below the fold (x - x == 0: x finite)
    const bool in = (PZ > 0) & (PX - PX == 0) & (PY - PY == 0) & (PZ - PZ == 0) &
                    (no_fold | (PX * PX + PY * PY < fold2 * (PZ * PZ)));
    inb[i] = in ? 1.0 : 0.0;
    const double x = PX / PZ, y = PY / PZ;
    const double r2 = x * x + y * y;
    const double num = 1.0 + r2 * (a0 + r2 * (a1 + r2 * (a2 + r2 * a3)));
    const double den = Rational ? 1.0 + r2 * (b0 + r2 * (b1 + r2 * b2)) : 1.0;
    const double radial = Rational ? num / den : num;
    const double pr_x = r2 * (s0 + r2 * s1), pr_y = r2 * (s2 + r2 * s3);
    const double mx = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x) + pr_x;
    const double my = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y + pr_y;
    u[i] = fx * mx + sk * my + cx;
    v[i] = fy * my + cy;
    const double dnum = a0 + r2 * (2 * a1 + r2 * (3 * a2 + 4 * a3 * r2));
    const double dden = b0 + r2 * (2 * b1 + 3 * b2 * r2);
    const double drad = Rational ? (dnum * den - num * dden) / (den * den) : dnum;
    const double dpx = s0 + 2 * s1 * r2, dpy = s2 + 2 * s3 * r2;
    const double d00 = radial + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x + 2 * x * dpx;
    const double d01 = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y + 2 * y * dpx;
    const double d10 = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y + 2 * x * dpy;
    const double d11 = radial + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x + 2 * y * dpy;
    // Jm = Jd Jn, Jn = [1/Z, 0, -X/Z^2; 0, 1/Z, -Y/Z^2]; then Kp Jm, Kp = [fx, skew; 0, fy]
    const double iz = 1 / PZ, ex = -PX / (PZ * PZ), ey = -PY / (PZ * PZ);
    const double m00 = d00 * iz, m01 = d01 * iz, m02 = d00 * ex + d01 * ey;
    const double m10 = d10 * iz, m11 = d11 * iz, m12 = d10 * ex + d11 * ey;
    j0[i] = fx * m00 + sk * m10;
    j1[i] = fx * m01 + sk * m11;
    j2[i] = fx * m02 + sk * m12;
    j3[i] = fy * m10;
    j4[i] = fy * m11;
    j5[i] = fy * m12;
  }
  for (int i = 0; i < m; ++i) {
    const bool in = inb[i] != 0;
    if (ok) ok[i] = in;
    px[2 * i] = in ? u[i] : kNaN;
    px[2 * i + 1] = in ? v[i] : kNaN;
    if (!J) continue;
    double* Ji = J + 6 * i;  // row-major 2x3
    Ji[0] = in ? j0[i] : kNaN;
    Ji[1] = in ? j1[i] : kNaN;
    Ji[2] = in ? j2[i] : kNaN;
    Ji[3] = in ? j3[i] : kNaN;
    Ji[4] = in ? j4[i] : kNaN;
    Ji[5] = in ? j5[i] : kNaN;
  }
}

using RadTanFn = void (*)(const RadTan&, const double*, int, double*, double*, unsigned char*);

template <bool Rational>
struct RadTanKernel {
  static SOSPNP_INLINE void run(const RadTan& C, const double* Xc, int m, double* px, double* J,
                                unsigned char* ok) {
    radtan_impl<Rational>(C, Xc, m, px, J, ok);
  }
};

template <bool Rational>
RadTanFn radtan_pick() {
  return pick_copy<RadTanKernel<Rational>, const RadTan&, const double*, int, double*, double*,
                   unsigned char*>();
}

// n points in chunks of kChunk.
void radtan_many(const RadTan& C, bool rational, const double* Xc, Eigen::Index n, double* px, double* J,
                 unsigned char* ok) {
  const RadTanFn f = rational ? radtan_pick<true>() : radtan_pick<false>();
  for (Eigen::Index i0 = 0; i0 < n; i0 += kChunk) {
    const int m = static_cast<int>(std::min<Eigen::Index>(kChunk, n - i0));
    f(C, Xc + 3 * i0, m, px + 2 * i0, J ? J + 6 * i0 : nullptr, ok ? ok + i0 : nullptr);
  }
}

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC pop_options
#elif defined(__clang__)
#pragma clang fp contract(on)
#endif

// ---- the robust path of radial-only models ----------------------------------------------------

// r_d(r) = r num(r^2) / den(r^2) and its derivative.
double radial_rd(const Dist& D, double r, double* deriv) {
  const double t = r * r;
  const double num = 1.0 + t * (D.a[0] + t * (D.a[1] + t * (D.a[2] + t * D.a[3])));
  const double dnum = D.a[0] + t * (2 * D.a[1] + t * (3 * D.a[2] + 4 * D.a[3] * t));
  const double den = 1.0 + t * (D.b[0] + t * (D.b[1] + t * D.b[2]));
  const double dden = D.b[0] + t * (2 * D.b[1] + 3 * D.b[2] * t);
  if (deriv) *deriv = ((num + 2 * t * dnum) * den - 2 * t * num * dden) / (den * den);
  return r * num / den;
}

// The camera's branch of a radial-only model: r in [0, r_fold), where r_d increases from 0 with
// den > 0; r_fold is the first zero of d r_d / d r or of den, at most pi (fisheye models) or kRmax.
struct Fold {
  double r = 0, rd = 0;  // r_fold and r_d(r_fold)
};

inline bool on_branch(const Dist& D, double r) {
  const double t = r * r;
  const double num = 1.0 + t * (D.a[0] + t * (D.a[1] + t * (D.a[2] + t * D.a[3])));
  const double dnum = D.a[0] + t * (2 * D.a[1] + t * (3 * D.a[2] + 4 * D.a[3] * t));
  const double den = 1.0 + t * (D.b[0] + t * (D.b[1] + t * D.b[2]));
  const double dden = D.b[0] + t * (2 * D.b[1] + 3 * D.b[2] * t);
  return den > 0 && (num + 2 * t * dnum) * den - 2 * t * num * dden > 0;
}

// A scan of kFoldGrid radii (geometric from 1e-3 to the cap: steps of 3.2% up to kRmax, 1.6% for
// fisheye models), then bisection of the first step that leaves the branch.
constexpr int kFoldGrid = 512;

Fold compute_fold(const Dist& D) {
  const double cap = D.wrap ? kPi : kRmax, r0 = 1e-3;
  const double ratio = std::pow(cap / r0, 1.0 / (kFoldGrid - 1));
  double lo = 0.0, hi = cap, r = r0;
  bool found = false;
  for (int k = 0; k < kFoldGrid; ++k, r *= ratio) {
    const double rk = k == kFoldGrid - 1 ? cap : r;
    if (!on_branch(D, rk)) {
      hi = rk;
      found = true;
      break;
    }
    lo = rk;
  }
  if (found)
    for (int it = 0; it < 200 && hi - lo > 4e-16 * hi; ++it) {
      const double mid = 0.5 * (lo + hi);
      (on_branch(D, mid) ? lo : hi) = mid;
    }
  Fold f;
  f.r = found ? lo : cap;
  f.rd = radial_rd(D, f.r, nullptr);
  return f;
}

// The fold of D's radial coefficients, from a small per-thread cache (the scan costs ~2-4 us).
Fold fold_of(const Dist& D) {
  constexpr int kEntries = 8;
  struct Entry {
    double key[8];
    Fold fold;
  };
  thread_local Entry cache[kEntries];
  thread_local int used = 0, next = 0;
  const double key[8] = {D.a[0], D.a[1], D.a[2], D.a[3], D.b[0], D.b[1], D.b[2], D.wrap ? 1.0 : 0.0};
  for (int j = 0; j < used; ++j)
    if (std::equal(key, key + 8, cache[j].key)) return cache[j].fold;
  Entry& e = cache[next];
  std::copy(key, key + 8, e.key);
  e.fold = compute_fold(D);
  next = (next + 1) % kEntries;
  used = std::min(used + 1, kEntries);
  return e.fold;
}

// The undistorted radius r in [0, r_fold) with r_d(r) = rd by safeguarded Newton; NaN if rd is
// beyond the fold (no inverse on the camera's branch) or it does not converge.
double radial_robust(const Dist& D, const Fold& fold, double rd) {
  if (rd == 0) return 0.0;
  if (!(rd < fold.rd)) return kNaN;
  double lo = 0.0, hi = fold.r, r = std::min(rd, 0.5 * hi);
  const double tol = kTol * std::max(1.0, rd);
  for (int it = 0; it < 200; ++it) {
    double d;
    const double f = radial_rd(D, r, &d) - rd;
    if (std::abs(f) <= tol) return r;
    (f > 0 ? hi : lo) = r;
    double next = r - f / d;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    if (next == r) break;
    r = next;
  }
  return std::abs(radial_rd(D, r, nullptr) - rd) <= 1e-10 * std::max(1.0, rd) ? r : kNaN;
}

}  // namespace

// -- COLMAP's FOV, (SIMPLE_)DIVISION, EUCM and RAD_TAN_THIN_PRISM_FISHEYE (src/colmap/sensor/
// models.h), scalar and self-contained: each model maps the point of its own undistorted
// coordinates (FOV, division, EUCM: the pinhole point (X/Z, Y/Z); rad_tan: the equidistant point
// (X, Y) theta / |(X, Y)|) to normalised image coordinates, and back.
namespace {

bool is_extended(CameraModel m) {
  return m == CameraModel::kFov || m == CameraModel::kDivision || m == CameraModel::kEucm ||
         m == CameraModel::kRadTanThinPrismFisheye;
}

// COLMAP's FOVCameraModel::Distortion / Undistortion (the same branches and series).
double fov_factor(double omega, double r2, bool undistort) {
  const double eps = 1e-4, omega2 = omega * omega;
  if (omega2 < eps) return (omega2 * r2) / 3.0 - omega2 / 12.0 + 1.0;
  const double th = std::tan(omega / 2.0);
  if (r2 < eps) {
    if (undistort) return (omega * (omega * omega * r2 + 3.0)) / (6.0 * th);
    return (-2.0 * th * (4.0 * r2 * th * th - 3.0)) / (3.0 * omega);
  }
  const double r = std::sqrt(r2);
  if (undistort) return std::tan(r * omega) / (r * 2.0 * th);
  return std::atan(r * 2.0 * th) / (r * omega);
}

// The model's map of its undistorted coordinates e to normalised image coordinates; NaN where
// the model has no image (EUCM's denominator <= 0).
Eigen::Vector2d ext_distort(const Camera& c, const Eigen::Vector2d& e) {
  const std::vector<double>& d = c.dist;
  const double x = e[0], y = e[1], r2 = x * x + y * y;
  switch (c.model) {
    case CameraModel::kFov: return e * fov_factor(d[0], r2, false);
    case CameraModel::kDivision: {  // x_d = 2 x / (1 + sqrt(1 - 4 k r2)) (ImgFromCam at w = 1)
      const double disc2 = 1.0 - 4.0 * d[0] * r2;
      if (!(disc2 >= 0)) return Eigen::Vector2d::Constant(kNaN);
      return e * (2.0 / (1.0 + std::sqrt(disc2)));
    }
    case CameraModel::kEucm: {
      const double den = d[0] * std::sqrt(d[1] * r2 + 1.0) + (1.0 - d[0]);
      if (!(den > 0)) return Eigen::Vector2d::Constant(kNaN);
      return e / den;
    }
    default: {  // rad_tan: radial in theta^2 (6 terms), tangential p0, p1, thin prism s0..s3
      double rad = 1.0, pw = 1.0;
      for (int i = 0; i < 6; ++i) {
        pw *= r2;
        rad += d[i] * pw;
      }
      const double u = rad * x, v = rad * y, q2 = u * u + v * v, q4 = q2 * q2;
      const double p0 = d[6], p1 = d[7];
      return Eigen::Vector2d(u + 2 * p1 * u * v + p0 * (q2 + 2 * u * u) + d[8] * q2 + d[9] * q4,
                             v + 2 * p0 * u * v + p1 * (q2 + 2 * v * v) + d[10] * q2 + d[11] * q4);
    }
  }
}

// Its inverse; ok false where there is none (COLMAP's CamFromImg returning false, or the
// Newton inversion of rad_tan not converging).
Eigen::Vector2d ext_undistort(const Camera& c, const Eigen::Vector2d& m, bool* ok) {
  const std::vector<double>& d = c.dist;
  const double r2 = m.squaredNorm();
  *ok = true;
  switch (c.model) {
    case CameraModel::kFov: {
      if (!(std::sqrt(r2) * std::abs(d[0]) < 0.5 * kPi)) break;  // beyond 90 degrees
      return m * fov_factor(d[0], r2, true);
    }
    case CameraModel::kDivision: {
      const double den = 1.0 + d[0] * r2;
      if (!(den > 0)) break;  // a ray at or beyond 90 degrees: no pinhole point
      return m / den;
    }
    case CameraModel::kEucm: {
      const double a = d[0], b = d[1], g = 1.0 - a;
      const double rad = 1.0 - (a - g) * b * r2;
      if (!(rad >= 0)) break;
      const double hden = a * std::sqrt(rad) + g;
      if (!(hden >= std::numeric_limits<double>::epsilon())) break;
      const double h = (1.0 - a * a * b * r2) / hden;
      if (!(h >= std::numeric_limits<double>::epsilon())) break;
      return m / h;
    }
    default: {  // rad_tan: damped Newton on the 2-D map (central-difference Jacobian)
      Eigen::Vector2d e = m, r = ext_distort(c, e) - m;
      double rn = r.norm();
      const double tol = 1e-15 * std::max(1.0, m.norm());
      for (int it = 0; it < 100 && rn > tol; ++it) {
        Eigen::Matrix2d J;
        for (int k = 0; k < 2; ++k) {
          Eigen::Vector2d h = Eigen::Vector2d::Zero();
          h[k] = 1e-7 * std::max(1.0, std::abs(e[k]));
          J.col(k) = (ext_distort(c, e + h) - ext_distort(c, e - h)) / (2 * h[k]);
        }
        const Eigen::Vector2d step = J.fullPivLu().solve(r);
        if (!step.allFinite()) break;
        double alpha = 1.0;
        bool improved = false;
        for (int ls = 0; ls < 30 && !improved; ++ls, alpha *= 0.5) {
          const Eigen::Vector2d et = e - alpha * step, rt = ext_distort(c, et) - m;
          if (rt.norm() < rn) {
            e = et;
            r = rt;
            rn = rt.norm();
            improved = true;
          }
        }
        if (!improved) break;
      }
      *ok = rn <= 1e-10 * std::max(1.0, m.norm()) && e.norm() < kPi;
      return e;
    }
  }
  *ok = false;
  return Eigen::Vector2d::Constant(kNaN);
}

// Pixel -> unit bearing of an extended model (NaN where there is none).
Eigen::Vector3d ext_bearing(const Camera& c, double u, double v) {
  const double y = (v - c.cy) / c.fy, x = (u - c.cx - c.skew * y) / c.fx;
  bool ok = false;
  const Eigen::Vector2d e = ext_undistort(c, Eigen::Vector2d(x, y), &ok);
  if (!ok) return Eigen::Vector3d::Constant(kNaN);
  if (c.model == CameraModel::kRadTanThinPrismFisheye) {  // equidistant point -> bearing
    const double th = e.norm();
    if (th < 1e-300) return Eigen::Vector3d(0, 0, 1);
    const double s = std::sin(th) / th;
    return Eigen::Vector3d(s * e[0], s * e[1], std::cos(th));
  }
  return Eigen::Vector3d(e[0], e[1], 1.0).normalized();
}

// Camera point -> normalised image point of an extended model (NaN where none).
Eigen::Vector2d ext_image(const Camera& c, const Eigen::Vector3d& P) {
  const double X = P[0], Y = P[1], Z = P[2];
  if (c.model == CameraModel::kRadTanThinPrismFisheye) {
    const double rho = std::hypot(X, Y);
    if (rho <= 1e-12 * std::abs(Z)) {
      if (!(Z > 0)) return Eigen::Vector2d::Constant(kNaN);
      return ext_distort(c, Eigen::Vector2d(X / Z, Y / Z));
    }
    const double g = std::atan2(rho, Z) / rho;
    return ext_distort(c, Eigen::Vector2d(g * X, g * Y));
  }
  if (c.model == CameraModel::kDivision) {  // COLMAP's ImgFromCam: any Z with w + disc > 0
    const double rho2 = X * X + Y * Y, disc2 = Z * Z - 4.0 * rho2 * c.dist[0];
    if (!(disc2 >= 0)) return Eigen::Vector2d::Constant(kNaN);
    const double den = Z + std::sqrt(disc2);
    if (!(den > 0)) return Eigen::Vector2d::Constant(kNaN);
    return Eigen::Vector2d(X, Y) * (2.0 / den);
  }
  if (c.model == CameraModel::kEucm) {  // any direction with a positive denominator
    const double a = c.dist[0], rho = std::sqrt(c.dist[1] * (X * X + Y * Y) + Z * Z);
    const double den = a * rho + (1.0 - a) * Z;
    if (!(den > 0)) return Eigen::Vector2d::Constant(kNaN);
    return Eigen::Vector2d(X / den, Y / den);
  }
  if (!(Z > 0)) return Eigen::Vector2d::Constant(kNaN);  // FOV: a pinhole-type model
  return ext_distort(c, Eigen::Vector2d(X / Z, Y / Z));
}

// Pixel of an extended model with its 2x3 Jacobian by central differences (relative step
// 1e-6: the Jacobian to ~1e-10, enough for the LM steps that use it).
Eigen::Vector2d ext_project(const Camera& c, const Eigen::Vector3d& P, Eigen::Matrix<double, 2, 3>* J) {
  const auto pix = [&c](const Eigen::Vector3d& Q) {
    const Eigen::Vector2d m = ext_image(c, Q);
    return Eigen::Vector2d(c.fx * m[0] + c.skew * m[1] + c.cx, c.fy * m[1] + c.cy);
  };
  const Eigen::Vector2d out = pix(P);
  if (J) {
    const double h = 1e-6 * std::max(P.norm(), 1e-300);
    for (int k = 0; k < 3; ++k) {
      Eigen::Vector3d dp = Eigen::Vector3d::Zero();
      dp[k] = h;
      J->col(k) = (pix(P + dp) - pix(P - dp)) / (2 * h);
    }
    if (!out.allFinite()) J->setConstant(kNaN);
  }
  return out;
}

// The valid domain of an extended model: in front (z > 0, as the fisheye models: the front
// hemisphere) where the model has an image.
bool ext_in_domain(const Camera& c, const Eigen::Vector3d& P) {
  return P.allFinite() && P[2] > 0 && ext_image(c, P).allFinite();
}

// Every model with its name: Camera::make's argument, model_name's result.
constexpr std::pair<CameraModel, const char*> kModelNames[] = {
    {CameraModel::kPinhole, "pinhole"}, {CameraModel::kOpenCV, "opencv"},
    {CameraModel::kFisheye, "fisheye"}, {CameraModel::kThinPrismFisheye, "thin_prism_fisheye"},
    {CameraModel::kFov, "fov"},         {CameraModel::kDivision, "division"},
    {CameraModel::kEucm, "eucm"},       {CameraModel::kRadTanThinPrismFisheye, "rad_tan_thin_prism_fisheye"},
    {CameraModel::kBearing, "bearing"},
};

}  // namespace

Camera Camera::make(const std::string& model, double fx, double fy, double cx, double cy, double skew,
                    const std::vector<double>& dist) {
  Camera c;
  const auto* named = std::find_if(std::begin(kModelNames), std::end(kModelNames),
                                   [&](const auto& e) { return model == e.second; });
  if (named == std::end(kModelNames))
    throw InvalidInput("camera: unknown model '" + model +
                       "' (expected 'pinhole', 'opencv', 'fisheye', 'thin_prism_fisheye', 'fov', "
                       "'division', 'eucm', 'rad_tan_thin_prism_fisheye' or 'bearing')");
  if (named->first == CameraModel::kBearing) return bearing();
  c.model = named->first;
  c.fx = fx;
  c.fy = fy;
  c.cx = cx;
  c.cy = cy;
  c.skew = skew;
  c.dist = dist;
  if (c.model == CameraModel::kOpenCV && c.dist.empty()) c.dist.assign(4, 0.0);
  c.validate();
  return c;
}

Camera Camera::bearing() {
  Camera c;
  c.model = CameraModel::kBearing;
  return c;
}

void check_camera_matrix(const Eigen::Matrix3d& K, const std::string& name) {
  if (!K.allFinite()) throw InvalidInput(name + ": contains NaN or infinite values");
  if (K(1, 0) != 0 || K(2, 0) != 0 || K(2, 1) != 0)
    throw InvalidInput(
        name +
        ": expected an upper-triangular camera matrix [[fx, skew, cx], [0, fy, cy], [0, 0, 1]], "
        "got K[1,0] = " +
        std::to_string(K(1, 0)) + ", K[2,0] = " + std::to_string(K(2, 0)) +
        ", K[2,1] = " + std::to_string(K(2, 1)) + " (is it transposed?)");
  if (!(K(2, 2) != 0))
    throw InvalidInput(name + ": K[2,2] must be non-zero (last row (0, 0, 1) up to scale)");
  if (!(K(0, 0) / K(2, 2) > 0) || !(K(1, 1) / K(2, 2) > 0))
    throw InvalidInput(name + ": focal lengths K[0,0] / K[2,2] and K[1,1] / K[2,2] must be positive, got " +
                       std::to_string(K(0, 0) / K(2, 2)) + " and " + std::to_string(K(1, 1) / K(2, 2)));
  if (std::abs(K.determinant()) < 1e-12 * std::pow(K.norm(), 3))
    throw InvalidInput(name + ": camera matrix is singular (det K < 1e-12 |K|^3)");
}

Camera Camera::from_K(const Eigen::Matrix3d& K, const std::vector<double>& dist) {
  check_camera_matrix(K);
  const Eigen::Matrix3d Kn = K / K(2, 2);
  return make(dist.empty() ? "pinhole" : "opencv", Kn(0, 0), Kn(1, 1), Kn(0, 2), Kn(1, 2), Kn(0, 1), dist);
}

Camera Camera::from_colmap(const std::string& model, int width, int height, const std::vector<double>& p) {
  if (width <= 0 || height <= 0)
    throw InvalidInput("camera: COLMAP width and height must be positive, got " + std::to_string(width) +
                       " x " + std::to_string(height));
  struct Spec {
    const char* name;
    size_t n;
    bool single_focal;  // f, cx, cy, ... (else fx, fy, cx, cy, ...)
    const char* target;
  };
  static const Spec specs[] = {
      {"SIMPLE_PINHOLE", 3, true, "pinhole"},
      {"PINHOLE", 4, false, "pinhole"},
      {"SIMPLE_RADIAL", 4, true, "opencv"},
      {"RADIAL", 5, true, "opencv"},
      {"OPENCV", 8, false, "opencv"},
      {"FULL_OPENCV", 12, false, "opencv"},
      {"SIMPLE_FISHEYE", 3, true, "fisheye"},
      {"FISHEYE", 4, false, "fisheye"},
      {"OPENCV_FISHEYE", 8, false, "fisheye"},
      {"SIMPLE_RADIAL_FISHEYE", 4, true, "fisheye"},
      {"RADIAL_FISHEYE", 5, true, "fisheye"},
      {"THIN_PRISM_FISHEYE", 12, false, "thin_prism_fisheye"},
      {"FOV", 5, false, "fov"},
      {"SIMPLE_DIVISION", 4, true, "division"},
      {"DIVISION", 5, false, "division"},
      {"EUCM", 6, false, "eucm"},
      {"RAD_TAN_THIN_PRISM_FISHEYE", 16, false, "rad_tan_thin_prism_fisheye"},
  };
  const Spec* spec = nullptr;
  for (const Spec& s : specs)
    if (model == s.name) spec = &s;
  if (!spec)
    throw InvalidInput(
        "camera: COLMAP model '" + model +
        "' is not supported (supported: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, "
        "FULL_OPENCV, SIMPLE_FISHEYE, FISHEYE, OPENCV_FISHEYE, SIMPLE_RADIAL_FISHEYE, "
        "RADIAL_FISHEYE, THIN_PRISM_FISHEYE, FOV, SIMPLE_DIVISION, DIVISION, EUCM, "
        "RAD_TAN_THIN_PRISM_FISHEYE)");
  if (p.size() != spec->n)
    throw InvalidInput("camera: COLMAP " + model + " takes " + std::to_string(spec->n) + " params, got " +
                       std::to_string(p.size()));
  const size_t e = spec->single_focal ? 3 : 4;  // first extra parameter
  const double fx = p[0], fy = spec->single_focal ? p[0] : p[1], cx = p[e - 2], cy = p[e - 1];
  std::vector<double> extra(p.begin() + e, p.end());
  std::vector<double> dist;
  const std::string target = spec->target;
  if (target == "opencv") {
    dist = extra;
    if (dist.size() < 4) dist.resize(4, 0.0);  // SIMPLE_RADIAL (k), RADIAL (k1, k2)
  } else if (target == "fisheye") {
    dist = extra;
    dist.resize(4, 0.0);
  } else {
    dist = extra;
  }
  return make(target, fx, fy, cx, cy, 0.0, dist);
}

void Camera::validate() const {
  if (model == CameraModel::kBearing) return;
  for (double v : {fx, fy, cx, cy, skew})
    if (!std::isfinite(v)) throw InvalidInput("camera: intrinsics must be finite");
  if (!(fx != 0.0) || !(fy != 0.0)) throw InvalidInput("camera: fx and fy must be non-zero");
  for (double d : dist)
    if (!std::isfinite(d)) throw InvalidInput("camera: dist contains NaN or infinite values");
  const size_t nd = dist.size();
  if (model == CameraModel::kPinhole && nd != 0)
    throw InvalidInput("camera: the 'pinhole' model takes no distortion (use 'opencv')");
  if (model == CameraModel::kOpenCV && nd != 4 && nd != 5 && nd != 8 && nd != 12 && nd != 14)
    throw InvalidInput("camera: 'opencv' needs 4, 5, 8, 12 or 14 distortion coefficients, got " +
                       std::to_string(nd));
  if (model == CameraModel::kFisheye && nd != 4)
    throw InvalidInput("camera: 'fisheye' needs 4 coefficients k1..k4, got " + std::to_string(nd));
  if (model == CameraModel::kThinPrismFisheye && nd != 8)
    throw InvalidInput(
        "camera: 'thin_prism_fisheye' needs 8 coefficients k1, k2, p1, p2, k3, k4, sx1, sy1, got " +
        std::to_string(nd));
  if ((model == CameraModel::kFov || model == CameraModel::kDivision) && nd != 1)
    throw InvalidInput("camera: '" + model_name() + "' needs 1 coefficient (" +
                       (model == CameraModel::kFov ? "omega" : "k") + "), got " + std::to_string(nd));
  if (model == CameraModel::kEucm) {
    if (nd != 2)
      throw InvalidInput("camera: 'eucm' needs 2 coefficients alpha, beta, got " + std::to_string(nd));
    if (!(dist[0] >= 0 && dist[0] <= 1) || !(dist[1] > 0))
      throw InvalidInput("camera: 'eucm' needs alpha in [0, 1] and beta > 0 (COLMAP's valid range)");
  }
  if (model == CameraModel::kRadTanThinPrismFisheye && nd != 12)
    throw InvalidInput(
        "camera: 'rad_tan_thin_prism_fisheye' needs 12 coefficients k0..k5, p0, p1, s0..s3, got " +
        std::to_string(nd));
  if (model == CameraModel::kOpenCV && nd == 14) {
    const double half = 0.5 * kPi;
    if (!(std::abs(dist[12]) < half && std::abs(dist[13]) < half))
      throw InvalidInput(
          "camera: the tilt angles tauX, tauY (dist[12:14], radians) must be in (-pi/2, pi/2)");
  }
}

std::string Camera::model_name() const {
  for (const auto& e : kModelNames)
    if (e.first == model) return e.second;
  return "unknown";
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d K;
  K << fx, skew, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

namespace {

// Camera::distort with the model's coefficients D already made (pinhole: D is the identity).
SOSPNP_INLINE Eigen::Vector2d distort_with(const Dist& D, const Eigen::Vector2d& xn, Eigen::Matrix2d* J) {
  Eigen::Matrix2d Jd;
  const Eigen::Vector2d xd = apply(D, xn[0], xn[1], J ? &Jd : nullptr);
  if (!D.tilt) {
    if (J) *J = Jd;
    return xd;
  }
  Eigen::Matrix2d Jt;
  const Eigen::Vector2d out = apply_tilt(D.H, xd, J ? &Jt : nullptr);
  if (J) *J = Jt * Jd;
  return out;
}

}  // namespace

Eigen::Vector2d Camera::distort(const Eigen::Vector2d& xn, Eigen::Matrix2d* J) const {
  if (model == CameraModel::kPinhole || model == CameraModel::kBearing) {
    if (J) J->setIdentity();
    return xn;
  }
  if (is_extended(model)) {
    if (J) {
      for (int k = 0; k < 2; ++k) {
        Eigen::Vector2d h = Eigen::Vector2d::Zero();
        h[k] = 1e-7 * std::max(1.0, std::abs(xn[k]));
        J->col(k) = (ext_distort(*this, xn + h) - ext_distort(*this, xn - h)) / (2 * h[k]);
      }
    }
    return ext_distort(*this, xn);
  }
  return distort_with(dist_of(*this), xn, J);
}

Eigen::Vector2d Camera::undistort(const Eigen::Vector2d& xd, bool* ok) const {
  if (model == CameraModel::kPinhole || model == CameraModel::kBearing) {
    if (ok) *ok = true;
    return xd;
  }
  if (is_extended(model)) {
    bool good = false;
    const Eigen::Vector2d e = ext_undistort(*this, xd, &good);
    if (ok) *ok = good;
    return e;
  }
  const Dist D = dist_of(*this);
  Eigen::Vector2d p = xd;
  if (D.tilt) {
    const Eigen::Vector3d h = D.Hinv * Eigen::Vector3d(xd[0], xd[1], 1.0);
    if (!(h[2] != 0)) {
      if (ok) *ok = false;
      return Eigen::Vector2d::Constant(kNaN);
    }
    p = h.head<2>() / h[2];
  }
  if (D.radial_only) {
    const double rd = p.norm(), r = radial_robust(D, fold_of(D), rd);
    if (ok) *ok = !std::isnan(r);
    return rd > 0 ? Eigen::Vector2d(p * (r / rd)) : p;
  }
  return undistort_core(D, p, ok);
}

Eigen::Vector3d Camera::pixel_to_bearing(const Eigen::Vector2d& px) const {
  Eigen::Vector3d b;
  pixels_to_bearings(px.data(), 1, b.data());
  return b;
}

namespace {

// The robust path of one point (u, v) (pixels) that failed the fast check.
Eigen::Vector3d robust_bearing(const Dist& D, const Fold& fold, const Frame& F, double u, double v) {
  const Eigen::Vector3d nan = Eigen::Vector3d::Constant(kNaN);
  double y = (v - F.cy) * F.ify, x = (u - F.cx - F.skew * y) * F.ifx;
  if (F.tilt) {
    const double* G = F.G;
    const double w = G[6] * x + G[7] * y + G[8];
    if (!(w != 0)) return nan;
    const double iw = 1.0 / w, xt = (G[0] * x + G[1] * y + G[2]) * iw;
    y = (G[3] * x + G[4] * y + G[5]) * iw;
    x = xt;
  }
  Eigen::Vector2d xu;
  if (D.radial_only) {
    const double rd = std::sqrt(x * x + y * y), r = radial_robust(D, fold, rd);
    if (std::isnan(r)) return nan;
    const double c = rd > 0 ? r / rd : 1.0;
    xu << c * x, c * y;
  } else {
    bool ok = false;
    xu = undistort_core(D, Eigen::Vector2d(x, y), &ok);
    if (!ok || !(xu.squaredNorm() < D.tmax)) return nan;
  }
  return bearing_of(D, xu[0], xu[1]);
}

}  // namespace

void Camera::pixels_to_bearings(const double* px, Eigen::Index n, double* out) const {
  if (is_extended(model)) {  // scalar closed forms (FOV, division, EUCM) or Newton (rad_tan)
    for (Eigen::Index i = 0; i < n; ++i)
      Eigen::Map<Eigen::Vector3d>(out + 3 * i) = ext_bearing(*this, px[2 * i], px[2 * i + 1]);
    return;
  }
  if (model == CameraModel::kPinhole) {
    // normalize(K^-1 [u, v, 1]) with Eigen's FullPivLU inverse of K(): bit for bit what the K path
    // (sospnp::pixels_to_bearings, which is from_K(K).to_bearings) has always computed.
    const Eigen::Matrix3d Kinv = Eigen::FullPivLU<Eigen::Matrix3d>(K()).inverse();
    return pinhole(Kinv.data(), px, n, out);
  }
  Dist D = dist_of(*this);
  Fold fold;
  if (D.radial_only) {
    fold = fold_of(D);
    D.tmax = fold.r * fold.r;
    D.rd_fold = fold.rd;
  } else {
    D.tmax = D.wrap ? kPi * kPi : kRmax * kRmax;
  }
  Frame F;
  F.ifx = 1.0 / fx;
  F.ify = 1.0 / fy;
  F.cx = cx;
  F.cy = cy;
  F.skew = skew;
  F.tilt = D.tilt;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) F.G[3 * r + c] = D.Hinv(r, c);
  const ChunkFn fn = chunk_fn(D);
  alignas(64) double okf[kChunk];
  for (Eigen::Index i0 = 0; i0 < n; i0 += kChunk) {
    const int m = static_cast<int>(std::min<Eigen::Index>(kChunk, n - i0));
    const double* p = px + 2 * i0;
    double* o = out + 3 * i0;
    fn(D, F, p, m, o, okf);
    for (int i = 0; i < m; ++i) {
      if (okf[i] != 0) continue;
      Eigen::Map<Eigen::Vector3d>(o + 3 * i) = robust_bearing(D, fold, F, p[2 * i], p[2 * i + 1]);
    }
  }
}

Eigen::Matrix3Xd Camera::to_bearings(const Eigen::Ref<const Eigen::MatrixXd>& obs) const {
  Eigen::Matrix3Xd b(3, obs.cols());
  to_bearings(obs, b.data());
  return b;
}

void Camera::to_bearings(const Eigen::Ref<const Eigen::MatrixXd>& obs, double* out) const {
  const Eigen::Index n = obs.cols();
  Eigen::Map<Eigen::Matrix3Xd> b(out, 3, n);
  if (is_bearing()) {
    if (obs.rows() != 3) throw InvalidInput("points2d: the bearing camera takes (n, 3) bearings");
    for (Eigen::Index i = 0; i < n; ++i) {
      const double nn = obs.col(i).norm();
      if (!(nn > 0) || !std::isfinite(nn))
        throw InvalidInput("points2d: zero or non-finite bearing " + std::to_string(i));
      b.col(i) = obs.col(i) / nn;
    }
    return;
  }
  if (obs.rows() != 2) throw InvalidInput("points2d: expected (n, 2) pixels");
  if (!obs.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
  if (obs.outerStride() == 2 && obs.innerStride() == 1) {
    pixels_to_bearings(obs.data(), n, out);
  } else {
    const Eigen::Matrix2Xd dense = obs;
    pixels_to_bearings(dense.data(), n, out);
  }
}

namespace {

// Camera::project with the model's coefficients D made once (project_many reuses them).
SOSPNP_INLINE Eigen::Vector2d project_with(const Camera& c, const Dist& D, const Eigen::Vector3d& P,
                                           Eigen::Matrix<double, 2, 3>* J) {
  const CameraModel model = c.model;
  const double X = P[0], Y = P[1], Z = P[2];
  Eigen::Vector2d m;               // distorted normalised point
  Eigen::Matrix<double, 2, 3> Jm;  // d m / d P
  if (model == CameraModel::kFisheye) {
    const double rho = std::hypot(X, Y);
    if (rho <= 1e-12 * std::abs(Z)) {
      if (!(Z > 0)) return Eigen::Vector2d::Constant(kNaN);
      m << X / Z, Y / Z;
      Jm << 1 / Z, 0, -X / (Z * Z), 0, 1 / Z, -Y / (Z * Z);
    } else {
      const double th = std::atan2(rho, Z);
      double dthd;
      const double thd = fisheye_theta_d(c.dist, th, &dthd);
      const double g = thd / rho;
      m << g * X, g * Y;
      const double s2 = rho * rho + Z * Z;
      const Eigen::RowVector3d dth(Z * X / (rho * s2), Z * Y / (rho * s2), -rho / s2);
      const Eigen::RowVector3d drho(X / rho, Y / rho, 0.0);
      const Eigen::RowVector3d dg = (dthd * dth) / rho - (thd / (rho * rho)) * drho;
      Jm.row(0) = X * dg;
      Jm.row(1) = Y * dg;
      Jm(0, 0) += g;
      Jm(1, 1) += g;
    }
  } else if (model == CameraModel::kThinPrismFisheye) {
    const double rho = std::hypot(X, Y);
    Eigen::Vector2d e;               // equidistant point (X, Y) theta / rho
    Eigen::Matrix<double, 2, 3> Je;  // d e / d P
    if (rho <= 1e-12 * std::abs(Z)) {
      if (!(Z > 0)) {
        if (J) J->setConstant(kNaN);
        return Eigen::Vector2d::Constant(kNaN);
      }
      e << X / Z, Y / Z;
      Je << 1 / Z, 0, -X / (Z * Z), 0, 1 / Z, -Y / (Z * Z);
    } else {
      const double th = std::atan2(rho, Z);
      const double g = th / rho;
      e << g * X, g * Y;
      const double s2 = rho * rho + Z * Z;
      const Eigen::RowVector3d dth(Z * X / (rho * s2), Z * Y / (rho * s2), -rho / s2);
      const Eigen::RowVector3d drho(X / rho, Y / rho, 0.0);
      const Eigen::RowVector3d dg = dth / rho - (th / (rho * rho)) * drho;
      Je.row(0) = X * dg;
      Je.row(1) = Y * dg;
      Je(0, 0) += g;
      Je(1, 1) += g;
    }
    Eigen::Matrix2d Jd;
    m = distort_with(D, e, J ? &Jd : nullptr);
    if (J) Jm = Jd * Je;
  } else {
    if (!(Z > 0)) {
      if (J) J->setConstant(kNaN);
      return Eigen::Vector2d::Constant(kNaN);
    }
    const Eigen::Vector2d xn(X / Z, Y / Z);
    Eigen::Matrix<double, 2, 3> Jn;
    Jn << 1 / Z, 0, -X / (Z * Z), 0, 1 / Z, -Y / (Z * Z);
    Eigen::Matrix2d Jd;
    m = model == CameraModel::kPinhole ? xn : distort_with(D, xn, J ? &Jd : nullptr);
    if (J && model == CameraModel::kPinhole) Jd.setIdentity();
    if (J) Jm = Jd * Jn;
  }
  if (J) {
    Eigen::Matrix2d Kp;
    Kp << c.fx, c.skew, 0, c.fy;
    *J = Kp * Jm;
  }
  return Eigen::Vector2d(c.fx * m[0] + c.skew * m[1] + c.cx, c.fy * m[1] + c.cy);
}

// The valid domain (camera.h, Camera::in_domain) with the fold radius of D (fold2: r_fold^2).
inline bool in_domain_with(const Camera& c, const Eigen::Vector3d& P, double fold2) {
  if (c.model == CameraModel::kBearing) return P.squaredNorm() > 0;
  if (!(P[2] > 0) || !P.allFinite()) return false;
  if (c.model == CameraModel::kPinhole) return true;
  const double rho2 = P[0] * P[0] + P[1] * P[1];
  if (c.model == CameraModel::kOpenCV) return rho2 < fold2 * (P[2] * P[2]);
  const double th = std::atan2(std::sqrt(rho2), P[2]);  // fisheye models: theta on the branch
  return th * th < fold2;
}

// r_fold^2 of the camera's radial branch (infinite for pinhole and bearing cameras).
double fold2_of(const Camera& c, const Dist& D) {
  if (c.model == CameraModel::kPinhole || c.model == CameraModel::kBearing)
    return std::numeric_limits<double>::infinity();
  const Fold f = fold_of(D);
  return f.r * f.r;
}

}  // namespace

bool Camera::in_domain(const Eigen::Vector3d& Xc) const {
  if (model == CameraModel::kBearing || model == CameraModel::kPinhole) return in_domain_with(*this, Xc, 0.0);
  if (is_extended(model)) return ext_in_domain(*this, Xc);
  const Dist D = dist_of(*this);
  return in_domain_with(*this, Xc, fold2_of(*this, D));
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& P, Eigen::Matrix<double, 2, 3>* J) const {
  if (model == CameraModel::kPinhole) return project_with(*this, Dist(), P, J);
  if (is_extended(model)) return ext_project(*this, P, J);
  return project_with(*this, dist_of(*this), P, J);
}

void Camera::project_many(const double* Xc, Eigen::Index n, double* px, double* J, unsigned char* ok) const {
  if (model == CameraModel::kPinhole || model == CameraModel::kOpenCV) {
    const Dist D = model == CameraModel::kPinhole ? Dist() : dist_of(*this);
    if (!D.tilt) {
      const RadTan C{fx,
                     fy,
                     cx,
                     cy,
                     skew,
                     D.a[0],
                     D.a[1],
                     D.a[2],
                     D.a[3],
                     D.b[0],
                     D.b[1],
                     D.b[2],
                     D.p1,
                     D.p2,
                     D.s[0],
                     D.s[1],
                     D.s[2],
                     D.s[3],
                     fold2_of(*this, D)};
      return radtan_many(C, D.b[0] != 0 || D.b[1] != 0 || D.b[2] != 0, Xc, n, px, J, ok);
    }
  }
  if (is_extended(model)) {  // scalar models (no Dist): point by point
    for (Eigen::Index i = 0; i < n; ++i) {
      const Eigen::Vector3d P(Xc[3 * i], Xc[3 * i + 1], Xc[3 * i + 2]);
      const bool in = ext_in_domain(*this, P);
      if (ok) ok[i] = in;
      Eigen::Matrix<double, 2, 3> Ji;
      Eigen::Vector2d p = Eigen::Vector2d::Constant(kNaN);
      Ji.setConstant(kNaN);
      if (in) p = ext_project(*this, P, J ? &Ji : nullptr);
      px[2 * i] = p[0];
      px[2 * i + 1] = p[1];
      if (J)
        for (int r = 0; r < 2; ++r)
          for (int k = 0; k < 3; ++k) J[6 * i + 3 * r + k] = Ji(r, k);
    }
    return;
  }
  const Dist D = model == CameraModel::kPinhole || model == CameraModel::kBearing ? Dist() : dist_of(*this);
  const double fold2 = fold2_of(*this, D);
  for (Eigen::Index i = 0; i < n; ++i) {
    const Eigen::Vector3d P(Xc[3 * i], Xc[3 * i + 1], Xc[3 * i + 2]);
    const bool in = in_domain_with(*this, P, fold2);
    if (ok) ok[i] = in;
    if (!in) {  // outside the domain: NaN pixels (and Jacobian), as project() of a point behind
      px[2 * i] = px[2 * i + 1] = kNaN;
      if (J) std::fill(J + 6 * i, J + 6 * i + 6, kNaN);
      continue;
    }
    Eigen::Matrix<double, 2, 3> Ji;
    const Eigen::Vector2d p = project_with(*this, D, P, J ? &Ji : nullptr);
    px[2 * i] = p[0];
    px[2 * i + 1] = p[1];
    if (J)
      for (int r = 0; r < 2; ++r)
        for (int k = 0; k < 3; ++k) J[6 * i + 3 * r + k] = Ji(r, k);
  }
}

Eigen::MatrixXd Camera::project_all(const Eigen::Ref<const Eigen::Matrix3Xd>& Xc) const {
  if (is_bearing()) {
    Eigen::MatrixXd out(3, Xc.cols());
    for (Eigen::Index i = 0; i < Xc.cols(); ++i) out.col(i) = Xc.col(i).normalized();
    return out;
  }
  Eigen::MatrixXd out(2, Xc.cols());
  for (Eigen::Index i = 0; i < Xc.cols(); ++i) out.col(i) = project(Xc.col(i));
  return out;
}

}  // namespace sospnp
