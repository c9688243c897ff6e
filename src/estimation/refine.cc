// Levenberg-Marquardt on reprojection error (robust losses by iteratively reweighted normal
// equations), reprojection RMS, and the Gauss-Newton pose covariance.
#include "sospnp/refine.h"

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "sos/gram.h"
#include "sospnp/errors.h"

namespace sospnp {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return S;
}

// Orthonormal basis (3x2) of the plane orthogonal to the unit vector u.
Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& u) {
  Eigen::Vector3d a = std::abs(u[0]) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  a = (a - u.dot(a) * u).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B << a, u.cross(a);
  return B;
}

struct Problem {
  const Eigen::Ref<const Eigen::Matrix3Xd>& X;
  const Eigen::Ref<const Eigen::MatrixXd>& obs;
  const Camera& cam;
  std::vector<Eigen::Matrix<double, 3, 2>> bases;  // bearing camera only
  std::vector<Eigen::Vector3d> units;

  Problem(const Eigen::Ref<const Eigen::Matrix3Xd>& X_, const Eigen::Ref<const Eigen::MatrixXd>& o,
          const Camera& c)
      : X(X_), obs(o), cam(c) {
    if (X.cols() != obs.cols())
      throw InvalidInput("points2d: expected " + std::to_string(X.cols()) + " observations, got " +
                         std::to_string(obs.cols()));
    if (obs.rows() != cam.observation_dim())
      throw InvalidInput(cam.is_bearing() ? "points2d: the bearing camera takes (n, 3) bearings"
                                          : "points2d: expected (n, 2) pixels");
    if (cam.is_bearing()) {
      for (Eigen::Index i = 0; i < X.cols(); ++i) {
        const Eigen::Vector3d u = obs.col(i).normalized();
        units.push_back(u);
        bases.push_back(tangent_basis(u));
      }
    }
  }

  // Residual of point i at (R, t); J (2x6) if asked. false if the point cannot be projected.
  bool residual(Eigen::Index i, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, Eigen::Vector2d& r,
                Eigen::Matrix<double, 2, 6>* J) const {
    const Eigen::Vector3d RX = R * X.col(i);
    const Eigen::Vector3d P = RX + t;
    Eigen::Matrix<double, 2, 3> Jp;
    if (cam.is_bearing()) {
      const double nrm = P.norm();
      if (!(nrm > 0)) return false;
      const Eigen::Vector3d p = P / nrm;
      if (p.dot(units[i]) <= 0) return false;
      r = bases[i].transpose() * p;
      Jp = bases[i].transpose() * (Eigen::Matrix3d::Identity() - p * p.transpose()) / nrm;
    } else {
      r = cam.project(P, J ? &Jp : nullptr) - obs.col(i);
      if (!r.allFinite()) return false;
    }
    if (J) {
      J->leftCols<3>() = -Jp * skew(RX);
      J->rightCols<3>() = Jp;
    }
    return true;
  }
};

double rho(Loss loss, double s, double c) {  // s = squared residual norm
  switch (loss) {
    case Loss::kNone: return s;
    case Loss::kHuber: {
      const double e = std::sqrt(s);
      return e <= c ? s : 2 * c * e - c * c;
    }
    case Loss::kCauchy: return c * c * std::log1p(s / (c * c));
  }
  return s;
}

double weight(Loss loss, double s, double c) {  // rho'(s)
  switch (loss) {
    case Loss::kNone: return 1.0;
    case Loss::kHuber: {
      const double e = std::sqrt(s);
      return e <= c ? 1.0 : c / e;
    }
    case Loss::kCauchy: return 1.0 / (1.0 + s / (c * c));
  }
  return 1.0;
}

}  // namespace

Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double th = w.norm();
  const Eigen::Matrix3d W = skew(w);
  if (th < 1e-8) return Eigen::Matrix3d::Identity() + W + 0.5 * W * W;
  return Eigen::Matrix3d::Identity() + (std::sin(th) / th) * W + ((1 - std::cos(th)) / (th * th)) * W * W;
}

Eigen::Vector4d rotation_to_quat(const Eigen::Matrix3d& R) { return detail::rotation_to_quaternion(R); }

double reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                        const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                        const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const Problem pb(points3d, observations, camera);
  double s = 0;
  const Eigen::Index n = points3d.cols();
  if (n == 0) return 0.0;
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Vector2d r;
    if (!pb.residual(i, R, t, r, nullptr)) return std::numeric_limits<double>::infinity();
    s += r.squaredNorm();
  }
  return std::sqrt(s / n);
}

RefineResult refine_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                            const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera,
                            const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0, const RefineOptions& opt) {
  if (opt.loss != Loss::kNone && !(opt.loss_scale > 0 && std::isfinite(opt.loss_scale)))
    throw InvalidInput("loss_scale: must be positive and finite");
  if (!R0.allFinite() || !t0.allFinite()) throw InvalidInput("refine: initial pose is not finite");
  const Problem pb(points3d, observations, camera);
  const Eigen::Index n = points3d.cols();
  const double c = opt.loss_scale;
  auto total_cost = [&](const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
    double f = 0;
    for (Eigen::Index i = 0; i < n; ++i) {
      Eigen::Vector2d r;
      if (!pb.residual(i, R, t, r, nullptr)) return std::numeric_limits<double>::infinity();
      f += rho(opt.loss, r.squaredNorm(), c);
    }
    return f;
  };
  RefineResult res;
  Eigen::Matrix3d R = R0;
  Eigen::Vector3d t = t0;
  res.initial_rms = reprojection_rms(points3d, observations, camera, R, t);
  double f = total_cost(R, t);
  double lambda = 1e-4;
  if (std::isfinite(f)) {
    for (int it = 0; it < opt.max_iterations; ++it) {
      res.iterations = it + 1;
      Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
      Eigen::Matrix<double, 6, 1> g = Eigen::Matrix<double, 6, 1>::Zero();
      for (Eigen::Index i = 0; i < n; ++i) {
        Eigen::Vector2d r;
        Eigen::Matrix<double, 2, 6> J;
        if (!pb.residual(i, R, t, r, &J)) continue;
        const double w = weight(opt.loss, r.squaredNorm(), c);
        H.noalias() += w * J.transpose() * J;
        g.noalias() += w * J.transpose() * r;
      }
      const double gscale = std::sqrt(H.diagonal().sum() * std::max(f, 1e-300));
      if (g.norm() <= opt.gradient_tolerance * gscale) {
        res.converged = true;
        break;
      }
      bool accepted = false;
      while (lambda < 1e16) {
        Eigen::Matrix<double, 6, 6> A = H;
        A.diagonal() += lambda * H.diagonal().cwiseMax(1e-12 * H.diagonal().maxCoeff());
        const Eigen::Matrix<double, 6, 1> d = -A.ldlt().solve(g);
        if (!d.allFinite()) {
          lambda *= 10;
          continue;
        }
        const Eigen::Matrix3d Rn = so3_exp(d.head<3>()) * R;
        const Eigen::Vector3d tn = t + d.tail<3>();
        const double fn = total_cost(Rn, tn);
        if (fn <= f) {
          const bool tiny = d.head<3>().norm() < opt.step_tolerance &&
                            d.tail<3>().norm() < opt.step_tolerance * (1 + t.norm());
          R = Rn;
          t = tn;
          const bool no_gain = f - fn <= 1e-16 * f;
          f = fn;
          lambda = std::max(lambda / 10, 1e-12);
          accepted = true;
          if (tiny || (no_gain && d.norm() < 1e-10 * (1 + t.norm()))) res.converged = true;
          break;
        }
        lambda *= 10;
      }
      if (!accepted) {
        res.converged = true;
        break;
      }
      if (res.converged) break;
    }
  }
  // re-orthonormalise
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  R = svd.matrixU() * svd.matrixV().transpose();
  res.R = R;
  res.t = t;
  res.q = rotation_to_quat(R);
  res.rms = reprojection_rms(points3d, observations, camera, R, t);
  return res;
}

Eigen::Matrix<double, 6, 6> pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                            const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                            const Camera& camera, const Eigen::Matrix3d& R,
                                            const Eigen::Vector3d& t, double sigma) {
  if (!(sigma > 0) || !std::isfinite(sigma)) throw InvalidInput("sigma_px: must be positive and finite");
  const Problem pb(points3d, observations, camera);
  Eigen::Matrix<double, 6, 6> H = Eigen::Matrix<double, 6, 6>::Zero();
  for (Eigen::Index i = 0; i < points3d.cols(); ++i) {
    Eigen::Vector2d r;
    Eigen::Matrix<double, 2, 6> J;
    if (!pb.residual(i, R, t, r, &J)) continue;
    H.noalias() += J.transpose() * J;
  }
  Eigen::FullPivLU<Eigen::Matrix<double, 6, 6>> lu(H);
  if (!lu.isInvertible())
    return Eigen::Matrix<double, 6, 6>::Constant(std::numeric_limits<double>::infinity());
  return sigma * sigma * lu.inverse();
}

}  // namespace sospnp
