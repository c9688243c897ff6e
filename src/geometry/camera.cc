// Camera models: validation, distortion with Jacobians, Newton inversion, projection.
#include "sospnp/camera.h"

#include <Eigen/LU>
#include <cmath>
#include <limits>

#include "sospnp/errors.h"

namespace sospnp {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// OpenCV equidistant model: theta_d(theta) and its derivative.
double fisheye_theta_d(const std::vector<double>& k, double th, double* deriv = nullptr) {
  const double t2 = th * th;
  const double poly = 1.0 + t2 * (k[0] + t2 * (k[1] + t2 * (k[2] + t2 * k[3])));
  if (deriv) *deriv = 1.0 + t2 * (3 * k[0] + t2 * (5 * k[1] + t2 * (7 * k[2] + t2 * 9 * k[3])));
  return th * poly;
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
  else if (model == "bearing")
    return bearing();
  else
    throw InvalidInput("camera: unknown model '" + model +
                       "' (expected 'pinhole', 'opencv', 'fisheye' or 'bearing')");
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
  if (model == CameraModel::kOpenCV && nd != 4 && nd != 5 && nd != 8)
    throw InvalidInput("camera: 'opencv' needs 4, 5 or 8 distortion coefficients, got " + std::to_string(nd));
  if (model == CameraModel::kFisheye && nd != 4)
    throw InvalidInput("camera: 'fisheye' needs 4 coefficients k1..k4, got " + std::to_string(nd));
}

std::string Camera::model_name() const {
  switch (model) {
    case CameraModel::kPinhole: return "pinhole";
    case CameraModel::kOpenCV: return "opencv";
    case CameraModel::kFisheye: return "fisheye";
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
  if (model != CameraModel::kOpenCV) {
    if (J) J->setIdentity();
    return xn;
  }
  const double x = xn[0], y = xn[1];
  const double k1 = dist[0], k2 = dist[1], p1 = dist[2], p2 = dist[3];
  const double k3 = dist.size() > 4 ? dist[4] : 0.0;
  const double k4 = dist.size() > 5 ? dist[5] : 0.0, k5 = dist.size() > 5 ? dist[6] : 0.0,
               k6 = dist.size() > 5 ? dist[7] : 0.0;
  const double r2 = x * x + y * y;
  const double num = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
  const double den = 1.0 + r2 * (k4 + r2 * (k5 + r2 * k6));
  const double radial = num / den;
  const Eigen::Vector2d xd(x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x),
                           y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y);
  if (J) {
    const double dnum = k1 + r2 * (2 * k2 + 3 * k3 * r2);
    const double dden = k4 + r2 * (2 * k5 + 3 * k6 * r2);
    const double drad = (dnum * den - num * dden) / (den * den);  // d radial / d r2
    (*J)(0, 0) = radial + 2 * x * x * drad + 2 * p1 * y + 6 * p2 * x;
    (*J)(0, 1) = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y;
    (*J)(1, 0) = 2 * x * y * drad + 2 * p1 * x + 2 * p2 * y;
    (*J)(1, 1) = radial + 2 * y * y * drad + 6 * p1 * y + 2 * p2 * x;
  }
  return xd;
}

Eigen::Vector2d Camera::undistort(const Eigen::Vector2d& xd, bool* ok) const {
  if (model != CameraModel::kOpenCV) {
    if (ok) *ok = true;
    return xd;
  }
  Eigen::Vector2d x = xd;
  Eigen::Matrix2d J;
  Eigen::Vector2d r = distort(x, &J) - xd;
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
      const Eigen::Vector2d rt = distort(xt, &Jt) - xd;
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
  if (ok) *ok = rn <= 1e-10 * std::max(1.0, xd.norm());
  return x;
}

Eigen::Vector3d Camera::pixel_to_bearing(const Eigen::Vector2d& px) const {
  if (model == CameraModel::kPinhole)  // as to_bearings: normalize(K^-1 [u, v, 1])
    return (Eigen::FullPivLU<Eigen::Matrix3d>(K()).inverse() * Eigen::Vector3d(px[0], px[1], 1.0)).normalized();
  const double y = (px[1] - cy) / fy;
  const double x = (px[0] - cx - skew * y) / fx;
  if (model == CameraModel::kOpenCV) {
    bool ok = false;
    const Eigen::Vector2d xn = undistort(Eigen::Vector2d(x, y), &ok);
    if (!ok) return Eigen::Vector3d::Constant(kNaN);
    return Eigen::Vector3d(xn[0], xn[1], 1.0).normalized();
  }
  // fisheye: solve theta_d(theta) = r_d by safeguarded Newton on [0, pi].
  const double rd = std::hypot(x, y);
  if (rd < 1e-300) return Eigen::Vector3d(0, 0, 1);
  double th = std::min(rd, M_PI);
  double lo = 0.0, hi = M_PI;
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
  if (model == CameraModel::kPinhole) {
    // normalize(K^-1 [u, v, 1]) with Eigen's FullPivLU inverse of K(): bit for bit what the K path
    // (sospnp::pixels_to_bearings, which is from_K(K).to_bearings) has always computed.
    const Eigen::Matrix3d Kinv = Eigen::FullPivLU<Eigen::Matrix3d>(K()).inverse();
    for (Eigen::Index i = 0; i < n; ++i) b.col(i) = (Kinv * Eigen::Vector3d(obs(0, i), obs(1, i), 1.0)).normalized();
    return b;
  }
  for (Eigen::Index i = 0; i < n; ++i) b.col(i) = pixel_to_bearing(obs.col(i));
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
