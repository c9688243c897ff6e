// Levenberg-Marquardt on a camera rig's reprojection error (robust losses by iteratively
// reweighted normal equations, as refine.cc for one camera), its RMS, and the Gauss-Newton pose
// covariance. Pose rig_from_world, R = exp([w]x) R0, t = t0 + dt; observation i in camera k:
// P = R_k (R X_i + t) + t_k, residual project_k(P) - x_i, or for bearing cameras the tangent-plane
// coordinates of normalize(P) at the observed bearing; J = J_proj R_k [-[R X_i]x, I].
#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <vector>

#include "sospnp/errors.h"
#include "sospnp/rig.h"

namespace sospnp {

namespace {

Eigen::Matrix3d skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v[2], v[1], v[2], 0, -v[0], -v[1], v[0], 0;
  return S;
}

Eigen::Matrix<double, 3, 2> tangent_basis(const Eigen::Vector3d& u) {
  Eigen::Vector3d a = std::abs(u[0]) < 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitY();
  a = (a - u.dot(a) * u).normalized();
  Eigen::Matrix<double, 3, 2> B;
  B << a, u.cross(a);
  return B;
}

// The losses of refine.cc (rho of the squared residual norm s, and rho'(s)).
double rho(Loss loss, double s, double c) {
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

double weight(Loss loss, double s, double c) {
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

struct RigProblem {
  const Eigen::Ref<const Eigen::Matrix3Xd>& X;
  const Eigen::Ref<const Eigen::MatrixXd>& obs;
  const Eigen::Ref<const Eigen::VectorXi>& cam;
  const Rig& rig;
  std::vector<Eigen::Matrix<double, 3, 2>> bases;  // bearing cameras only
  std::vector<Eigen::Vector3d> units;

  RigProblem(const Eigen::Ref<const Eigen::Matrix3Xd>& X_, const Eigen::Ref<const Eigen::MatrixXd>& o,
             const Eigen::Ref<const Eigen::VectorXi>& k, const Rig& r)
      : X(X_), obs(o), cam(k), rig(r) {
    rig.validate();
    if (X.cols() != obs.cols())
      throw InvalidInput("points2d: expected " + std::to_string(X.cols()) + " observations, got " +
                         std::to_string(obs.cols()));
    rig.check_observations(obs, cam);
    if (rig.observation_dim() == 3) {
      for (Eigen::Index i = 0; i < X.cols(); ++i) {
        const Eigen::Vector3d u = obs.col(i).normalized();
        units.push_back(u);
        bases.push_back(tangent_basis(u));
      }
    }
  }

  bool residual(Eigen::Index i, const Eigen::Matrix3d& R, const Eigen::Vector3d& t, Eigen::Vector2d& r,
                Eigen::Matrix<double, 2, 6>* J) const {
    const int k = cam[i];
    const Pose& ck = rig.cam_from_rig[k];
    const Camera& c = rig.cameras[k];
    const Eigen::Vector3d RX = R * X.col(i);
    const Eigen::Vector3d P = ck.R * (RX + t) + ck.t;
    Eigen::Matrix<double, 2, 3> Jp;
    if (c.is_bearing()) {
      const double nrm = P.norm();
      if (!(nrm > 0)) return false;
      const Eigen::Vector3d p = P / nrm;
      if (p.dot(units[i]) <= 0) return false;
      r = bases[i].transpose() * p;
      Jp = bases[i].transpose() * (Eigen::Matrix3d::Identity() - p * p.transpose()) / nrm;
    } else {
      r = c.project(P, J ? &Jp : nullptr) - obs.col(i);
      if (!r.allFinite()) return false;
    }
    if (J) {
      const Eigen::Matrix<double, 2, 3> JR = Jp * ck.R;
      J->leftCols<3>() = -JR * skew(RX);
      J->rightCols<3>() = JR;
    }
    return true;
  }
};

}  // namespace

double generalized_reprojection_rms(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                    const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                    const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                    const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  const RigProblem pb(points3d, observations, camera_index, rig);
  const Eigen::Index n = points3d.cols();
  if (n == 0) return 0.0;
  double s = 0;
  for (Eigen::Index i = 0; i < n; ++i) {
    Eigen::Vector2d r;
    if (!pb.residual(i, R, t, r, nullptr)) return std::numeric_limits<double>::infinity();
    s += r.squaredNorm();
  }
  return std::sqrt(s / n);
}

RefineResult refine_generalized_pose_lm(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig,
                                        const Eigen::Matrix3d& R0, const Eigen::Vector3d& t0,
                                        const RefineOptions& opt) {
  if (opt.loss != Loss::kNone && !(opt.loss_scale > 0 && std::isfinite(opt.loss_scale)))
    throw InvalidInput("loss_scale: must be positive and finite");
  if (!R0.allFinite() || !t0.allFinite()) throw InvalidInput("refine: initial pose is not finite");
  if (!points3d.allFinite()) throw InvalidInput("points3d: contains NaN or infinite values");
  const RigProblem pb(points3d, observations, camera_index, rig);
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
  res.initial_rms = generalized_reprojection_rms(points3d, observations, camera_index, rig, R, t);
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
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
  R = svd.matrixU() * svd.matrixV().transpose();
  res.R = R;
  res.t = t;
  res.q = rotation_to_quat(R);
  res.rms = generalized_reprojection_rms(points3d, observations, camera_index, rig, R, t);
  return res;
}

Eigen::Matrix<double, 6, 6> generalized_pose_covariance(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                                        const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                                        const Eigen::Ref<const Eigen::VectorXi>& camera_index,
                                                        const Rig& rig, const Eigen::Matrix3d& R,
                                                        const Eigen::Vector3d& t, double sigma) {
  if (!(sigma > 0) || !std::isfinite(sigma)) throw InvalidInput("sigma_px: must be positive and finite");
  const RigProblem pb(points3d, observations, camera_index, rig);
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
