// Camera models: validation, distortion with Jacobians, inversion (fast blocked Newton with a
// robust damped-Newton fallback), projection. The models and formulas are in camera.h.
#include "sospnp/camera.h"

// sqrt without errno (the inputs are never negative): lets GCC vectorise the point loops.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC optimize("no-math-errno")
#endif

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <limits>

#include "sospnp/errors.h"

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
  if (ok) *ok = rn <= 1e-10 * std::max(1.0, xd.norm()) && J.determinant() > 0;
  return x;
}

// sin(th) / th and cos(th) for th in [0, pi] (to ~2e-16, vectorisable): Taylor series of
// a = th / 4, then two angle doublings.
inline void sinc_cos(double th, double* sinc, double* cos) {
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

constexpr int kBlock = 16;    // points per block of the fast inversion
constexpr int kMaxIter = 12;  // Newton steps before a point goes to the robust fallback
constexpr double kTol = 1e-15;

// Radial-only inversion, a block of m points with squared distorted radii s: the scale c with
// x = c x_d solves h(c) = c num(c^2 s) - den(c^2 s) = 0, from the first-order c0 = den(s) / num(s).
// ok[i]: converged (|x(c) - x_d| <= 1e-15 max(1, r_d)) on the increasing branch with den > 0.
// One Newton pass over the block (branch-free, vectorisable); returns the number of points not
// converged before the pass (converged points keep their c).
inline int radial_pass(const Dist& D, const double* __restrict s, const double* __restrict rd,
                       double* __restrict c, double* __restrict hp_out, double* __restrict den_out,
                       double* __restrict h_out, int m, bool step) {
  const double a0 = D.a[0], a1 = D.a[1], a2 = D.a[2], a3 = D.a[3], b0 = D.b[0], b1 = D.b[1], b2 = D.b[2];
  int open = 0;
  for (int i = 0; i < m; ++i) {
    const double cc = c[i], si = s[i], r2 = cc * cc * si;
    const double num = 1.0 + r2 * (a0 + r2 * (a1 + r2 * (a2 + r2 * a3)));
    const double dnum = a0 + r2 * (2 * a1 + r2 * (3 * a2 + 4 * a3 * r2));
    const double dn = 1.0 + r2 * (b0 + r2 * (b1 + r2 * b2));
    const double dden = b0 + r2 * (2 * b1 + 3 * b2 * r2);
    const double h = cc * num - dn;
    const double hp = num + 2 * r2 * dnum - 2 * cc * si * dden;
    const double lim = kTol * std::abs(dn) * std::max(1.0, rd[i]);
    const bool conv = std::abs(h) * rd[i] <= lim;
    const double next = cc - h / hp;
    c[i] = (step & !conv) ? next : cc;
    hp_out[i] = hp;
    den_out[i] = dn;
    h_out[i] = h;
    open += conv ? 0 : 1;
  }
  return open;
}

inline void radial_block(const Dist& D, const double* s, int m, double* c, bool* ok) {
  const double a0 = D.a[0], a1 = D.a[1], a2 = D.a[2], a3 = D.a[3], b0 = D.b[0], b1 = D.b[1], b2 = D.b[2];
  double rd[kBlock], h[kBlock], hp[kBlock], den[kBlock];
  for (int i = 0; i < m; ++i) {
    const double r2 = s[i];
    const double num = 1.0 + r2 * (a0 + r2 * (a1 + r2 * (a2 + r2 * a3)));
    const double dn = 1.0 + r2 * (b0 + r2 * (b1 + r2 * b2));
    c[i] = dn / num;
    rd[i] = std::sqrt(s[i]);
  }
  for (int it = 0; it < kMaxIter; ++it)
    if (radial_pass(D, s, rd, c, hp, den, h, m, true) == 0) break;
  radial_pass(D, s, rd, c, hp, den, h, m, false);
  for (int i = 0; i < m; ++i)
    ok[i] = std::abs(h[i]) * rd[i] <= kTol * std::abs(den[i]) * std::max(1.0, rd[i]) && den[i] > 0 &&
            hp[i] > 0 && c[i] > 0;
}

// One Newton pass of the general 2-D inversion over a block (branch-free, vectorisable):
// apply(x) = xd with the 2x2 Jacobian by Cramer's rule. Returns the points not converged before it.
inline int general_pass(const Dist& D, const double* __restrict xd, const double* __restrict yd,
                        const double* __restrict tol2, double* __restrict x, double* __restrict y,
                        double* __restrict e2, double* __restrict det, int m, bool step) {
  const double a0 = D.a[0], a1 = D.a[1], a2 = D.a[2], a3 = D.a[3], b0 = D.b[0], b1 = D.b[1], b2 = D.b[2];
  const double p1 = D.p1, p2 = D.p2, s0 = D.s[0], s1 = D.s[1], s2 = D.s[2], s3 = D.s[3];
  int open = 0;
  for (int i = 0; i < m; ++i) {
    const double u = x[i], v = y[i], r2 = u * u + v * v;
    const double num = 1.0 + r2 * (a0 + r2 * (a1 + r2 * (a2 + r2 * a3)));
    const double dnum = a0 + r2 * (2 * a1 + r2 * (3 * a2 + 4 * a3 * r2));
    const double dn = 1.0 + r2 * (b0 + r2 * (b1 + r2 * b2));
    const double dden = b0 + r2 * (2 * b1 + 3 * b2 * r2);
    const double idn = 1.0 / dn;
    const double radial = num * idn;
    const double drad = (dnum - radial * dden) * idn;
    const double dpx = s0 + 2 * s1 * r2, dpy = s2 + 2 * s3 * r2;
    const double fx = u * radial + 2 * p1 * u * v + p2 * (r2 + 2 * u * u) + r2 * (s0 + r2 * s1) - xd[i];
    const double fy = v * radial + p1 * (r2 + 2 * v * v) + 2 * p2 * u * v + r2 * (s2 + r2 * s3) - yd[i];
    const double j00 = radial + 2 * u * u * drad + 2 * p1 * v + 6 * p2 * u + 2 * u * dpx;
    const double j01 = 2 * u * v * drad + 2 * p1 * u + 2 * p2 * v + 2 * v * dpx;
    const double j10 = 2 * u * v * drad + 2 * p1 * u + 2 * p2 * v + 2 * u * dpy;
    const double j11 = radial + 2 * v * v * drad + 6 * p1 * v + 2 * p2 * u + 2 * v * dpy;
    const double dt = j00 * j11 - j01 * j10;
    const double err = fx * fx + fy * fy;
    const bool conv = err <= tol2[i];
    const double idt = 1.0 / dt;
    const double nx = u - (j11 * fx - j01 * fy) * idt, ny = v - (j00 * fy - j10 * fx) * idt;
    const bool move = step & !conv;
    x[i] = move ? nx : u;
    y[i] = move ? ny : v;
    e2[i] = err;
    det[i] = dt;
    open += conv ? 0 : 1;
  }
  return open;
}

// General 2-D inversion of a block from the first-order start
// (xd - tangential(xd) - prism(xd)) / radial(xd).
inline void general_block(const Dist& D, const double* xd, const double* yd, int m, double* x, double* y,
                          bool* ok) {
  const double a0 = D.a[0], a1 = D.a[1], a2 = D.a[2], a3 = D.a[3], b0 = D.b[0], b1 = D.b[1], b2 = D.b[2];
  const double p1 = D.p1, p2 = D.p2, s0 = D.s[0], s1 = D.s[1], s2 = D.s[2], s3 = D.s[3];
  double e2[kBlock], det[kBlock], tol2[kBlock];
  for (int i = 0; i < m; ++i) {
    const double u = xd[i], v = yd[i], r2 = u * u + v * v;
    const double num = 1.0 + r2 * (a0 + r2 * (a1 + r2 * (a2 + r2 * a3)));
    const double dn = 1.0 + r2 * (b0 + r2 * (b1 + r2 * b2));
    const double tx = 2 * p1 * u * v + p2 * (r2 + 2 * u * u) + r2 * (s0 + r2 * s1);
    const double ty = p1 * (r2 + 2 * v * v) + 2 * p2 * u * v + r2 * (s2 + r2 * s3);
    const double inv = dn / num;
    x[i] = (u - tx) * inv;
    y[i] = (v - ty) * inv;
    tol2[i] = kTol * kTol * std::max(1.0, r2);  // |residual|^2 <= (1e-15 max(1, |xd|))^2
  }
  for (int it = 0; it < kMaxIter; ++it)
    if (general_pass(D, xd, yd, tol2, x, y, e2, det, m, true) == 0) break;
  general_pass(D, xd, yd, tol2, x, y, e2, det, m, false);
  for (int i = 0; i < m; ++i) ok[i] = e2[i] <= tol2[i] && det[i] > 0;
}

}  // namespace

Camera Camera::make(const std::string& model, double fx, double fy, double cx, double cy, double skew,
                    const std::vector<double>& dist) {
  Camera c;
  if (model == "pinhole")
    c.model = CameraModel::kPinhole;
  else if (model == "opencv")
    c.model = CameraModel::kOpenCV;
  else if (model == "fisheye")
    c.model = CameraModel::kFisheye;
  else if (model == "thin_prism_fisheye")
    c.model = CameraModel::kThinPrismFisheye;
  else if (model == "bearing")
    return bearing();
  else
    throw InvalidInput("camera: unknown model '" + model +
                       "' (expected 'pinhole', 'opencv', 'fisheye', 'thin_prism_fisheye' or 'bearing')");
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
      {"SIMPLE_PINHOLE", 3, true, "pinhole"},  {"PINHOLE", 4, false, "pinhole"},
      {"SIMPLE_RADIAL", 4, true, "opencv"},    {"RADIAL", 5, true, "opencv"},
      {"OPENCV", 8, false, "opencv"},          {"FULL_OPENCV", 12, false, "opencv"},
      {"SIMPLE_FISHEYE", 3, true, "fisheye"},  {"FISHEYE", 4, false, "fisheye"},
      {"OPENCV_FISHEYE", 8, false, "fisheye"}, {"SIMPLE_RADIAL_FISHEYE", 4, true, "fisheye"},
      {"RADIAL_FISHEYE", 5, true, "fisheye"},  {"THIN_PRISM_FISHEYE", 12, false, "thin_prism_fisheye"},
  };
  const Spec* spec = nullptr;
  for (const Spec& s : specs)
    if (model == s.name) spec = &s;
  if (!spec)
    throw InvalidInput(
        "camera: COLMAP model '" + model +
        "' is not supported (supported: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV, "
        "FULL_OPENCV, SIMPLE_FISHEYE, FISHEYE, OPENCV_FISHEYE, SIMPLE_RADIAL_FISHEYE, "
        "RADIAL_FISHEYE, THIN_PRISM_FISHEYE)");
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
  if (model == CameraModel::kOpenCV && nd == 14) {
    const double half = 0.5 * kPi;
    if (!(std::abs(dist[12]) < half && std::abs(dist[13]) < half))
      throw InvalidInput(
          "camera: the tilt angles tauX, tauY (dist[12:14], radians) must be in (-pi/2, pi/2)");
  }
}

std::string Camera::model_name() const {
  switch (model) {
    case CameraModel::kPinhole: return "pinhole";
    case CameraModel::kOpenCV: return "opencv";
    case CameraModel::kFisheye: return "fisheye";
    case CameraModel::kThinPrismFisheye: return "thin_prism_fisheye";
    case CameraModel::kBearing: return "bearing";
  }
  return "unknown";
}

Eigen::Matrix3d Camera::K() const {
  Eigen::Matrix3d K;
  K << fx, skew, cx, 0, fy, cy, 0, 0, 1;
  return K;
}

Eigen::Vector2d Camera::distort(const Eigen::Vector2d& xn, Eigen::Matrix2d* J) const {
  if (model == CameraModel::kPinhole || model == CameraModel::kBearing) {
    if (J) J->setIdentity();
    return xn;
  }
  const Dist D = dist_of(*this);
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

Eigen::Vector2d Camera::undistort(const Eigen::Vector2d& xd, bool* ok) const {
  if (model == CameraModel::kPinhole || model == CameraModel::kBearing) {
    if (ok) *ok = true;
    return xd;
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
  return undistort_core(D, p, ok);
}

Eigen::Vector3d Camera::pixel_to_bearing(const Eigen::Vector2d& px) const {
  if (model == CameraModel::kPinhole) {  // the same K^-1 as to_bearings
    Eigen::Vector3d b;
    pixels_to_bearings(px.data(), 1, b.data());
    return b;
  }
  const double y = (px[1] - cy) / fy;
  const double x = (px[0] - cx - skew * y) / fx;
  if (model == CameraModel::kOpenCV || model == CameraModel::kThinPrismFisheye) {
    bool ok = false;
    const Eigen::Vector2d xn = undistort(Eigen::Vector2d(x, y), &ok);
    if (!ok) return Eigen::Vector3d::Constant(kNaN);
    return bearing_of(dist_of(*this), xn[0], xn[1]);
  }
  // fisheye: solve theta_d(theta) = r_d by safeguarded Newton on [0, pi].
  const double rd = std::hypot(x, y);
  if (rd < 1e-300) return Eigen::Vector3d(0, 0, 1);
  double th = std::min(rd, kPi);
  double lo = 0.0, hi = kPi;
  for (int it = 0; it < 100; ++it) {
    double d;
    const double f = fisheye_theta_d(dist, th, &d) - rd;
    if (f > 0)
      hi = th;
    else
      lo = th;
    if (std::abs(f) <= 1e-16 * std::max(1.0, rd)) break;
    double next = th - f / d;
    if (!(d > 0) || !(next > lo && next < hi)) next = 0.5 * (lo + hi);  // bisection fallback
    if (std::abs(next - th) <= 1e-17) {
      th = next;
      break;
    }
    th = next;
  }
  double d;
  const double res = fisheye_theta_d(dist, th, &d) - rd;
  if (!(std::abs(res) <= 1e-10 * std::max(1.0, rd)) || !(d > 0)) return Eigen::Vector3d::Constant(kNaN);
  const double s = std::sin(th) / rd;
  return Eigen::Vector3d(s * x, s * y, std::cos(th));
}

void Camera::pixels_to_bearings(const double* px, Eigen::Index n, double* out) const {
  const double ifx = 1.0 / fx, ify = 1.0 / fy;
  if (model == CameraModel::kPinhole) {
    // normalize(K^-1 [u, v, 1]) with Eigen's FullPivLU inverse of K(): bit for bit what the K path
    // (sospnp::pixels_to_bearings, which is from_K(K).to_bearings) has always computed.
    const Eigen::Matrix3d Kinv = Eigen::FullPivLU<Eigen::Matrix3d>(K()).inverse();
    for (Eigen::Index i = 0; i < n; ++i)
      Eigen::Map<Eigen::Vector3d>(out + 3 * i) =
          (Kinv * Eigen::Vector3d(px[2 * i], px[2 * i + 1], 1.0)).normalized();
    return;
  }
  const Dist D = dist_of(*this);
  double xd[kBlock], yd[kBlock], xu[kBlock], yu[kBlock], s[kBlock], c[kBlock];
  bool ok[kBlock];
  for (Eigen::Index i0 = 0; i0 < n; i0 += kBlock) {
    const int m = static_cast<int>(std::min<Eigen::Index>(kBlock, n - i0));
    const double* p = px + 2 * i0;
    for (int i = 0; i < m; ++i) {
      yd[i] = (p[2 * i + 1] - cy) * ify;
      xd[i] = (p[2 * i] - cx - skew * yd[i]) * ifx;
    }
    if (D.tilt) {
      const Eigen::Matrix3d& G = D.Hinv;
      for (int i = 0; i < m; ++i) {
        const double w = G(2, 0) * xd[i] + G(2, 1) * yd[i] + G(2, 2);
        const double u = (G(0, 0) * xd[i] + G(0, 1) * yd[i] + G(0, 2)) / w;
        yd[i] = (G(1, 0) * xd[i] + G(1, 1) * yd[i] + G(1, 2)) / w;
        xd[i] = u;
      }
    }
    if (D.radial_only) {
      for (int i = 0; i < m; ++i) s[i] = xd[i] * xd[i] + yd[i] * yd[i];
      radial_block(D, s, m, c, ok);
      for (int i = 0; i < m; ++i) {
        xu[i] = c[i] * xd[i];
        yu[i] = c[i] * yd[i];
      }
    } else {
      general_block(D, xd, yd, m, xu, yu, ok);
    }
    double* o = out + 3 * i0;
    if (!D.wrap) {
      for (int i = 0; i < m; ++i) {
        const double nn = std::sqrt(xu[i] * xu[i] + yu[i] * yu[i] + 1.0);
        o[3 * i] = xu[i] / nn;
        o[3 * i + 1] = yu[i] / nn;
        o[3 * i + 2] = 1.0 / nn;
      }
    } else {
      for (int i = 0; i < m; ++i) {
        const double th = std::sqrt(xu[i] * xu[i] + yu[i] * yu[i]);
        ok[i] = ok[i] && th <= kPi;
        double sc, cs;
        sinc_cos(std::min(th, kPi), &sc, &cs);
        o[3 * i] = sc * xu[i];
        o[3 * i + 1] = sc * yu[i];
        o[3 * i + 2] = cs;
      }
    }
    for (int i = 0; i < m; ++i) {
      if (ok[i]) continue;
      const Eigen::Vector3d b = pixel_to_bearing(Eigen::Vector2d(p[2 * i], p[2 * i + 1]));
      o[3 * i] = b[0];
      o[3 * i + 1] = b[1];
      o[3 * i + 2] = b[2];
    }
  }
}

Eigen::Matrix3Xd Camera::to_bearings(const Eigen::Ref<const Eigen::MatrixXd>& obs) const {
  const Eigen::Index n = obs.cols();
  Eigen::Matrix3Xd b(3, n);
  if (is_bearing()) {
    if (obs.rows() != 3) throw InvalidInput("points2d: the bearing camera takes (n, 3) bearings");
    for (Eigen::Index i = 0; i < n; ++i) {
      const double nn = obs.col(i).norm();
      if (!(nn > 0) || !std::isfinite(nn))
        throw InvalidInput("points2d: zero or non-finite bearing " + std::to_string(i));
      b.col(i) = obs.col(i) / nn;
    }
    return b;
  }
  if (obs.rows() != 2) throw InvalidInput("points2d: expected (n, 2) pixels");
  if (!obs.allFinite()) throw InvalidInput("points2d: contains NaN or infinite values");
  if (obs.outerStride() == 2 && obs.innerStride() == 1) {
    pixels_to_bearings(obs.data(), n, b.data());
  } else {
    const Eigen::Matrix2Xd dense = obs;
    pixels_to_bearings(dense.data(), n, b.data());
  }
  return b;
}

Eigen::Vector2d Camera::project(const Eigen::Vector3d& P, Eigen::Matrix<double, 2, 3>* J) const {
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
      const double thd = fisheye_theta_d(dist, th, &dthd);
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
    m = distort(e, J ? &Jd : nullptr);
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
    m = distort(xn, J ? &Jd : nullptr);
    if (J) Jm = Jd * Jn;
  }
  if (J) {
    Eigen::Matrix2d Kp;
    Kp << fx, skew, 0, fy;
    *J = Kp * Jm;
  }
  return Eigen::Vector2d(fx * m[0] + skew * m[1] + cx, fy * m[1] + cy);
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
