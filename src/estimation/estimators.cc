// The central (P3P) and rig (gP3P) pose estimators of the LO-RANSAC: estimation/estimators.h.
#include "estimation/estimators.h"

#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <utility>

#include "sospnp/generalized.h"
#include "sospnp/gp3p.h"
#include "sospnp/p3p.h"
#include "sospnp/refine.h"
#include "sospnp/solve_pnp.h"

namespace sospnp::detail {

namespace {

// Columns idx of a d x n matrix.
template <class M>
Eigen::MatrixXd gather(const M& A, const std::vector<int>& idx) {
  Eigen::MatrixXd out(A.rows(), static_cast<Eigen::Index>(idx.size()));
  for (size_t k = 0; k < idx.size(); ++k) out.col(static_cast<Eigen::Index>(k)) = A.col(idx[k]);
  return out;
}

// The pose of a solve's or a refinement's result r, if finite (else false, pose unchanged);
// the whole result into *out when asked.
template <class Result>
bool take_pose(Result r, Pose& pose, Result* out = nullptr) {
  if (!(r.R.allFinite() && r.t.allFinite())) return false;
  pose.R = r.R;
  pose.t = r.t;
  if (out) *out = std::move(r);
  return true;
}

}  // namespace

// ---- central camera ----

CentralEstimator::CentralEstimator(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                                   const Eigen::Ref<const Eigen::MatrixXd>& observations,
                                   const Camera& camera)
    : X_(points3d), obs_(observations), camera_(camera), U_(camera.to_bearings(observations)) {
  usable_.resize(X_.cols());
  for (Eigen::Index i = 0; i < X_.cols(); ++i) usable_[i] = U_.col(i).allFinite() ? 1 : 0;
  const PinholeProjection k = PinholeProjection::of(camera);
  if (k.on) blocks_.emplace(X_, U_, obs_, usable_.data(), k);
}

void CentralEstimator::generate(const int* s, std::vector<Pose>& models) const {
  Eigen::Matrix3d Xs, Us;
  for (int k = 0; k < 3; ++k) {
    Xs.col(k) = X_.col(s[k]);
    Us.col(k) = U_.col(s[k]);
  }
  models = p3p(Xs, Us);
}

bool CentralEstimator::solve(const std::vector<int>& idx, const SolveOptions& opt, Pose& pose,
                             PnPResult* out) const {
  if (idx.size() < 3) return false;
  const Eigen::Matrix3Xd Xs = gather(X_, idx), Us = gather(U_, idx);
  return take_pose(solve_pnp(Xs, Us, Eigen::VectorXd(), opt), pose, out);
}

bool CentralEstimator::refine(const std::vector<int>& idx, const RefineOptions& opt, Pose& pose) const {
  return take_pose(refine_pose_lm(gather(X_, idx), gather(obs_, idx), camera_, pose.R, pose.t, opt), pose);
}

double CentralEstimator::rms(const std::vector<int>& idx, const Pose& p) const {
  if (!camera_.is_bearing()) return reprojection_rms(gather(X_, idx), gather(obs_, idx), camera_, p.R, p.t);
  double s = 0;
  for (int i : idx) s += err2(i, p);
  return std::sqrt(s / std::max<size_t>(idx.size(), 1));
}

// ---- camera rig ----

RigEstimator::RigEstimator(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                           const Eigen::Ref<const Eigen::MatrixXd>& observations,
                           const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig)
    : X_(points3d), obs_(observations), cam_(camera_index), rig_(rig) {
  rig.rays(observations, camera_index, C_, U_);
  const Eigen::Index n = X_.cols();
  Ucam_.resize(3, n);
  usable_.resize(n);
  for (Eigen::Index i = 0; i < n; ++i) {
    Ucam_.col(i) = rig.cam_from_rig[camera_index[i]].R * U_.col(i);
    usable_[i] = U_.col(i).allFinite() ? 1 : 0;
  }
}

void RigEstimator::generate(const int* s, std::vector<Pose>& models) const {
  Eigen::Matrix3d Xs, Us, Cs;
  for (int k = 0; k < 3; ++k) {
    Xs.col(k) = X_.col(s[k]);
    Us.col(k) = U_.col(s[k]);
    Cs.col(k) = C_.col(s[k]);
  }
  models.clear();
  for (const Pose& p : gp3p(Xs, Us, Cs)) {
    bool front = true;
    for (int k = 0; k < 3; ++k) front = front && std::isfinite(err2(s[k], p));
    if (front) models.push_back(p);
  }
}

bool RigEstimator::solve(const std::vector<int>& idx, const SolveOptions& opt, Pose& pose,
                         PnPResult* out) const {
  if (idx.size() < 3) return false;
  const Eigen::Matrix3Xd Xs = gather(X_, idx), Us = gather(U_, idx), Cs = gather(C_, idx);
  return take_pose(solve_generalized_pnp(Xs, Us, Cs, Eigen::VectorXd(), opt), pose, out);
}

bool RigEstimator::refine(const std::vector<int>& idx, const RefineOptions& opt, Pose& pose) const {
  Eigen::VectorXi K(static_cast<Eigen::Index>(idx.size()));
  for (size_t k = 0; k < idx.size(); ++k) K[static_cast<Eigen::Index>(k)] = cam_[idx[k]];
  return take_pose(
      refine_generalized_pose_lm(gather(X_, idx), gather(obs_, idx), K, rig_, pose.R, pose.t, opt), pose);
}

double RigEstimator::rms(const std::vector<int>& idx, const Pose& p) const {
  double s = 0;
  for (int i : idx) s += std::min(err2(i, p), 1e300);
  return std::sqrt(s / std::max<size_t>(idx.size(), 1));
}

}  // namespace sospnp::detail
