// The two pose estimators of the LO-RANSAC (estimation/ransac.h): the central camera (P3P
// models, residual through the camera model) and the camera rig (gP3P models, residual in each
// observation's own camera). Both: a point behind its camera (against the observed ray) is never
// an inlier, the re-solve is the certified solver (solve_pnp, solve_generalized_pnp) and the
// refinement the public LM (refine_pose_lm, refine_generalized_pose_lm).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "estimation/ransac.h"
#include "sospnp/camera.h"
#include "sospnp/rig.h"

namespace sospnp::detail {

class CentralEstimator final : public MsacEstimator<CentralEstimator> {
 public:
  // observations: 2 x n pixels through `camera`, or 3 x n bearings for the bearing camera.
  CentralEstimator(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
                   const Eigen::Ref<const Eigen::MatrixXd>& observations, const Camera& camera);

  int num_data() const override { return static_cast<int>(X_.cols()); }
  bool usable(int i) const override { return usable_[i] != 0; }
  Eigen::Vector3d point(int i) const override { return X_.col(i); }
  void generate(const int* sample, std::vector<Pose>& models) const override;
  bool solve(const std::vector<int>& idx, const SolveOptions& options, Pose& pose,
             PnPResult* result) const override;
  bool refine(const std::vector<int>& idx, const RefineOptions& options, Pose& pose) const override;
  double rms(const std::vector<int>& idx, const Pose& pose) const override;

  // Squared error of point i (pixels^2, or rad^2 for bearings); inf if it cannot be projected
  // or lies behind the camera (its depth along the observed ray is <= 0: a pinhole projects a
  // mirrored scene onto the same pixels, so without this a pose with every point behind could
  // score as well as the true one).
  double residual2(int i, const Pose& p) const;

 private:
  const Eigen::Ref<const Eigen::Matrix3Xd>& X_;
  const Eigen::Ref<const Eigen::MatrixXd>& obs_;
  const Camera& camera_;
  Eigen::Matrix3Xd U_;  // observed bearings
  std::vector<uint8_t> usable_;
};

class RigEstimator final : public MsacEstimator<RigEstimator> {
 public:
  RigEstimator(const Eigen::Ref<const Eigen::Matrix3Xd>& points3d,
               const Eigen::Ref<const Eigen::MatrixXd>& observations,
               const Eigen::Ref<const Eigen::VectorXi>& camera_index, const Rig& rig);

  int num_data() const override { return static_cast<int>(X_.cols()); }
  bool usable(int i) const override { return usable_[i] != 0; }
  Eigen::Vector3d point(int i) const override { return X_.col(i); }
  // gP3P models; a model putting a sampled point behind its camera is left out (gP3P's depths
  // are positive along the rays in the rig frame, which says nothing of each camera's side).
  void generate(const int* sample, std::vector<Pose>& models) const override;
  bool solve(const std::vector<int>& idx, const SolveOptions& options, Pose& pose,
             PnPResult* result) const override;
  bool refine(const std::vector<int>& idx, const RefineOptions& options, Pose& pose) const override;
  double rms(const std::vector<int>& idx, const Pose& pose) const override;

  // As CentralEstimator's, in observation i's own camera.
  double residual2(int i, const Pose& p) const;

 private:
  const Eigen::Ref<const Eigen::Matrix3Xd>& X_;
  const Eigen::Ref<const Eigen::MatrixXd>& obs_;
  const Eigen::Ref<const Eigen::VectorXi>& cam_;
  const Rig& rig_;
  Eigen::Matrix3Xd C_, U_;  // rays in the rig frame: origins, bearings
  Eigen::Matrix3Xd Ucam_;   // observed bearings in each observation's camera frame
  std::vector<uint8_t> usable_;
};

}  // namespace sospnp::detail
